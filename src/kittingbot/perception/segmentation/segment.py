"""Part segmentation inside a detected container (paper §4.2), from one wrist RGB-D frame.

1. Content extraction: the depth image is back-projected into the container frame (pose from
   container detection) and only the points inside the inner walls, above the floor (and above
   a slotted insert's blocks) are kept, as an organized cloud (one point per pixel).
2. Engine supports: Euclidean clustering of the content (neighbours within ``support_link`` m,
   searched in a ``support_window_px`` pixel window so that the shiny metal's depth dropouts do
   not split a part).
3. Engine pipes: the hoses touch each other in the pile, so a plain distance threshold merges
   them: the points are smoothed (edge-preserving), crease pixels (lower than their
   surroundings: the groove between two touching hoses, the ground beside a hose on top) are
   left out and the rest is clustered by distance (clusters wider than a hose again, more
   strictly). Each cluster is then fitted segment-wise: a centre line (bins along its principal
   axis, hose axis one radius below the top surface) and straight cylinder pieces along it
   (split where the centre line leaves a cylinder by more than ``cylinder_tol``). A hose with
   another lying across it is seen as pieces: each piece's ends and outward tangents come from
   :func:`piece_ends` (the surface normals' axis, not only the principal axis: a short patch
   between two crossing hoses is as wide as it is long); pairs of piece ends are scored by
   :func:`join_cost` (log-odds that they are one hose, from the gap, the height step off the
   ends' slopes, sideways offset, turn, and whether the hidden stretch is covered by something
   higher) and the likely joins taken cheapest first into one hose at most a hose long
   (:func:`merge_occluded`; these stages live in :mod:`kittingbot.perception.hose_pieces`).
   Joined segments shorter than ``pipe_min_length`` are fragments, returned as ``UNKNOWN``.
4. Every kind: the kept clusters grow back over the content pixels that clustering left out
   (creases, flying pixels at edges, depth dropouts, fragments too small to be a cluster) by a
   breadth-first search that does not cross depth steps (:func:`_grow_kernel`); a segment's
   mask is that grown region, its points are its cluster's. For pipes, content left unreached
   (a strip of a hose seen between two hoses lying across it, lower than all around it) goes
   to the one pipe whose hose volume around its centre line holds it (:func:`_claim_leftovers`).
5. Every segment is checked against the part kind's geometry; segments that do not fit are
   returned as ``UNKNOWN`` and never grasped.

Frames: ``box`` is the container frame (rim top centre, x along the length, z up); outputs are
given in world (and box) as named.
"""

from __future__ import annotations

import time
from dataclasses import replace

import cv2
import numpy as np
from numpy.typing import NDArray

from kittingbot.assets.containers import ContainerModel, SlotInsert
from kittingbot.assets.parts.cad import ES1, ES2, PIPE
from kittingbot.core.records import RGBDFrame
from kittingbot.core.transforms import invert
from kittingbot.perception.segmentation.content import extract_content
from kittingbot.perception.segmentation.height_map import height_map
from kittingbot.perception.segmentation.hose_pieces import (
    CentreLine,
    centre_line,
    fit_cylinders,
    merge_occluded,
    piece_ends,
)
from kittingbot.perception.segmentation.kernels import (
    _cluster_kernel,
    _counting_sort_kernel,
    _grow_kernel,
    _normals_kernel,
    _smooth_kernel,
)
from kittingbot.perception.segmentation.params import SegmentationParams
from kittingbot.perception.segmentation.records import (
    ContainerContent,
    Cylinder,
    PartSegment,
    SegmentationFailure,
    SegmentationResult,
    SegmentKind,
)

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]
B8 = NDArray[np.bool_]
I32 = NDArray[np.int32]


def _principal_axes(points_box: F64) -> tuple[F64, F64, F64]:
    """Horizontal principal axes of box-frame points: centroid (3,), axes (3, 3), extent (3,)."""
    c = points_box.mean(axis=0)
    xy = points_box[:, :2] - c[:2]
    cov = xy.T @ xy / max(len(xy) - 1, 1)
    _, evecs = np.linalg.eigh(cov)
    a0 = evecs[:, 1]
    if a0[0] < 0 or (a0[0] == 0 and a0[1] < 0):
        a0 = -a0
    a1 = np.array([-a0[1], a0[0]])
    axes = np.zeros((3, 3))
    axes[:2, 0], axes[:2, 1], axes[2, 2] = a0, a1, 1.0
    local = (points_box - c) @ axes
    n = len(local) - 1
    k_lo, k_hi = round(0.01 * n), round(0.99 * n)  # nearest-rank 1st, 99th
    part = np.partition(local, [k_lo, k_hi], axis=0)
    lo, hi = part[k_lo], part[k_hi]
    ext = hi - lo
    return c, axes, ext


