"""3-D lines from edge points (paper §4.1): sequential RANSAC, then connectivity and length checks.

:func:`detect_lines` repeats: draw two-point hypotheses (point p, direction q − p), count the
points within ε_d of each line, refit the best line to its inliers by least squares, keep it if
it has enough inliers and remove them; it stops when too few points remain or no line reaches
the minimum in ``max_failures`` fresh rounds in a row. Pairs farther apart than
``pair_max_dist`` (or closer than ``pair_min_dist``) are redrawn, which makes both points of a
hypothesis likely to lie on the same edge; hypotheses are first scored on a random preview
subset, the best few on a larger one and only the winner on all points (preemptive RANSAC).
The whole loop is one numba
kernel; its uniform draws come from the caller's ``np.random.Generator``, so a seed fixes the
result.

:func:`split_line` cuts a line's inliers into connected segments (an occluder leaves a gap);
:func:`validate_segments` keeps segments with enough points and a plausible length.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]


@dataclass(frozen=True)
class LineParams:
    """RANSAC settings.

    ``eps_d`` (m): inlier distance to the line. ``min_inliers``: a line needs at least this many.
    ``min_points``: stop when fewer points remain. ``n_hypotheses`` per line are scored on
    ``preview`` random points, the best ``n_verified`` of them on ``verify`` others, the winner
    on all (a winner whose sampled share promises fewer than half of ``min_inliers`` fails).
    ``pair_min_dist`` and ``pair_max_dist`` (m): distance range of the two points of a
    hypothesis. ``refits``:
    least-squares refits of the best line. ``max_lines``: at most this many lines.
    ``max_failures``: stop after this many rounds in a row found no line (each round draws
    fresh hypotheses, so one unlucky round does not end the search).
    """

    eps_d: float = 0.005
    min_inliers: int = 15
    min_points: int = 30
    n_hypotheses: int = 96
    n_verified: int = 4
    preview: int = 400
    verify: int = 2000
    pair_min_dist: float = 0.03
    pair_max_dist: float = 0.25
    refits: int = 1
    max_lines: int = 60
    max_failures: int = 3


@dataclass(frozen=True)
class Line3D:
    """An infinite 3-D line: ``point`` (3,) and unit ``direction`` (3,) in m in the points' frame.

    ``inliers`` (k,) int64 indexes the point array the line was fitted to.
    """

    point: F64
    direction: F64
    inliers: I64


@dataclass(frozen=True)
class LineSegment:
    """A connected piece of a line: ``start``/``end`` (3,) in m, unit ``direction`` (3,) from start
    to end, ``inliers`` (k,) int64 into the edge point array, ``line_index`` of its parent line.
    """

    start: F64
    end: F64
    direction: F64
    inliers: I64
    line_index: int

    @property
    def length(self) -> float:
        """Length in m."""
        return float(np.linalg.norm(self.end - self.start))

    @property
    def centre(self) -> F64:
        """Midpoint (3,) in m."""
        return 0.5 * (self.start + self.end)


@njit(cache=True, fastmath=True)
def _count_inliers(X: F64, Y: F64, Z: F64, p0: F64, dirs: F64, eps2: float) -> I64:
    """Number of the points (X, Y, Z) (each (n,)) within sqrt(eps2) of each line (p0[k],
    dirs[k]); the inner loop runs over contiguous coordinates so that it vectorizes."""
    k = p0.shape[0]
    counts = np.zeros(k, dtype=np.int64)
    for h in range(k):
        ax, ay, az = p0[h, 0], p0[h, 1], p0[h, 2]
        dx, dy, dz = dirs[h, 0], dirs[h, 1], dirs[h, 2]
        c = 0
        for i in range(X.size):
            vx, vy, vz = X[i] - ax, Y[i] - ay, Z[i] - az
            cx = vy * dz - vz * dy
            cy = vz * dx - vx * dz
            cz = vx * dy - vy * dx
            c += cx * cx + cy * cy + cz * cz < eps2
        counts[h] = c
    return counts


@njit(cache=True)
def _gather(AX: F64, AY: F64, AZ: F64, idx: I64, X: F64, Y: F64, Z: F64) -> None:
    """Coordinates ``AX[idx]``, ``AY[idx]``, ``AZ[idx]`` into X, Y, Z (each ≥ idx.size long)."""
    for k in range(idx.size):
        X[k] = AX[idx[k]]
        Y[k] = AY[idx[k]]
        Z[k] = AZ[idx[k]]


def fit_line(points: F64) -> tuple[F64, F64]:
    """Least-squares line (centroid (3,), unit principal direction (3,)) through points (n, 3)."""
    c, d = np.zeros(3), np.zeros(3)
    p = np.ascontiguousarray(points, dtype=np.float64)
    _fit_line_kernel(p, np.arange(p.shape[0]), c, d)
    return c, d


def voxel_downsample(points: F64, voxel: float) -> I64:
    """Indices of one point per occupied voxel (edge ``voxel`` in m), in ascending order."""
    if points.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    key = np.floor(points / voxel).astype(np.int64)
    key -= key.min(axis=0)
    dims = key.max(axis=0) + 1
    flat = (key[:, 0] * dims[1] + key[:, 1]) * dims[2] + key[:, 2]
    _, first = np.unique(flat, return_index=True)
    return np.sort(first).astype(np.int64)


@njit(cache=True)
def _fit_line_kernel(points: F64, idx: I64, c: F64, d: F64) -> None:
    """Centroid into ``c`` (3,) and principal direction into ``d`` (3,) of points[idx]."""
    k = idx.size
    c[:] = 0.0
    for i in range(k):
        c += points[idx[i]]
    c /= k
    cov = np.zeros((3, 3))
    for i in range(k):
        v = points[idx[i]] - c
        for a in range(3):
            for b in range(3):
                cov[a, b] += v[a] * v[b]
    _, vecs = np.linalg.eigh(cov)
    d[:] = vecs[:, 2]


@njit(cache=True)
def _ransac_kernel(
    points: F64,
    U: F64,
    eps: float,
    min_inliers: int,
    min_points: int,
    n_hyp: int,
    n_verified: int,
    preview: int,
    verify: int,
    dmin: float,
    dmax: float,
    refits: int,
    max_lines: int,
    max_failures: int,
) -> tuple[I64, F64, F64, int]:
    """Sequential RANSAC; ``U`` (rounds, 16 n_hyp + preview + verify) holds the uniform draws,
    one row per round (a round finds one line or fails).

    All hypotheses are scored on ``preview`` random active points, the best ``n_verified`` on
    ``verify`` others, and only the winner on all of them. Returns a line label per point (−1:
    none), line points and directions (max_lines, 3) and the number of lines.
    """
    n = points.shape[0]
    label = np.full(n, -1, dtype=np.int64)
    line_p = np.zeros((max_lines, 3))
    line_d = np.zeros((max_lines, 3))
    act = np.arange(n)
    na = n
    # Coordinates of the active points, compacted with ``act`` (contiguous passes).
    AX = np.ascontiguousarray(points[:, 0])
    AY = np.ascontiguousarray(points[:, 1])
    AZ = np.ascontiguousarray(points[:, 2])
    eps2 = eps * eps
    hp = np.zeros((n_hyp, 3))
    hd = np.zeros((n_hyp, 3))
    sub = np.empty(max(preview, verify), dtype=np.int64)
    X = np.empty(n)
    Y = np.empty(n)
    Z = np.empty(n)
    inl = np.zeros(n, dtype=np.bool_)  # per active position
    n_lines = 0
    c = np.zeros(3)
    d = np.zeros(3)
    fails = 0
    for rnd in range(U.shape[0]):
        if n_lines >= max_lines or na < max(min_points, min_inliers) or fails >= max_failures:
            break
        u = U[rnd]
        nh = 0
        for t in range(8 * n_hyp):
            if nh == n_hyp:
                break
            ia, ib = int(u[2 * t] * na), int(u[2 * t + 1] * na)
            v0, v1, v2 = AX[ib] - AX[ia], AY[ib] - AY[ia], AZ[ib] - AZ[ia]
            length = np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
            if dmin < length < dmax:
                hp[nh, 0], hp[nh, 1], hp[nh, 2] = AX[ia], AY[ia], AZ[ia]
                hd[nh, 0], hd[nh, 1], hd[nh, 2] = v0 / length, v1 / length, v2 / length
                nh += 1
        if nh == 0:
            fails += 1
            continue
        # Preemptive scoring: all hypotheses on a preview, the best few on a larger sample.
        top = np.arange(nh)
        if na > preview:
            for k in range(preview):
                sub[k] = int(u[16 * n_hyp + k] * na)
            _gather(AX, AY, AZ, sub[:preview], X, Y, Z)
            cnt = _count_inliers(X[:preview], Y[:preview], Z[:preview], hp[:nh], hd[:nh], eps2)
            top = np.argsort(-cnt)[:n_verified]
        if na > verify:
            for k in range(verify):
                sub[k] = int(u[16 * n_hyp + preview + k] * na)
            _gather(AX, AY, AZ, sub[:verify], X, Y, Z)
            cnt = _count_inliers(X[:verify], Y[:verify], Z[:verify], hp[top], hd[top], eps2)
            k_best = top[int(np.argmax(cnt))]
            if cnt.max() * na < min_inliers * verify * 0.5:
                fails += 1
                continue
        else:
            cnt = _count_inliers(AX[:na], AY[:na], AZ[:na], hp[top], hd[top], eps2)
            k_best = top[int(np.argmax(cnt))]
        c[:] = hp[k_best]
        d[:] = hd[k_best]
        m = _mark_within(AX, AY, AZ, na, c, d, eps2, inl)
        for _ in range(refits):
            if m < 2:
                break
            _fit_line_marked(AX, AY, AZ, na, inl, c, d)
            m = _mark_within(AX, AY, AZ, na, c, d, eps2, inl)
        if m < min_inliers:
            fails += 1
            continue
        fails = 0
        # Label the inliers and compact the active set in place.
        j = 0
        for i in range(na):
            q = act[i]
            if inl[i]:
                label[q] = n_lines
            else:
                act[j] = q
                AX[j], AY[j], AZ[j] = AX[i], AY[i], AZ[i]
                j += 1
        na = j
        line_p[n_lines] = c
        line_d[n_lines] = d
        n_lines += 1
    return label, line_p, line_d, n_lines


@njit(cache=True)
def _mark_within(
    AX: F64, AY: F64, AZ: F64, na: int, c: F64, d: F64, eps2: float, inl: NDArray[np.bool_]
) -> int:
    """Set ``inl[i]`` for the first ``na`` points (AX, AY, AZ)[i] within sqrt(eps2) of the line
    (c, d); returns how many."""
    m = 0
    for i in range(na):
        vx, vy, vz = AX[i] - c[0], AY[i] - c[1], AZ[i] - c[2]
        t = vx * d[0] + vy * d[1] + vz * d[2]
        r0, r1, r2 = vx - t * d[0], vy - t * d[1], vz - t * d[2]
        inl[i] = r0 * r0 + r1 * r1 + r2 * r2 < eps2
        m += inl[i]
    return m


@njit(cache=True)
def _fit_line_marked(
    AX: F64, AY: F64, AZ: F64, na: int, inl: NDArray[np.bool_], c: F64, d: F64
) -> None:
    """Least-squares line (centroid ``c``, direction ``d``) of the marked first ``na`` points."""
    k = 0
    c[:] = 0.0
    for i in range(na):
        if inl[i]:
            c[0] += AX[i]
            c[1] += AY[i]
            c[2] += AZ[i]
            k += 1
    c /= k
    cov = np.zeros((3, 3))
    v = np.zeros(3)
    for i in range(na):
        if inl[i]:
            v[0], v[1], v[2] = AX[i] - c[0], AY[i] - c[1], AZ[i] - c[2]
            for a in range(3):
                for b in range(3):
                    cov[a, b] += v[a] * v[b]
    _, vecs = np.linalg.eigh(cov)
    d[:] = vecs[:, 2]


def detect_lines(points: F64, params: LineParams, rng: np.random.Generator) -> tuple[Line3D, ...]:
    """Sequential RANSAC lines in points (n, 3); each point belongs to at most one line."""
    assert points.ndim == 2 and points.shape[1] == 3, points.shape
    if points.shape[0] == 0:
        return ()
    rounds = params.max_lines + 4 * params.max_failures
    U = rng.random((rounds, 16 * params.n_hypotheses + params.preview + params.verify))
    label, lp, ld, n = _ransac_kernel(
        np.ascontiguousarray(points, dtype=np.float64),
        U,
        params.eps_d,
        params.min_inliers,
        params.min_points,
        params.n_hypotheses,
        params.n_verified,
        params.preview,
        params.verify,
        params.pair_min_dist,
        params.pair_max_dist,
        params.refits,
        params.max_lines,
        params.max_failures,
    )
    order = np.argsort(label, kind="stable")
    bounds = np.searchsorted(label[order], np.arange(n + 1))
    return tuple(
        Line3D(
            point=lp[k].copy(),
            direction=ld[k].copy(),
            inliers=np.sort(order[bounds[k] : bounds[k + 1]]),
        )
        for k in range(n)
    )


@njit(cache=True)
def _split_kernel(
    points: F64,
    idx: I64,
    bounds: I64,
    line_p: F64,
    line_d: F64,
    max_gap: float,
    min_count: int,
) -> tuple[I64, I64, F64, F64, F64]:
    """Connected segments of the lines whose inliers are ``idx[bounds[k]:bounds[k + 1]]``.

    Returns the inliers sorted along each line (same layout as ``idx``), and per segment: its
    line and its range in that array (n_seg, 3), its centroid and unit principal direction
    (n_seg, 3) each, and the extent (n_seg, 2) of its points along that direction.
    """
    n_lines = bounds.size - 1
    out = np.empty(idx.size, dtype=np.int64)
    info = np.empty((idx.size, 3), dtype=np.int64)
    cs = np.empty((idx.size, 3))
    ds = np.empty((idx.size, 3))
    ext = np.empty((idx.size, 2))
    c = np.zeros(3)
    d = np.zeros(3)
    n_seg = 0
    for k in range(n_lines):
        a, b = bounds[k], bounds[k + 1]
        m = b - a
        if m == 0:
            continue
        t = np.empty(m)
        for i in range(m):
            q = idx[a + i]
            t[i] = (
                (points[q, 0] - line_p[k, 0]) * line_d[k, 0]
                + (points[q, 1] - line_p[k, 1]) * line_d[k, 1]
                + (points[q, 2] - line_p[k, 2]) * line_d[k, 2]
            )
        order = np.argsort(t)
        for i in range(m):
            out[a + i] = idx[a + order[i]]
        s0 = 0
        for i in range(1, m + 1):
            if i < m and t[order[i]] - t[order[i - 1]] <= max_gap:
                continue
            if i - s0 >= min_count:
                part = out[a + s0 : a + i]
                _fit_line_kernel(points, part, c, d)
                if d[0] * line_d[k, 0] + d[1] * line_d[k, 1] + d[2] * line_d[k, 2] < 0:
                    d[:] = -d
                lo, hi = np.inf, -np.inf
                for q in part:
                    sq = (
                        (points[q, 0] - c[0]) * d[0]
                        + (points[q, 1] - c[1]) * d[1]
                        + (points[q, 2] - c[2]) * d[2]
                    )
                    lo = min(lo, sq)
                    hi = max(hi, sq)
                info[n_seg, 0] = k
                info[n_seg, 1] = a + s0
                info[n_seg, 2] = a + i
                cs[n_seg] = c
                ds[n_seg] = d
                ext[n_seg, 0] = lo
                ext[n_seg, 1] = hi
                n_seg += 1
            s0 = i
    return out, info[:n_seg], cs[:n_seg], ds[:n_seg], ext[:n_seg]


def _split_lines(
    points: F64, lines: tuple[Line3D, ...], max_gap: float, min_inliers: int, first_index: int
) -> list[LineSegment]:
    """:func:`split_line` of several lines at once; line k gets ``line_index`` first_index + k."""
    if not lines:
        return []
    idx = np.concatenate([ln.inliers for ln in lines]).astype(np.int64)
    bounds = np.concatenate([[0], np.cumsum([ln.inliers.size for ln in lines])]).astype(np.int64)
    srt, info, cs, ds, ext = _split_kernel(
        np.ascontiguousarray(points, dtype=np.float64),
        idx,
        bounds,
        np.array([ln.point for ln in lines], dtype=np.float64),
        np.array([ln.direction for ln in lines], dtype=np.float64),
        max_gap,
        max(min_inliers, 2),
    )
    return [
        LineSegment(
            start=cs[i] + ext[i, 0] * ds[i],
            end=cs[i] + ext[i, 1] * ds[i],
            direction=ds[i].copy(),
            inliers=srt[info[i, 1] : info[i, 2]],
            line_index=first_index + int(info[i, 0]),
        )
        for i in range(info.shape[0])
    ]


def split_line(
    points: F64, line: Line3D, max_gap: float, min_inliers: int, line_index: int = 0
) -> list[LineSegment]:
    """Connected segments of a line's inliers: split where consecutive points along the line are
    more than ``max_gap`` (m) apart, drop clusters with fewer than ``min_inliers`` points, and refit
    each remaining cluster by least squares.
    """
    return _split_lines(points, (line,), max_gap, min_inliers, line_index)


@dataclass(frozen=True)
class SegmentParams:
    """Validation settings: ``max_gap`` (m) splits a line; ``min_inliers`` per segment;
    ``length_tolerance``: a segment may be this fraction longer than the model's longest edge;
    ``min_length_ratio``: and must reach this fraction of its shortest edge (see containers.py).
    ``merge_dist`` (m) / ``merge_angle_deg``: segments this close and parallel whose extents
    overlap are one edge (colour, occluding and crease points of one edge give separate lines).
    """

    max_gap: float = 0.025
    min_inliers: int = 15
    length_tolerance: float = 0.2
    min_length_ratio: float = 0.35
    merge_dist: float = 0.008
    merge_angle_deg: float = 3.0


def connected_segments(
    points: F64, lines: tuple[Line3D, ...], params: SegmentParams
) -> tuple[LineSegment, ...]:
    """All lines split into connected segments (:func:`split_line`), duplicates merged."""
    segs = _split_lines(points, lines, params.max_gap, params.min_inliers, 0)
    return tuple(merge_segments(points, segs, params.merge_dist, params.merge_angle_deg))


def filter_by_length(
    segments: tuple[LineSegment, ...], min_length: float, max_length: float
) -> tuple[LineSegment, ...]:
    """Segments whose length lies in [min_length, max_length] (m)."""
    return tuple(s for s in segments if min_length <= s.length <= max_length)


def validate_segments(
    points: F64,
    lines: tuple[Line3D, ...],
    min_length: float,
    max_length: float,
    params: SegmentParams,
) -> tuple[LineSegment, ...]:
    """Connected segments of all lines whose length lies in [min_length, max_length] (m)."""
    return filter_by_length(connected_segments(points, lines, params), min_length, max_length)


def _same_edge_matrix(segs: list[LineSegment], dist: float, cos_tol: float) -> NDArray[np.bool_]:
    """(n, n) bool: segment j is parallel to i, its ends and centre lie within ``dist`` of i's
    line, and their extents along i overlap."""
    D = np.array([s.direction for s in segs])
    C = np.array([s.centre for s in segs])
    P = np.array([[s.start, s.end, s.centre] for s in segs])  # (n, 3, 3)
    V = P[None, :, :, :] - C[:, None, None, :]  # (i, j, 3 points, 3)
    t = np.einsum("ijpk,ik->ijp", V, D)
    r = np.linalg.norm(V - t[..., None] * D[:, None, None, :], axis=3)
    half = np.array([s.length / 2 for s in segs])
    overlap = (t[..., :2].min(axis=2) <= half[:, None]) & (t[..., :2].max(axis=2) >= -half[:, None])
    return (np.abs(D @ D.T) >= cos_tol) & (r.max(axis=2) <= dist) & overlap


def merge_segments(
    points: F64, segments: list[LineSegment], dist: float, angle_deg: float
) -> list[LineSegment]:
    """Merge overlapping parallel segments closer than ``dist`` (m) into the longest of them.

    Segments are taken longest first; each joins the first kept segment it matches (matching is
    tested against the original segments, so merges do not chain) or is kept itself. Merged
    groups are refitted by least squares.
    """
    if not segments:
        return []
    segs = sorted(segments, key=lambda s: -s.length)
    same = _same_edge_matrix(segs, dist, float(np.cos(np.deg2rad(angle_deg))))
    groups: dict[int, list[int]] = {}
    is_rep = np.zeros(len(segs), dtype=bool)
    for k in range(len(segs)):
        reps = np.flatnonzero(is_rep[:k] & same[:k, k])  # groups in order of creation
        if reps.size:
            groups[int(reps[0])].append(k)
        else:
            groups[k] = [k]
            is_rep[k] = True
    out: list[LineSegment] = []
    for g, members in groups.items():
        o = segs[g]
        if len(members) == 1:
            out.append(o)
            continue
        pi = np.concatenate([segs[m].inliers for m in members])
        c, d = fit_line(points[pi])
        if d @ o.direction < 0:
            d = -d
        t = (points[pi] - c) @ d
        out.append(LineSegment(c + t.min() * d, c + t.max() * d, d, pi, o.line_index))
    return out
