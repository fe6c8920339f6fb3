"""Hose pieces of a pipe pile: centre lines, and joining the pieces of one hose that another
hose lying across it cuts apart (used by
:func:`~kittingbot.perception.segmentation.segment_content`).

A cluster of hose pixels is fitted segment-wise (:func:`centre_line`, :func:`fit_cylinders`).
Each piece has up to two ends with outward tangents (:func:`piece_ends`) and height slopes
(:func:`end_slopes`); a pair of ends of different pieces is scored by :func:`join_costs` (minus the
log-odds that they are one hose) and the likeliest set of joins is taken
(:func:`assign_joins`), grouping the pieces into hoses (:func:`merge_occluded`).

Frames: ``box`` is the container frame (rim top centre, x along the length, z up).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from kittingbot.assets.parts.cad import PIPE
from kittingbot.perception.segmentation.height_map import HeightMap
from kittingbot.perception.segmentation.params import SegmentationParams
from kittingbot.perception.segmentation.records import CentreLine

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]
B8 = NDArray[np.bool_]


@njit(cache=True)
def _bin_stats_kernel(idx: NDArray[np.int64], a: F64, c: F64, z: F64, n_bins: int) -> F64:
    """Per bin of ``idx`` (n,): count, median of ``a``, 3rd/50th/97th percentile of ``c`` and
    95th of ``z`` (nearest rank; NaN where empty) as rows of a (6, n_bins) array."""
    counts = np.zeros(n_bins, np.int64)
    for i in range(len(idx)):
        counts[idx[i]] += 1
    starts = np.zeros(n_bins + 1, np.int64)
    for k in range(n_bins):
        starts[k + 1] = starts[k] + counts[k]
    fill = starts[:-1].copy()
    order = np.empty(len(idx), np.int64)
    for i in range(len(idx)):
        order[fill[idx[i]]] = i
        fill[idx[i]] += 1
    out = np.full((6, n_bins), np.nan)
    for k in range(n_bins):
        n = counts[k]
        out[0, k] = n
        if n == 0:
            continue
        sel = order[starts[k] : starts[k + 1]]
        va, vc, vz = np.sort(a[sel]), np.sort(c[sel]), np.sort(z[sel])
        out[1, k] = va[int(np.round((n - 1) * 0.5))]
        out[2, k] = vc[int(np.round((n - 1) * 0.03))]
        out[3, k] = vc[int(np.round((n - 1) * 0.5))]
        out[4, k] = vc[int(np.round((n - 1) * 0.97))]
        out[5, k] = vz[int(np.round((n - 1) * 0.95))]
    return out


def centre_line(points_box: F64, axes: F64, centroid: F64, p: SegmentationParams) -> CentreLine:
    """Segment-wise fit of a hose's axis: bins of ``p.bin`` along the principal axis; per bin the
    median position along and across, the top surface (95th percentile of z) minus one hose
    radius, and the visible width (3rd to 97th percentile across)."""
    local = (points_box - centroid) @ axes
    a = local[:, 0]
    n_bins = max(int(np.ceil((a.max() - a.min()) / p.bin)), 1)
    idx = np.minimum(((a - a.min()) / p.bin).astype(np.int64), n_bins - 1)
    counts, a_med, c_lo, c_med, c_hi, top = _bin_stats_kernel(
        idx,
        np.ascontiguousarray(a),
        np.ascontiguousarray(local[:, 1]),
        np.ascontiguousarray(points_box[:, 2]),
        n_bins,
    )
    keep = counts >= 15
    if keep.sum() < 2:
        return CentreLine(np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros(0))
    xy = centroid[:2] + a_med[keep, None] * axes[:2, 0] + c_med[keep, None] * axes[:2, 1]
    line = np.column_stack([xy, top[keep] - PIPE.outer_radius])
    widths = (c_hi - c_lo)[keep]
    seg = np.linalg.norm(np.diff(line[:, :2], axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    d = np.diff(line[:, :2], axis=0)
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    curv = np.zeros(len(line))
    if len(heading) >= 2:
        k_mid = np.abs(np.diff(heading)) / np.maximum(0.5 * (seg[1:] + seg[:-1]), 1e-6)
        curv[1:-1] = k_mid
        curv[0], curv[-1] = k_mid[0], k_mid[-1]
    return CentreLine(line, s, widths, curv)


def fit_cylinders(line: CentreLine, tol: float) -> tuple[F64, ...]:
    """Split a centre line into straight pieces (recursive split at the farthest point while it
    lies more than ``tol`` m off the chord). Returns (2, 3) end points per piece (box frame)."""
    pts = line.points_box
    if len(pts) < 2:
        return ()
    out: list[F64] = []

    def split(i: int, j: int) -> None:
        a, b = pts[i], pts[j]
        ab = b - a
        L = float(np.linalg.norm(ab))
        if j - i >= 2 and L > 0:
            r = pts[i + 1 : j] - a
            dist = np.linalg.norm(r - np.outer(r @ ab / L**2, ab), axis=1)
            k = int(np.argmax(dist))
            if dist[k] > tol:
                split(i, i + 1 + k)
                split(i + 1 + k, j)
                return
        out.append(np.stack([a, b]))

    split(0, len(pts) - 1)
    return tuple(out)


def _ends(line: CentreLine | None) -> list[tuple[F64, F64]]:
    """(end point (3,), outward unit tangent (2,)) of both ends of a centre line."""
    if line is None or len(line.points_box) < 2:
        return []
    q = line.points_box
    k = min(2, len(q) - 1)
    out = []
    for end, inner in ((q[0], q[k]), (q[-1], q[-1 - k])):
        t = end[:2] - inner[:2]
        n = float(np.linalg.norm(t))
        if n > 0:
            out.append((end, t / n))
    return out


def end_slopes(line: CentreLine | None, n_ends: int, p: SegmentationParams) -> F64:
    """Outward height slopes dz/ds (n_ends,) of a piece's ends: per end of its centre line (in
    :func:`_ends`' order), the least-squares slope of the axis height over arc length across
    its last ``slope_bins`` bins, going outward, clipped to ±1. Zeros where the ends are not
    the centre line's (pieces shorter than ``short_piece``, see :func:`piece_ends`; an end
    missing) or the line has fewer than 3 bins: a level end."""
    out = np.zeros(n_ends)
    if line is None or n_ends != 2 or line.length < p.short_piece or len(line.s) < 3:
        return out
    m = min(p.slope_bins, len(line.s))
    for e, (s, z) in enumerate(
        ((-line.s[:m], line.points_box[:m, 2]), (line.s[-m:], line.points_box[-m:, 2]))
    ):
        ds = s - s.mean()
        out[e] = np.clip(float(ds @ (z - z.mean())) / max(float(ds @ ds), 1e-12), -1.0, 1.0)
    return out


def piece_ends(
    line: CentreLine | None, points_box: F64, normals_box: F64, p: SegmentationParams
) -> list[tuple[F64, F64]]:
    """(axis end point (3,), outward unit tangent (2,)) of both ends of a hose piece (box frame).

    A cylinder's normals all lie across its axis, so the local axis is the direction of least
    spread of the normals. Pieces at least ``short_piece`` long: the ends of their centre line,
    each turned to the axis of the normals within ``end_radius`` of it (when that is within 45°:
    the bins of an end cut obliquely by an occluder's edge bend the centre line) and moved out
    to the last visible point along it (bin centres stop short of the end). Shorter pieces (a
    patch of a hose seen between two hoses lying across it) are about as wide as long, so their
    principal axis says little: the axis of all their normals, the ends at the extremes of the
    points along it, at the axis height. ``points_box`` (n, 3) m and ``normals_box`` (n, 3)
    unit (NaN rows: no normal) of the piece. Where the normals do not fix an axis (fewer than
    30, spread below ``short_min_spread``, axis steeper than 45°) the centre line's ends are
    kept."""
    ok = np.all(np.isfinite(normals_box), axis=1)
    if line is not None and line.length >= p.short_piece:
        out = []
        for pt, t0 in _ends(line):
            near = ok & (np.hypot(*(points_box[:, :2] - pt[:2]).T) <= p.end_radius)
            t, q = t0, pt
            if near.sum() >= 30:
                n = normals_box[near]
                evals, evecs = np.linalg.eigh(n.T @ n / len(n))
                ax = evecs[:, 0]
                if np.linalg.norm(ax[:2]) >= 0.7 and evals[1] >= p.short_min_spread:
                    ax2 = ax[:2] / np.linalg.norm(ax[:2])
                    ax2 = ax2 if ax2 @ t0 >= 0 else -ax2
                    if ax2 @ t0 >= np.cos(np.deg2rad(45.0)):
                        t = ax2
                ext = float(np.max((points_box[near, :2] - pt[:2]) @ t))
                q = np.array([*(pt[:2] + max(ext, 0.0) * t), pt[2]])
            out.append((q, t))
        return out
    if ok.sum() < 30 or len(points_box) < 30:
        return _ends(line)
    n = normals_box[ok]
    evals, evecs = np.linalg.eigh(n.T @ n / len(n))
    axis = evecs[:, 0]
    t = axis[:2] / max(float(np.linalg.norm(axis[:2])), 1e-9)
    if np.linalg.norm(axis[:2]) < 0.7 or evals[1] < p.short_min_spread:
        return _ends(line)
    xy = points_box[:, :2]
    c = xy.mean(axis=0)
    s = (xy - c) @ t
    z = points_box[:, 2]
    z95 = np.partition(z, int(0.95 * (len(z) - 1)))[int(0.95 * (len(z) - 1))]
    za = float(z95) - PIPE.outer_radius
    lo, hi = np.percentile(s, [2.0, 98.0])
    return [
        (np.array([*(c + lo * t), za]), -t),
        (np.array([*(c + hi * t), za]), t),
    ]


def join_costs(
    a: F64,
    ta: F64,
    b: F64,
    tb: F64,
    hm: HeightMap,
    p: SegmentationParams,
    sa: F64 | None = None,
    sb: F64 | None = None,
) -> F64:
    """Costs (m,) of joining hose ends ``a`` (m, 3) to ``b`` (m, 3) across a hidden stretch:
    minus the log-odds that they are one hose (negative: the join is likelier than not), +inf
    where they cannot be one hose. ``a``/``b`` are axis end points (box frame, m), ``ta``/``tb``
    (m, 2) their outward unit tangents, ``sa``/``sb`` (m,) their outward height slopes
    (:func:`end_slopes`; default level). The hidden axis is taken straight from ``a`` to ``b``;
    gates: gap at most ``merge_gap``, both tangents within ``merge_angle_deg`` of it. The
    log-odds are quadratic (``merge_weights``: bias; the six features; the squares of the first
    four; gap × turn and gap × height step) in these features: the gap (m); the height step off the
    slopes (m: the mean over both ends of how far the other end lies above or below the end's
    height carried across the gap along its slope — a hose draped over another keeps
    descending under the occluder); the sideways offsets of each end's tangent line from the
    other end (summed, m); the turn (2 − the cosines at both ends); the share of the hidden
    axis (9 samples) where the height map lies lower than the hidden hose's top minus
    ``merge_top_tol`` (there the hose would have been seen); the least height (m) of the
    height map above that top over a band one hose radius wide around the hidden axis (unseen
    cells count 0). The products let a longer hidden stretch take a larger turn or height
    step, as a bending hose does."""
    d = b[:, :2] - a[:, :2]
    gap = np.hypot(d[:, 0], d[:, 1])
    zero = gap <= 1e-6
    u = np.where(zero[:, None], ta, d / np.maximum(gap, 1e-9)[:, None])
    ca, cb = np.sum(ta * u, axis=1), -np.sum(tb * u, axis=1)
    cos_max = np.cos(np.deg2rad(p.merge_angle_deg))
    gated = (gap > p.merge_gap) | (~zero & ((ca < cos_max) | (cb < cos_max)))
    lateral = np.abs(ta[:, 0] * d[:, 1] - ta[:, 1] * d[:, 0])
    lateral += np.abs(tb[:, 0] * d[:, 1] - tb[:, 1] * d[:, 0])
    s = np.linspace(0.1, 0.9, 9)
    side = np.column_stack([-u[:, 1], u[:, 0]])
    off = np.array([-0.5, 0.0, 0.5]) * PIPE.outer_radius
    q = (
        a[:, None, None, :2]
        + s[None, :, None, None] * d[:, None, None, :]
        + off[None, None, :, None] * side[:, None, None, :]
    )  # (m, 9, 3, 2)
    z = hm.at(q.reshape(-1, 2)).reshape(len(a), 9, 3)
    top = a[:, 2, None] + s * (b[:, 2] - a[:, 2])[:, None] + PIPE.outer_radius - p.merge_top_tol
    seen = np.isfinite(z)
    dz = b[:, 2] - a[:, 2]
    sa = np.zeros(len(a)) if sa is None else sa
    sb = np.zeros(len(a)) if sb is None else sb
    step = 0.5 * (np.abs(dz - sa * gap) + np.abs(dz + sb * gap))
    turn = 2.0 - ca - cb
    x = np.column_stack(
        [
            np.ones(len(a)),
            gap,
            step,
            lateral,
            turn,
            np.mean(seen[..., 1] & (z[..., 1] < top), axis=1),
            np.min(np.where(seen, z - top[..., None], 0.0), axis=(1, 2)),
            gap**2,
            step**2,
            lateral**2,
            turn**2,
            gap * turn,  # a turn or a height step is likelier across a longer hidden stretch
            gap * step,
        ]
    )
    cost: F64 = -(x @ np.asarray(p.merge_weights))
    cost[gated] = np.inf
    return cost


def join_cost(
    a: F64,
    ta: F64,
    b: F64,
    tb: F64,
    hm: HeightMap,
    p: SegmentationParams,
    sa: float = 0.0,
    sb: float = 0.0,
) -> float | None:
    """:func:`join_costs` of one pair of ends (``a``/``b`` (3,), ``ta``/``tb`` (2,), slopes
    ``sa``/``sb``); None when they cannot be one hose."""
    c = float(
        join_costs(a[None], ta[None], b[None], tb[None], hm, p, np.array([sa]), np.array([sb]))[0]
    )
    return None if np.isinf(c) else c


Join = tuple[float, float, int, int, int, int]  # cost, gap, piece i, its end, piece j, its end


End = tuple[int, int]  # piece, its end


class _Chains:
    """Joins taken so far: union-find of the pieces with each chain's length (visible pieces and
    gaps, m) at its root, and each joined end's partner end."""

    def __init__(self, length: list[float]) -> None:
        self.parent = list(range(len(length)))
        self.chain = list(length)
        self.partner: dict[End, End] = {}

    def copy(self) -> _Chains:
        """An independent copy."""
        out = _Chains([])
        out.parent, out.chain, out.partner = list(self.parent), list(self.chain), dict(self.partner)
        return out

    def root(self, k: int) -> int:
        """The root of piece ``k``'s chain."""
        while self.parent[k] != k:
            k = self.parent[k]
        return k

    def fits(
        self,
        join: Join,
        length: list[float],
        max_length: float,
        bridge: float,
        likely: set[frozenset[End]],
    ) -> bool:
        """Whether ``join`` can be added (see :func:`assign_joins`)."""
        _, gap, i, ei, j, ej = join
        ri, rj = self.root(i), self.root(j)
        if ri == rj or (i, ei) in self.partner or (j, ej) in self.partner:
            return False
        if self.chain[ri] + self.chain[rj] + gap > max_length:
            return False
        for (k, ek), far in (((i, ei), (j, ej)), ((j, ej), (i, ei))):
            near = self.partner.get((k, 1 - ek))
            if length[k] < bridge and near is not None and frozenset((near, far)) not in likely:
                return False
        return True

    def add(self, join: Join) -> None:
        """Take ``join``."""
        _, gap, i, ei, j, ej = join
        ri, rj = self.root(i), self.root(j)
        self.parent[rj] = ri
        self.chain[ri] += self.chain[rj] + gap
        self.partner[(i, ei)], self.partner[(j, ej)] = (j, ej), (i, ei)