def _pixels_by_label(flat: I32, n: int) -> list[NDArray[np.int64]]:
    """Flat pixel indices of each label 0 … n − 1 (−1: none), in increasing order."""
    order, starts = _counting_sort_kernel(np.ascontiguousarray(flat), n)
    return [order[starts[k] : starts[k + 1]] for k in range(n)]


def _mask(idx: NDArray[np.int64], free: B8, fill_px: int) -> B8:
    """Mask (h, w) of the flat pixel indices ``idx``, closed over ``free`` pixels (no depth, or
    content in no cluster) up to ``fill_px``."""
    h, w = free.shape
    m = np.zeros((h, w), np.bool_)
    vs, us = idx // w, idx % w
    m[vs, us] = True
    v0, v1 = max(int(vs.min()) - fill_px, 0), min(int(vs.max()) + fill_px + 1, h)
    u0, u1 = max(int(us.min()) - fill_px, 0), min(int(us.max()) + fill_px + 1, w)
    crop = m[v0:v1, u0:u1].astype(np.uint8)
    ker = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * fill_px + 1, 2 * fill_px + 1))
    closed = cv2.morphologyEx(crop, cv2.MORPH_CLOSE, ker).astype(bool)
    m[v0:v1, u0:u1] |= closed & free[v0:v1, u0:u1]
    return m


def _classify(
    kind: SegmentKind,
    ext: F64,
    top_z: float,
    line: CentreLine | None,
    container: ContainerModel,
    min_width: float,
    min_length: float,
) -> str:
    """Empty string when the cluster fits a part of ``kind``, else why not (``min_width``: of a
    hose's visible width, in diameters)."""
    height = top_z - container.floor_z
    if kind is SegmentKind.SUPPORT:
        L = ES1.plate_length
        top_w = (ES1.plate_thickness + ES1.flange_length, ES2.plate_thickness + ES2.flange_length)
        if not 0.6 * L <= ext[0] <= 1.25 * L:
            return f"length {ext[0] * 1e3:.0f} mm is no support's {L * 1e3:.0f} mm"
        if not 0.6 * min(top_w) <= ext[1] <= max(top_w) + 0.02:
            return f"width {ext[1] * 1e3:.0f} mm is no support's top section"
        if not 0.7 * ES1.plate_height <= height <= 1.2 * ES1.plate_height:
            return f"top {height * 1e3:.0f} mm above the floor is no standing support"
        return ""
    assert line is not None
    if line.points_box.shape[0] < 3 or line.length < min_length:
        return f"{line.length * 1e3:.0f} mm seen: a fragment, too short to tell which hose"
    w = float(np.median(line.width))
    d = PIPE.outer_diameter
    if not min_width * d <= w <= 1.5 * d:
        return f"width {w * 1e3:.0f} mm is no {d * 1e3:.0f} mm hose"
    if line.length > 1.3 * PIPE.length:
        return f"{line.length * 1e3:.0f} mm long, longer than a hose"
    return ""


def _split_wide(
    P: F32,
    N: F32,
    seeds: I32,
    core_px: list[NDArray[np.int64]],
    wide: list[int],
    n: int,
    p: SegmentationParams,
) -> int:
    """Cluster again, with the stricter ``split_link`` and ``split_concave_tol``, the clusters
    ``wide`` (ids into ``seeds`` (h, w), pixels ``core_px``) that are wider than a hose: two
    hoses touching at the same height without a crease deep enough between them. A cluster
    that falls into several parts of at least ``min_points`` is replaced by them (the first
    keeps its id, the others get ids from ``n`` on; its other pixels leave ``seeds``).
    Returns the new cluster count."""
    h, w = seeds.shape
    flat = seeds.reshape(-1)
    for k in wide:
        sub = np.zeros(h * w, np.bool_)
        sub[core_px[k]] = True
        lab = np.empty((h, w), np.int32)
        m = _cluster_kernel(
            P, sub.reshape(h, w), N, p.pipe_window_px, p.split_link, p.split_concave_tol, lab
        )
        lf = lab.reshape(-1)[core_px[k]]
        counts = np.bincount(lf[lf >= 0], minlength=m)
        parts = np.flatnonzero(counts >= p.min_points)
        if len(parts) < 2:
            continue
        flat[core_px[k]] = -1
        for j, c in enumerate(parts):
            flat[core_px[k][lf == c]] = k if j == 0 else n
            n += j > 0
    return n