def assign_joins(
    pairs: list[Join],
    length: list[float],
    max_length: float,
    bridge: float = 0.0,
    max_nodes: int = 2000,
) -> list[Join]:
    """The set of joins among candidate ``pairs`` (cost < 0 each, from :func:`join_cost`) of
    least total cost — the likeliest grouping when the joins' log-odds add up — with each end
    in at most one join, no cycles, no chain of pieces (``length`` m each) and gaps longer
    than ``max_length`` m, and a piece shorter than ``bridge`` m joined at both ends only where
    the two ends it bridges are a candidate join themselves (a patch seen between two hoses
    lying across one hose continues that hose's course: so do 334 of the 335 right pairs of
    joins through a piece under 6 cm on the dev views, 65 % of the wrong ones).

    Branch and bound over the ends: the free end with the likeliest join either takes one of
    its joins or stays open; the bound is half the sum over the free ends of their likeliest
    join to another free end. Starts from the joins taken cheapest first, so a search cut off
    after ``max_nodes`` nodes returns nothing worse than those. Returned in order of cost.
    (Taken cheapest first, an end of a short patch can take a join that leaves two likelier
    ones of its neighbours undone.)"""
    pairs = sorted(q for q in pairs if q[0] < 0.0)
    likely = {frozenset(((i, ei), (j, ej))) for _, _, i, ei, j, ej in pairs}
    greedy = _Chains(length)
    best: list[int] = []
    for m, join in enumerate(pairs):
        if greedy.fits(join, length, max_length, bridge, likely):
            greedy.add(join)
            best.append(m)
    best_cost = sum(pairs[m][0] for m in best)
    at: dict[End, list[int]] = {}
    for m, (_, _, i, ei, j, ej) in enumerate(pairs):
        at.setdefault((i, ei), []).append(m)
        at.setdefault((j, ej), []).append(m)
    nodes = 0

    def other(m: int, e: End) -> End:
        _, _, i, ei, j, ej = pairs[m]
        return (j, ej) if (i, ei) == e else (i, ei)

    def search(free: frozenset[End], taken: list[int], cost: float, state: _Chains) -> None:
        nonlocal best_cost, best, nodes
        nodes += 1
        if cost < best_cost - 1e-9:
            best_cost, best = cost, list(taken)
        bound, pick, pick_cost = 0.0, None, 0.0
        for e in free:
            m = next((m for m in at[e] if other(m, e) in free), None)  # at[e] is by cost
            if m is not None:
                bound += 0.5 * pairs[m][0]
                if pairs[m][0] < pick_cost:
                    pick, pick_cost = e, pairs[m][0]
        if pick is None or cost + bound >= best_cost - 1e-9 or nodes >= max_nodes:
            return
        for m in at[pick]:
            o = other(m, pick)
            if o in free and state.fits(pairs[m], length, max_length, bridge, likely):
                nxt = state.copy()
                nxt.add(pairs[m])
                search(free - {pick, o}, [*taken, m], cost + pairs[m][0], nxt)
        search(free - {pick}, taken, cost, state)

    search(frozenset(at), [], 0.0, _Chains(length))
    return [pairs[m] for m in sorted(best)]


def merge_occluded(
    lines: list[CentreLine | None],
    hm: HeightMap,
    p: SegmentationParams,
    ends_of: list[list[tuple[F64, F64]]] | None = None,
) -> list[list[int]]:
    """Groups of segment indices that are one hose cut by something lying across it.

    Every pair of ends of different pieces gets a :func:`join_cost`; of the joins likelier than
    not (cost < 0) the set of least total cost is taken (:func:`assign_joins`: each end used
    once, no cycles, the joined length — visible pieces and gaps — at most ``merge_max_length``
    hoses, a piece shorter than ``short_piece`` joined at both ends only between two ends that
    are a likely join themselves).
    ``ends_of``: per piece its (end point (3,), outward tangent (2,)) pairs
    (:func:`piece_ends`); default the ends of ``lines``. The ends' height slopes come from
    ``lines`` (:func:`end_slopes`).
    """
    if ends_of is None:
        ends_of = [_ends(line) for line in lines]
    ends = [(k, e, pt, t) for k, ee in enumerate(ends_of) for e, (pt, t) in enumerate(ee)]
    slopes = [end_slopes(line, len(ee), p) for line, ee in zip(lines, ends_of, strict=True)]
    pairs: list[Join] = []
    if ends:
        xy = np.array([pt[:2] for _, _, pt, _ in ends])
        tan = np.array([t for _, _, _, t in ends])
        d = xy[None, :, :] - xy[:, None, :]  # (m, n): from end m to end n
        gap = np.hypot(d[..., 0], d[..., 1])
        u = d / np.maximum(gap, 1e-9)[..., None]
        cos_max = np.cos(np.deg2rad(p.merge_angle_deg))
        facing = (np.einsum("mk,mnk->mn", tan, u) >= cos_max) & (
            np.einsum("nk,mnk->mn", tan, -u) >= cos_max
        )  # join_cost's angle gate, for all pairs at once
        near = (gap <= p.merge_gap) & (facing | (gap <= 1e-6))
        piece = np.array([k for k, _, _, _ in ends])
        near &= piece[:, None] != piece[None, :]
        ms, ns = np.nonzero(np.triu(near, 1))
        pts = np.array([pt for _, _, pt, _ in ends])
        slope = np.array([slopes[k][e] for k, e, _, _ in ends])
        costs = join_costs(pts[ms], tan[ms], pts[ns], tan[ns], hm, p, slope[ms], slope[ns])
        for m, n, c in zip(ms, ns, costs, strict=True):
            if c < 0.0:
                (i, ei, _, _), (j, ej, _, _) = ends[m], ends[n]
                pairs.append((float(c), float(gap[m, n]), i, ei, j, ej))
    length = [0.0 if line is None else line.length for line in lines]
    joins = assign_joins(pairs, length, p.merge_max_length * PIPE.length, p.short_piece)
    parent = list(range(len(lines)))

    def root(k: int) -> int:
        while parent[k] != k:
            k = parent[k]
        return k

    for _, _, i, _, j, _ in joins:
        parent[root(j)] = root(i)
    groups: dict[int, list[int]] = {}
    for k in range(len(lines)):
        groups.setdefault(root(k), []).append(k)
    return list(groups.values())


__all__ = [
    "Join",
    "assign_joins",
    "centre_line",
    "end_slopes",
    "fit_cylinders",
    "join_cost",
    "join_costs",
    "merge_occluded",
    "piece_ends",
]