def _bridge_gaps(line: F64, gap: float, longest: float) -> F64:
    """Centre-line points ``line`` (n, 3) with each stretch longer than ``gap`` (a hidden
    stretch between joined pieces) and at most ``longest`` between two points that both have a
    neighbour on their far side bridged by a cubic Hermite curve (xy; z linear) that leaves and
    enters along the neighbouring pieces' headings (a hose bends smoothly under what covers
    it), in steps of about ``gap`` / 2; other stretches stay straight."""
    out = [line[:1]]
    for i in range(len(line) - 1):
        p0, p1 = line[i], line[i + 1]
        L = float(np.hypot(*(p1[:2] - p0[:2])))
        if gap < L <= longest and 0 < i < len(line) - 2:
            m0 = line[i] - line[i - 1]
            m1 = line[i + 2] - line[i + 1]
            m0 = m0[:2] / max(float(np.hypot(*m0[:2])), 1e-9) * L
            m1 = m1[:2] / max(float(np.hypot(*m1[:2])), 1e-9) * L
            t = np.linspace(0.0, 1.0, int(np.ceil(2 * L / gap)) + 1)[1:, None]
            xy = (
                (2 * t**3 - 3 * t**2 + 1) * p0[:2]
                + (t**3 - 2 * t**2 + t) * m0
                + (-2 * t**3 + 3 * t**2) * p1[:2]
                + (t**3 - t**2) * m1
            )
            out.append(np.column_stack([xy, p0[2] + t[:, 0] * (p1[2] - p0[2])]))
        else:
            out.append(line[i + 1 : i + 2])
    return np.concatenate(out)


def _claim_leftovers(
    P: F32, left: B8, lines: list[CentreLine | None], p: SegmentationParams
) -> list[NDArray[np.int64]]:
    """Flat pixel indices that each pipe segment (centre lines ``lines``, box frame; None: not a
    pipe) takes from the content ``left`` (h, w) that no segment's mask holds: a visible stretch
    of a hose that no cluster reached (a strip seen between two hoses lying across it, all of
    it lower than its surroundings, or fragments below ``min_points``). A connected component
    of at least ``claim_min_px`` pixels goes to the one segment whose hose volume holds at least
    ``claim_share`` of its points: within a hose radius plus ``claim_tol`` of the centre line
    across (through the hidden stretches of joined pieces up to ``claim_chord`` long along a
    smooth curve, :func:`_bridge_gaps`; longer ones are too uncertain), and between the axis
    and the hose's top plus ``claim_tol`` in height; components that fit none or several stay
    out."""
    out: list[NDArray[np.int64]] = [np.zeros(0, np.int64) for _ in lines]
    n, comp = cv2.connectedComponents(left.astype(np.uint8), connectivity=8)
    big = np.flatnonzero(np.bincount(comp.reshape(-1), minlength=n)[1:] >= p.claim_min_px)
    if not len(big):
        return out
    lut = np.full(n, -1, np.int32)  # component label → index among the big ones
    lut[big + 1] = np.arange(len(big), dtype=np.int32)
    flat = lut[comp.reshape(-1)]
    pts_all = P.reshape(-1, 3)
    tol = PIPE.outer_radius + p.claim_tol
    # per segment: its polyline pieces (start, step) (m, 3) and their xy box, or None
    pieces: list[tuple[F64, F64, F64, F64] | None] = []
    for ln in lines:
        if ln is None or ln.points_box.shape[0] < 2:
            pieces.append(None)
            continue
        pts = _bridge_gaps(ln.points_box, 2 * p.bin, p.claim_chord)
        a, ab = pts[:-1], np.diff(pts, axis=0)
        near = np.hypot(ab[:, 0], ab[:, 1]) <= p.claim_chord
        a, ab = a[near], ab[near]
        if len(a):
            ends = np.concatenate([a[:, :2], a[:, :2] + ab[:, :2]])
            pieces.append((a, ab, ends.min(axis=0) - tol, ends.max(axis=0) + tol))
        else:
            pieces.append(None)
    for idx in _pixels_by_label(flat, len(big)):
        q = pts_all[idx[:: max(1, len(idx) // 200)]].astype(np.float64)
        q_lo, q_hi = q[:, :2].min(axis=0), q[:, :2].max(axis=0)
        owner = -1
        for k, pc in enumerate(pieces):
            if pc is None or np.any(q_hi < pc[2]) or np.any(q_lo > pc[3]):
                continue
            a, ab = pc[0], pc[1]
            t = np.einsum("qmi,mi->qm", q[:, None, :2] - a[None, :, :2], ab[:, :2])
            t = np.clip(t / np.maximum((ab[:, :2] ** 2).sum(axis=1), 1e-12), 0.0, 1.0)
            foot = a[None] + t[..., None] * ab[None]
            d = np.hypot(q[:, None, 0] - foot[..., 0], q[:, None, 1] - foot[..., 1])
            j = np.argmin(d, axis=1)
            rows = np.arange(len(q))
            dz = q[:, 2] - foot[rows, j, 2]
            inside = (d[rows, j] <= tol) & (dz >= 0.0) & (dz <= tol)
            if inside.mean() >= p.claim_share:
                if owner >= 0:
                    owner = -2
                    break
                owner = k
        if owner >= 0:
            out[owner] = np.concatenate([out[owner], idx])
    return out


def segment_content(
    frame: RGBDFrame,
    T_world_box: F64,
    container: ContainerModel,
    expected: SegmentKind,
    insert: SlotInsert | None = None,
    params: SegmentationParams | None = None,
) -> SegmentationResult:
    """Segment the parts of kind ``expected`` (SUPPORT or PIPE) in the container at
    ``T_world_box`` (4, 4) seen in ``frame`` (the wrist camera above it)."""
    t0 = time.perf_counter()
    p = params or SegmentationParams()
    T_world_box = np.asarray(T_world_box, dtype=float)

    def fail(
        why: SegmentationFailure,
        detail: str,
        content: ContainerContent | None = None,
        unknown: tuple[PartSegment, ...] = (),
    ) -> SegmentationResult:
        return SegmentationResult(
            (),
            unknown,
            content,
            T_world_box,
            container,
            insert,
            expected,
            why,
            detail,
            time.perf_counter() - t0,
        )

    if expected is SegmentKind.UNKNOWN:
        return fail(SegmentationFailure.INVALID_INPUT, "expected part kind must be a part")
    if T_world_box.shape != (4, 4) or not np.all(np.isfinite(T_world_box)):
        return fail(SegmentationFailure.INVALID_INPUT, "T_world_box must be a finite (4, 4)")
    P, content, valid, frac = extract_content(frame, T_world_box, container, insert, p)
    t_extract = time.perf_counter()
    if frac < p.min_valid_fraction:
        return fail(
            SegmentationFailure.NO_VALID_DEPTH,
            f"only {frac:.0%} of the box opening has depth (need {p.min_valid_fraction:.0%})",
        )
    labels = np.empty(content.shape, np.int32)
    pipes = expected is SegmentKind.PIPE  # only pipes are clustered on the smoothed points
    S = np.empty_like(P) if pipes else np.empty((1, 1, 3), np.float32)
    support = np.empty(content.shape, np.float32)
    _smooth_kernel(P, content, p.smooth_px, p.smooth_band, pipes, S, support)
    solid = content & (support >= p.min_support)  # flying pixels removed
    if pipes:
        P = S
        wgt = solid.astype(np.float32)
        z = np.where(solid, S[..., 2], np.float32(0.0))
        k = (2 * p.valley_px + 1, 2 * p.valley_px + 1)
        z_mean = cv2.blur(z, k) / np.maximum(cv2.blur(wgt, k), np.float32(1e-6))
        core = solid & ~(z_mean - z > p.valley_depth)
        N = np.empty_like(P)
        cam_box = (invert(T_world_box) @ frame.T_world_cam)[:3, 3]
        _normals_kernel(S, core, p.normal_px, cam_box, N)
        n = _cluster_kernel(P, core, N, p.pipe_window_px, p.pipe_link, p.concave_tol, labels)
    else:
        N = np.full((1, 1, 3), np.nan, np.float32)  # not read without a concavity test
        n = _cluster_kernel(P, solid, N, p.support_window_px, p.support_link, 0.0, labels)
    t_cluster = time.perf_counter()
    flat = labels.ravel()
    counts = np.bincount(flat[flat >= 0], minlength=n)
    kept = np.flatnonzero(counts >= p.min_points)
    lut = np.full(n + 1, -1, np.int32)  # cluster id → kept index; index −1 (no cluster) → −1
    lut[kept] = np.arange(len(kept), dtype=np.int32)
    seeds = lut[labels]
    n_kept = len(kept)
    R_wb, t_wb = T_world_box[:3, :3], T_world_box[:3, 3]
    core_px = _pixels_by_label(seeds.ravel(), n_kept)
    pts_all = P.reshape(-1, 3)

    def fit(members: list[int]) -> PartSegment:
        idx = np.concatenate([core_px[k] for k in members])
        pts_box = pts_all[idx].astype(np.float64)
        sub = pts_box[:: max(1, len(pts_box) // p.max_fit_points)]
        c, axes, ext = _principal_axes(sub)
        z = sub[:, 2]
        z95 = np.partition(z, int(0.95 * (len(z) - 1)))[int(0.95 * (len(z) - 1))]
        top_z = float(np.median(z[z > z95 - p.top_band]))
        line: CentreLine | None = None
        cyls: tuple[Cylinder, ...] = ()
        if expected is SegmentKind.PIPE:
            line = centre_line(sub, axes, c, p)
            cyls = tuple(
                Cylinder(e[0] @ R_wb.T + t_wb, e[1] @ R_wb.T + t_wb, PIPE.outer_radius)
                for e in fit_cylinders(line, p.cylinder_tol)
            )
        why = _classify(expected, ext, top_z, line, container, p.pipe_min_width, p.pipe_min_length)
        return PartSegment(
            expected if not why else SegmentKind.UNKNOWN,
            pts_box @ R_wb.T + t_wb,
            pts_box,
            np.zeros((0, 0), np.bool_),  # the mask of the final segments is set below
            R_wb @ c + t_wb,
            R_wb @ axes,
            ext,
            top_z,
            line,
            cyls,
            why,
        )

    segs = [fit([k]) for k in range(n_kept)]
    if expected is SegmentKind.PIPE:
        wide = [
            k
            for k, sg in enumerate(segs)
            if sg.centre_line is not None
            and sg.centre_line.width.size
            and np.median(sg.centre_line.width) > p.split_width * PIPE.outer_diameter
        ]
        n_split = _split_wide(P, N, seeds, core_px, wide, n_kept, p)
        if n_split != n_kept:
            n_kept = n_split
            core_px = _pixels_by_label(seeds.ravel(), n_kept)
            segs = [fit([k]) for k in range(n_kept)]
    grown = _grow_kernel(P, content, valid, seeds, p.grow_link, p.grow_px, p.fill_px)
    cc = ContainerContent(P, solid, valid, seeds)
    mask_px = _pixels_by_label(grown.ravel(), n_kept)
    free = ~valid | (content & (grown < 0))
    merged = [[k] for k in range(n_kept)]
    if expected is SegmentKind.PIPE and len(segs) > 1:
        hm = height_map(P, content, container, p.occluder_cell)
        Nf = N.reshape(-1, 3)
        ends_of = []
        for px, sg in zip(core_px, segs, strict=True):
            step = max(1, len(px) // p.max_fit_points)  # the points of sg are those of px
            nk = Nf[px[::step]].astype(np.float64)
            ends_of.append(piece_ends(sg.centre_line, sg.points_box[::step], nk, p))
        merged = merge_occluded([s.centre_line for s in segs], hm, p, ends_of)
        segs = [segs[m[0]] if len(m) == 1 else fit(m) for m in merged]
    masks = [np.concatenate([mask_px[k] for k in m]) for m in merged]
    if expected is SegmentKind.PIPE and segs:
        held = np.zeros(content.size, np.bool_)
        for idx in masks:
            held[idx] = True
        left = content & ~held.reshape(content.shape)
        extra = _claim_leftovers(P, left, [s.centre_line for s in segs], p)
        masks = [np.concatenate([a, b]) for a, b in zip(masks, extra, strict=True)]
    segs = [
        replace(sg, mask=_mask(idx, free, p.fill_px)) for sg, idx in zip(segs, masks, strict=True)
    ]
    parts = [s for s in segs if s.kind is not SegmentKind.UNKNOWN]
    unknown = [s for s in segs if s.kind is SegmentKind.UNKNOWN]
    parts.sort(key=lambda s: -s.top_z_box)
    timings = {
        "extract_s": t_extract - t0,
        "cluster_s": t_cluster - t_extract,
        "fit_s": time.perf_counter() - t_cluster,
    }
    if not parts:
        why = SegmentationFailure.ONLY_UNKNOWN if unknown else SegmentationFailure.EMPTY_CONTAINER
        detail = (
            f"{len(unknown)} object(s) inside fit no {expected.value}"
            if unknown
            else "no content above the floor"
        )
        res = fail(why, detail, cc, tuple(unknown))
        return SegmentationResult(**{**res.__dict__, "timings": timings})
    return SegmentationResult(
        tuple(parts),
        tuple(unknown),
        cc,
        T_world_box,
        container,
        insert,
        expected,
        None,
        "",
        time.perf_counter() - t0,
        timings,
    )
