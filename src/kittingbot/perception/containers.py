"""Container detection and 6-DoF pose from one RGB-D frame (paper §4.1, after Holz et al.).

Stages (each a function of its own):

1. :func:`~kittingbot.perception.edges.detect_edges` — colour, occluding and crease edge points.
2. :func:`~kittingbot.perception.lines.detect_lines` — sequential RANSAC lines on the edge
   points after a voxel downsampling. Beyond the paper, the lines are found in the edge points
   with their depth smoothed over their own surface
   (:func:`~kittingbot.perception.edges.smoothed_points`): at 1.5–2 m single depths scatter by
   about a centimetre, and the rim's edges fell apart into pieces. The measured points are kept
   for the scoring and the registration, since the smoothing is biased by a few mm where the
   surface folds.
3. :func:`~kittingbot.perception.lines.connected_segments` and
   :func:`~kittingbot.perception.lines.filter_by_length` (the paper's line validation) —
   connected segments, duplicates of one edge merged; per model, a segment must be at most
   ``1 + length_tolerance`` (20 %) times the model's longest rim edge and at least
   ``min_length_ratio`` times its shortest. The paper drops segments shorter than 80 % of the
   shortest edge; that also drops every edge that a worker's arm or a part cuts in two, so the
   lower bound here is lower (0.35 by default). Short junk segments are still rejected later by
   the tuple geometry and by the confidence.
4. :func:`sample_rim_tuples` — tuples of rim edges: two parallel pairs, mutually perpendicular,
   coplanar, with the spacings of the model's rim (outer–outer, inner–inner or outer–inner). A
   hash set of sorted segment indices makes sure no tuple is examined twice. When a rim edge is
   hidden, three segments (a parallel pair and one perpendicular edge, a "U") are sampled too,
   in a random order that favours long segments; any 3-subset of a 4-tuple that fitted the model
   counts as examined. Each tuple gives one to four initial poses (which rectangle, outer or
   inner, each edge belongs to). Beyond the paper, when no 3- or 4-tuple gives a detection (at
   about 2 m the short rim edges often blur into nothing), the longest parallel pairs alone are
   tried: across the pair as before, along it the rim's length laid from the pair's ends; and
   when they give none either, lone corners (:func:`sample_rim_corners`: two perpendicular
   segments meeting near an end of each, as when only one long and one short rim edge
   survive), the model laid on the corner with either edge along x, on the outer or the inner
   rectangle.
5. Registration: the initial poses are scored by the confidence c = |C| / |P| (model points with
   an edge point within ε_d, P sampled once per model; the edge points near a model point are
   looked up in a window of an image of edge point indices, :class:`Evidence`, the answer of a
   KD-tree query without building one), the best few are refined by
   point-to-point ICP of the tuple's inliers against the rim (its closest point in closed form,
   :func:`~kittingbot.perception.icp.icp_to_rectangles`), rescored, and non-maximum
   suppression keeps one detection per container. The best ``max_final`` candidates scoring at
   least ``min_refine_confidence`` get the final refinement, and the threshold applies to its
   result: a last ICP with the edge points near the rim, the best of that pose and its shifts
   by one wall thickness (:func:`resolve_wall_shift`), a plane fit to the depth of the rim's
   top face (:func:`refine_rim_plane`, for tilt and height), a search of the in-plane offset
   (:func:`search_rim_offset`) and the colour edges cast onto that plane
   (:func:`refine_rim_in_plane`, for x, y and yaw) give the mm-level pose; detections below
   ``min_confidence`` are dropped. Unlike the
   paper, |P| leaves out model points hidden behind a nearer surface (an arm over the rim), down
   to a floor of ``min_visible`` · |P|; otherwise an occluded box loses confidence in proportion
   to the occlusion and a worker's arm would hide it. Also beyond the paper, a detection needs
   support on both the outer and the inner rim (:func:`rim_support`), so that a closed box of the
   container's outer size is not taken for it, and ``min_in_image`` of its rim inside the image,
   so that a smaller box cut by the image border is not taken for a part of it, and at most
   ``max_see_through`` of its rim's top face seen through (:func:`rim_see_through`), so that a
   rectangle of edges of two neighbouring boxes is not taken for a rim. Of two detections whose
   boxes would overlap (:func:`volumes_overlap`), only the more confident is kept.

The rim is symmetric under a 180° turn about z: the reported ``T_world_box`` has z towards the
camera (up for a box seen from above) and x chosen with a non-negative world-x component (world
y if x is perpendicular to it). Compare poses modulo this symmetry.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from itertools import combinations

import cv2
import numpy as np
from numba import njit
from numpy.typing import NDArray

from kittingbot.assets.containers import ContainerModel
from kittingbot.core.records import CameraInfo, RGBDFrame
from kittingbot.core.transforms import invert, transform_points
from kittingbot.perception.container_model import (
    ModelCloud,
    longest_rim_edge,
    model_cloud,
    rim_edges,
    rim_half_sizes,
    rim_spacings_x,
    rim_spacings_y,
    shortest_rim_edge,
)
from kittingbot.perception.edges import (
    EdgeKind,
    EdgeParams,
    EdgePoints,
    detect_edges,
    smoothed_points,
)
from kittingbot.perception.icp import icp_to_rectangles
from kittingbot.perception.lines import (
    LineParams,
    LineSegment,
    SegmentParams,
    connected_segments,
    detect_lines,
    filter_by_length,
    voxel_downsample,
)

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class DetectorParams:
    """Detector settings (lengths in m, angles in degrees).

    ``voxel``: edge points are thinned to one per voxel before RANSAC and scoring.
    ``angle_tol_deg``: parallel / perpendicular tolerance of tuple segments. ``spacing_tol``:
    tolerance on the distance between parallel rim edges. ``plane_tol``: segments of a tuple lie
    this close to one plane. ``extent_tol``: segment ends may pass the rim corners by this much.
    ``max_tuples``/``max_draws``: 4-tuples examined / pair combinations drawn per model;
    ``max_tuples_3``: 3-tuples examined after them, ``max_tuples_2``: lone parallel pairs in the
    fallback, ``max_corners``: lone corners after them (:func:`sample_rim_corners`; a
    segment's end may lie up to ``corner_gap`` (past, short of) the corner). ``max_refined``:
    initial poses per model refined by ICP, at most ``refined_per_place`` near one place, none
    with a quick score below ``min_prescore``. ``model_spacing``: model point spacing.
    ``icp_max_dist``: ICP match radius (first, last iteration), ``icp_iterations`` at most.
    ``eps_confidence``: ε_d of the confidence.
    ``min_confidence``: detections below are not reported; ``max_final`` candidates with at
    least ``min_refine_confidence`` are refined before that test. ``refine_radius``: edge points
    this close to the rim join the final ICP (at most about 2 × ``max_refine_points`` of them,
    ``refine_iterations``). ``plane_band``/``plane_margin``: depth points of the rim's top
    face used by :func:`refine_rim_plane`, on every ``plane_stride``-th pixel and row.
    ``offset_range``/``offset_step``/``offset_tol``: shifts searched by
    :func:`search_rim_offset` and its match distance. ``min_edge_points``: fewer edge points in
    the frame means no detection. ``min_model_px``: a model must span at least this many pixels.
    ``nms_fraction``: detections closer than this × the outer width are one container.
    ``min_visible``: the confidence divides by at least this share of the model points even when
    fewer are visible (see :func:`confidences`). ``min_rim_support``: a detection needs at least
    this confidence on the outer and on the inner rim rectangle separately (:func:`rim_support`;
    a closed box of the outer size reaches less than 0.2 on the inner one, true rims of seeds 7
    and 11 at least 0.32, phantoms passing the other checks at least 0.42).
    ``min_in_image``: a detection needs this share of its rim inside the image (a box cut by the
    image border leaves its size unchecked: a smaller box there fits the visible part).
    ``max_see_through``: a detection may have at most this share of its rim's top face seen
    through (:func:`rim_see_through`; true rims of seeds 7 and 11 stay below 0.16, phantoms of
    two boxes' edges above 0.24). ``overlap_margin``: of two detections overlapping by more
    than this, the less confident is dropped (:func:`volumes_overlap`).
    ``rim_depth_tol``/``rim_iterations``: the in-plane fit of the colour edges
    (:func:`refine_rim_in_plane`).

    Tuned on twin renders (noisy PTSS frames at 1–2 m, suite seeds 7 and 11, apart from the
    benchmark's 0): Canny 20/60 instead of the edge module's 30/90 and ``min_confidence`` 0.5
    instead of 0.7, since a true rim at 1.5–2 m scores only 0.5–0.7 under the depth noise
    (box-free views of those seeds stay below 0.4).
    """

    edges: EdgeParams = field(default_factory=lambda: EdgeParams(canny_low=20.0, canny_high=60.0))
    lines: LineParams = field(default_factory=LineParams)
    segments: SegmentParams = field(default_factory=SegmentParams)
    voxel: float = 0.004
    angle_tol_deg: float = 5.0
    spacing_tol: float = 0.012
    plane_tol: float = 0.025
    extent_tol: float = 0.06
    max_tuples: int = 150
    max_tuples_3: int = 60
    max_tuples_2: int = 20
    max_corners: int = 20
    corner_gap: tuple[float, float] = (0.04, 0.06)
    max_draws: int = 3000
    max_refined: int = 4
    refined_per_place: int = 2
    min_prescore: float = 0.4
    model_spacing: float = 0.008
    icp_max_dist: tuple[float, float] = (0.025, 0.008)
    icp_iterations: int = 10
    eps_confidence: float = 0.008
    min_confidence: float = 0.5
    min_refine_confidence: float = 0.45
    max_final: int = 4
    refine_radius: float = 0.012
    max_refine_points: int = 600
    refine_iterations: int = 8
    plane_band: float = 0.012
    plane_margin: float = 0.004
    plane_stride: int = 2
    min_edge_points: int = 50
    min_model_px: float = 40.0
    nms_fraction: float = 0.5
    min_visible: float = 0.6
    min_in_image: float = 0.9
    min_rim_support: float = 0.3
    max_see_through: float = 0.2
    overlap_margin: float = 0.02
    rim_depth_tol: float = 0.03
    rim_iterations: int = 3
    offset_range: float = 0.03
    offset_step: float = 0.001
    offset_tol: float = 0.0025


class NoDetectionReason(StrEnum):
    """Why a frame gave no container."""

    INVALID_INPUT = "invalid_input"
    NO_VALID_DEPTH = "no_valid_depth"
    MODEL_DOES_NOT_FIT = "model_does_not_fit"
    NO_EDGES = "no_edges"
    NO_SEGMENTS = "no_segments"
    NO_CANDIDATES = "no_candidates"
    LOW_CONFIDENCE = "low_confidence"


@dataclass(frozen=True)
class NoDetection:
    """A typed "no container found": the ``reason`` and one sentence of detail."""

    reason: NoDetectionReason
    message: str


@dataclass(frozen=True)
class ContainerDetection:
    """One detected container.

    ``model_name``: which :class:`ContainerModel`. ``T_world_box`` (4, 4): the rim-top frame in
    world (centre of the rim's top face, x along the length, z up; see the module docstring for
    the 180° symmetry). ``confidence``: c = |C| / |P| in [0, 1]. ``segments``: the rim segments
    of the winning tuple (world, m). ``rms``: RMS distance (m) of the final ICP matches;
    ``n_edge_points``: edge points used by the final ICP.
    """

    model_name: str
    T_world_box: F64
    confidence: float
    segments: tuple[LineSegment, ...]
    rms: float
    n_edge_points: int


@dataclass(frozen=True)
class StageTimes:
    """Wall-clock time (s) of each stage of one call."""

    edges: float = 0.0
    lines: float = 0.0
    tuples: float = 0.0
    registration: float = 0.0
    total: float = 0.0


@dataclass(frozen=True)
class ContainerDetectionResult:
    """Detections of one frame, best first; ``no_detection`` is set iff ``detections`` is empty.

    ``edges`` (world) and ``segments`` (all validated segments of all models, world) are kept for
    overlays and diagnosis; ``n_tuples`` counts the tuples examined over all models.
    """

    detections: tuple[ContainerDetection, ...]
    no_detection: NoDetection | None
    edges: EdgePoints | None = None
    segments: tuple[LineSegment, ...] = ()
    n_tuples: int = 0
    times: StageTimes = field(default_factory=StageTimes)

    @property
    def ok(self) -> bool:
        """True when at least one container was detected."""
        return bool(self.detections)


# --------------------------------------------------------------------------------------------
# Input checks


def check_input(
    color: NDArray[np.uint8],
    depth: NDArray[np.floating],
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    T_world_cam: F64,
) -> NoDetection | None:
    """A :class:`NoDetection` naming the first problem of the raw inputs, or None if usable."""
    if depth.ndim != 2 or depth.size == 0:
        return NoDetection(
            NoDetectionReason.INVALID_INPUT,
            f"depth has shape {depth.shape}, expected a non-empty (h, w) image.",
        )
    if color.shape != (*depth.shape, 3):
        return NoDetection(
            NoDetectionReason.INVALID_INPUT,
            f"colour {color.shape} does not match depth {depth.shape}.",
        )
    k = np.array([fx, fy, cx, cy], dtype=float)
    if not np.all(np.isfinite(k)) or fx <= 0 or fy <= 0:
        return NoDetection(
            NoDetectionReason.INVALID_INPUT,
            f"intrinsics fx={fx}, fy={fy}, cx={cx}, cy={cy} are missing or invalid.",
        )
    T = np.asarray(T_world_cam, dtype=float)
    if (
        T.shape != (4, 4)
        or not np.all(np.isfinite(T))
        or not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6)
        or not np.allclose(T[3], [0, 0, 0, 1])
    ):
        return NoDetection(
            NoDetectionReason.INVALID_INPUT, "T_world_cam is not a rigid 4×4 transform."
        )
    return None


def models_that_fit(
    models: Sequence[ContainerModel],
    depth: NDArray[np.floating],
    fx: float,
    width: int,
    height: int,
    min_px: float,
) -> list[ContainerModel]:
    """Models that could appear whole in the image at some measured depth and span ≥ min_px px."""
    sub = depth[::4, ::4]
    z = sub[np.isfinite(sub) & (sub > 0)]
    if z.size == 0:
        z = depth[np.isfinite(depth) & (depth > 0)]
    z_near, z_far = float(z.min()), float(z.max())
    diag = float(np.hypot(width, height))
    out = []
    for m in models:
        too_big = min(m.outer_length, m.outer_width) * fx / z_far > diag
        too_small = longest_rim_edge(m) * fx / z_near < min_px
        if not (too_big or too_small):
            out.append(m)
    return out


# --------------------------------------------------------------------------------------------
# Model sampling


@dataclass(frozen=True)
class RimTuple:
    """A sampled tuple of segments (sorted indices into the segment list) and its initial poses
    ``Ts_world_box`` (k, 4, 4), one per assignment of its edges to the outer/inner rim."""

    segments: tuple[int, ...]
    Ts_world_box: F64


@dataclass(frozen=True)
class TupleSampling:
    """Result of :func:`sample_rim_tuples`: the valid tuples, the keys of all examined tuples in
    examination order, and how many offered tuples the hash set skipped as already examined."""

    tuples: tuple[RimTuple, ...]
    examined: tuple[tuple[int, ...], ...]
    n_duplicates: int


def _offsets(spacing: float, choices: tuple[float, float, float], tol: float) -> list[float]:
    """Centre offsets from the midpoint of a parallel pair, towards its second line (m)."""
    full, inner, mixed = choices
    out: list[float] = []
    if abs(spacing - full) < tol or abs(spacing - inner) < tol:
        out.append(0.0)
    if abs(spacing - mixed) < tol:
        d = (full - inner) / 4
        out += [d, -d]
    return out


def _cross(a: F64, b: F64) -> F64:
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _frame(x: F64, y: F64, towards: F64) -> F64:
    """Rotation (3, 3) with x along ``x``, y near ``y`` and z = x × y pointing at ``towards``."""
    x = x / np.sqrt(x @ x)
    z = _cross(x, y)
    z /= np.sqrt(z @ z)
    if z @ towards < 0:
        z = -z
    y = _cross(z, x)
    return np.stack([x, y, z], axis=1)


def sample_rim_tuples(
    segments: Sequence[LineSegment],
    model: ContainerModel,
    cam_world: F64,
    params: DetectorParams,
    rng: np.random.Generator,
    lone_pairs: bool = False,
) -> TupleSampling:
    """Random tuples of rim segments compatible with ``model`` (see the module docstring).

    ``cam_world`` (3,): camera position, to orient the rim normal. No tuple (as a set of segment
    indices) is examined twice. With ``lone_pairs``, only parallel pairs of rim edges are
    examined, longest first, at most ``max_tuples_2`` (the detector's fallback when no 3- or
    4-tuple gave a detection).
    """
    n = len(segments)
    if n < (2 if lone_pairs else 3):
        return TupleSampling((), (), 0)
    D = np.array([s.direction for s in segments])
    C = np.array([s.centre for s in segments])
    E = np.array([[s.start, s.end] for s in segments])
    lengths = np.array([s.length for s in segments])
    cos_par = np.cos(np.deg2rad(params.angle_tol_deg))
    sin_perp = np.sin(np.deg2rad(params.angle_tol_deg))
    tol = params.spacing_tol
    lmax = 1 + params.segments.length_tolerance
    # Parallel pairs i < j: their spacing across and their offset along the first direction.
    dots = np.abs(D @ D.T)
    V = C[None, :, :] - C[:, None, :]
    along = np.einsum("ijk,ik->ij", V, D)
    across = np.linalg.norm(V - along[..., None] * D[:, None, :], axis=2)
    longest = np.maximum(lengths[:, None], lengths[None, :])
    base = np.triu(dots >= cos_par, 1)

    def pairs(spacings: tuple[float, float, float], edge: float) -> list[tuple[int, int]]:
        ok = np.zeros_like(base)
        for s in spacings:
            ok |= np.abs(across - s) < tol
        ok &= base & (longest <= lmax * edge) & (np.abs(along) < edge / 2)
        return [(int(i), int(j)) for i, j in zip(*np.nonzero(ok), strict=True)]

    along_x = pairs(rim_spacings_y(model), model.outer_length)  # edges along x, across y
    along_y = pairs(rim_spacings_x(model), model.outer_width)
    if lone_pairs:
        return _lone_pair_tuples(along_x, along_y, lengths, C, D, E, model, cam_world, params)
    perp = dots < sin_perp
    examined: list[tuple[int, ...]] = []
    seen: set[tuple[int, ...]] = set()
    found: list[RimTuple] = []
    dup = 0

    def consider(key: tuple[int, ...], pair_x: tuple[int, ...], pair_y: tuple[int, ...]) -> None:
        seen.add(key)
        examined.append(key)
        if not all(perp[i, j] for i in pair_x for j in pair_y):
            return
        normal = _cross(D[pair_x[0]], D[pair_y[0]])
        idx = [*pair_x, *pair_y]
        off_plane = np.abs((C[idx] - C[idx[0]]) @ normal).max()
        if off_plane > 2 * params.plane_tol * np.sqrt(normal @ normal):
            return
        Ts = _initial_poses(pair_x, pair_y, C, D, E, model, cam_world, params)
        if Ts.shape[0]:
            found.append(RimTuple(segments=key, Ts_world_box=Ts))

    # Pair combinations in random order (drawn without replacement, at most max_draws).
    ny = len(along_y)
    for c in rng.permutation(len(along_x) * ny)[: params.max_draws]:
        if len(examined) >= params.max_tuples:
            break
        px = along_x[int(c) // ny]
        py = along_y[int(c) % ny]
        key = tuple(sorted({*px, *py}))
        if len(key) < 4:
            continue
        if key in seen:
            dup += 1
            continue
        consider(key, px, py)
    # Three-segment tuples (one rim edge hidden). The 3-subsets of a 4-tuple that fitted the
    # model count as examined (its poses cover them); those of a rejected 4-tuple do not, since
    # its fourth segment may be the culprit.
    for tup in found:
        seen.update(combinations(tup.segments, 3))
    singles: list[tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]] = []

    def closing_edges(pair: tuple[int, int], reach: float) -> list[int]:
        """Segments that can close the "U" of a parallel pair: perpendicular to it, between its
        two lines, and within ``reach`` of the first segment's centre along the pair."""
        a, b = pair
        w = V[a, b] - along[a, b] * D[a]
        span = float(np.linalg.norm(w))
        t = (C - C[a]) @ (w / span)
        s = np.abs((C - C[a]) @ D[a])
        ok = perp[a] & perp[b] & (t > -tol) & (t < span + tol) & (s < reach)
        return [int(k) for k in np.nonzero(ok)[0]]

    for pair in along_x:
        reach = 0.5 * (model.outer_length + lengths[pair[0]]) + params.extent_tol
        singles += [(tuple(sorted((*pair, k))), pair, (k,)) for k in closing_edges(pair, reach)]
    for pair in along_y:
        reach = 0.5 * (model.outer_width + lengths[pair[0]]) + params.extent_tol
        singles += [(tuple(sorted((*pair, k))), (k,), pair) for k in closing_edges(pair, reach)]
    budget = len(examined) + params.max_tuples_3
    # A random order that favours long segments (weights ∝ squared total length).
    w = np.array([lengths[list(key)].sum() ** 2 for key, _, _ in singles])
    order = np.zeros(0, dtype=np.int64)
    if singles:
        order = rng.choice(len(singles), len(singles), replace=False, p=w / w.sum())
    for idx in order:
        if len(examined) >= budget:
            break
        key, sx, sy = singles[int(idx)]
        if key in seen:
            dup += 1
            continue
        consider(key, sx, sy)
    return TupleSampling(tuple(found), tuple(examined), dup)


def sample_rim_corners(
    segments: Sequence[LineSegment],
    model: ContainerModel,
    cam_world: F64,
    params: DetectorParams,
) -> TupleSampling:
    """Lone corners of the rim: two perpendicular, coplanar segments that meet near an end of
    each, the ``max_corners`` longest pairs (the detector's last fallback, after the lone
    pairs).

    Beyond the paper: at 1.5–2 m, or with an arm over the rim, often only one long and one short
    rim edge survive; no parallel pair exists then. A segment's end may lie up to
    ``corner_gap[0]`` past the two lines' intersection or ``corner_gap[1]`` short of it. Each
    corner is tried with either segment along the box's x (when the lengths allow), each edge on
    the outer or the inner rectangle, the box on the side the segments extend to (up to 8 poses,
    :func:`_initial_poses`).
    """
    n = len(segments)
    if n < 2:
        return TupleSampling((), (), 0)
    D = np.array([s.direction for s in segments])
    C = np.array([s.centre for s in segments])
    E = np.array([[s.start, s.end] for s in segments])
    lengths = np.array([s.length for s in segments])
    lmax = 1 + params.segments.length_tolerance
    past, short = params.corner_gap
    b = D @ D.T
    V = C[None, :, :] - C[:, None, :]  # V[i, j] = C[j] − C[i]
    vi = np.einsum("ijk,ik->ij", V, D)  # (C[j] − C[i]) · D[i]
    vj = np.einsum("ijk,jk->ij", V, D)  # (C[j] − C[i]) · D[j]
    with np.errstate(divide="ignore", invalid="ignore"):
        den = 1.0 - b**2
        s_i = (vi - b * vj) / den  # intersection along i from its centre
        s_j = (b * vi - vj) / den  # along j from its centre
    normal = np.cross(D[:, None, :], D[None, :, :])
    gap = np.abs(np.einsum("ijk,ijk->ij", V, normal)) / np.maximum(
        np.linalg.norm(normal, axis=2), 1e-9
    )
    half = lengths / 2
    near_end_i = (np.abs(s_i) > half[:, None] - past) & (np.abs(s_i) < half[:, None] + short)
    near_end_j = (np.abs(s_j) > half[None, :] - past) & (np.abs(s_j) < half[None, :] + short)
    ok = (
        np.triu(np.abs(b) < np.sin(np.deg2rad(params.angle_tol_deg)), 1)
        & (gap < params.plane_tol)
        & near_end_i
        & near_end_j
    )
    pairs = sorted(zip(*np.nonzero(ok), strict=True), key=lambda ij: -lengths[list(ij)].sum())
    found: list[RimTuple] = []
    examined: list[tuple[int, ...]] = []
    for i, j in pairs[: params.max_corners]:
        key = (int(i), int(j))
        examined.append(key)
        Ts = [
            _initial_poses((a,), (c,), C, D, E, model, cam_world, params)
            for a, c in (key, key[::-1])
            if lengths[a] <= lmax * model.outer_length and lengths[c] <= lmax * model.outer_width
        ]
        if Ts and sum(T.shape[0] for T in Ts):
            found.append(RimTuple(segments=key, Ts_world_box=np.concatenate(Ts)))
    return TupleSampling(tuple(found), tuple(examined), 0)


def _lone_pair_tuples(
    along_x: list[tuple[int, int]],
    along_y: list[tuple[int, int]],
    lengths: F64,
    C: F64,
    D: F64,
    E: F64,
    model: ContainerModel,
    cam_world: F64,
    params: DetectorParams,
) -> TupleSampling:
    """Parallel pairs alone as tuples (both rim edges across them hidden or lost in the noise, as
    at 2 m where the short rim edges blur), the ``max_tuples_2`` longest pairs."""
    lone = [(p, True) for p in along_x] + [(p, False) for p in along_y]
    lone.sort(key=lambda pe: -float(lengths[list(pe[0])].sum()))
    found: list[RimTuple] = []
    examined: list[tuple[int, ...]] = []
    for pair, is_x in lone[: params.max_tuples_2]:
        examined.append(pair)
        Ts = _pair_poses(pair, is_x, C, D, E, model, cam_world, params)
        if Ts.shape[0]:
            found.append(RimTuple(segments=pair, Ts_world_box=Ts))
    return TupleSampling(tuple(found), tuple(examined), 0)


def _pair_poses(
    pair: tuple[int, int],
    along_x: bool,
    C: F64,
    D: F64,
    E: F64,
    model: ContainerModel,
    cam_world: F64,
    params: DetectorParams,
) -> F64:
    """Initial ``Ts_world_box`` (k, 4, 4) of a lone parallel pair of rim edges along the box's
    x (``along_x``) or y axis: across it as in :func:`_initial_poses`; along it, the rim's outer
    or inner edge length laid from either end of the pair's segments (so up to 4 × 2 poses).
    C, D (n, 3): segment centres and directions; E (n, 2, 3): ends."""
    a, b = pair
    d = D[a] + D[b] * np.sign(D[b] @ D[a])
    d /= np.linalg.norm(d)
    o = 0.5 * (C[a] + C[b])
    w = C[b] - C[a]
    w -= (w @ d) * d
    span = float(np.linalg.norm(w))
    if along_x:
        R = _frame(d, w, cam_world - o)
        spacings, lengths = rim_spacings_y(model), (model.outer_length, model.inner_length)
    else:
        R = _frame(w, d, cam_world - o)
        spacings, lengths = rim_spacings_x(model), (model.outer_width, model.inner_width)
    k_along, k_across = (0, 1) if along_x else (1, 0)
    across = _offsets(span, spacings, params.spacing_tol)
    sgn = float(np.sign((C[b] - C[a]) @ R[:, k_across])) or 1.0
    t = (E[[a, b]].reshape(-1, 3) - o) @ R[:, k_along]
    starts = sorted(
        {round(float(x), 4) for L in lengths for x in (t.max() - L / 2, t.min() + L / 2)}
    )
    out = []
    for x in starts:
        for y in across:
            T = np.eye(4)
            T[:3, :3] = R
            T[:3, 3] = o + x * R[:, k_along] + sgn * y * R[:, k_across]
            out.append(T)
    return np.array(out) if out else np.zeros((0, 4, 4))


def _initial_poses(
    pair_x: tuple[int, ...],
    pair_y: tuple[int, ...],
    C: F64,
    D: F64,
    E: F64,
    model: ContainerModel,
    cam_world: F64,
    params: DetectorParams,
) -> F64:
    """Initial ``Ts_world_box`` (k, 4, 4) of a tuple; k = 0 when the tuple does not fit the model.

    ``pair_x`` holds the segment(s) along the box's x axis, ``pair_y`` those along y; one of them
    may hold a single segment. C, D (n, 3): segment centres and directions; E (n, 2, 3): ends.
    """
    sin_perp = np.sin(np.deg2rad(params.angle_tol_deg))
    dx = D[pair_x[0]].copy()
    if len(pair_x) == 2:
        dx += D[pair_x[1]] * np.sign(D[pair_x[1]] @ D[pair_x[0]])
    dy = D[pair_y[0]].copy()
    if len(pair_y) == 2:
        dy += D[pair_y[1]] * np.sign(D[pair_y[1]] @ D[pair_y[0]])
    dx /= np.linalg.norm(dx)
    dy /= np.linalg.norm(dy)
    if abs(dx @ dy) > sin_perp:
        return np.zeros((0, 4, 4))
    idx = [*pair_x, *pair_y]
    o = C[idx].mean(axis=0)
    R = _frame(dx, dy, cam_world - o)
    ex, ey, ez = R[:, 0], R[:, 1], R[:, 2]
    local = (C[idx] - o) @ R  # (k, 3) centres in the tuple frame
    if np.any(np.abs(local[:, 2]) > params.plane_tol):
        return np.zeros((0, 4, 4))
    tol = params.spacing_tol
    # Along y: from the x-edges (a pair, or one edge plus the half width towards the y-pair).
    yx = local[: len(pair_x), 1]
    xy = local[len(pair_x) :, 0]
    if len(pair_x) == 2:
        lo, hi = np.sort(yx)
        ys = [0.5 * (lo + hi) + off for off in _offsets(hi - lo, rim_spacings_y(model), tol)]
    else:
        sgn = np.sign(np.mean(local[len(pair_x) :, 1]) - yx[0]) or 1.0
        ys = [yx[0] + sgn * w / 2 for w in (model.outer_width, model.inner_width)]
    if len(pair_y) == 2:
        lo, hi = np.sort(xy)
        xs = [0.5 * (lo + hi) + off for off in _offsets(hi - lo, rim_spacings_x(model), tol)]
    else:
        sgn = np.sign(np.mean(local[: len(pair_x), 0]) - xy[0]) or 1.0
        xs = [xy[0] + sgn * w / 2 for w in (model.outer_length, model.inner_length)]
    hx = model.outer_length / 2 + params.extent_tol
    hy = model.outer_width / 2 + params.extent_tol
    # Segment ends along x (y) relative to o; they may not run far past the rim's corners.
    ends_x = (E[list(pair_x)] - o) @ ex
    ends_y = (E[list(pair_y)] - o) @ ey
    dz = float(np.mean(local[:, 2]))
    out = []
    for x in xs:
        if np.abs(ends_x - x).max() > hx:
            continue
        for y in ys:
            if np.abs(ends_y - y).max() > hy:
                continue
            T = np.eye(4)
            T[:3, :3] = R
            T[:3, 3] = o + x * ex + y * ey + dz * ez
            out.append(T)
    return np.array(out) if out else np.zeros((0, 4, 4))


# --------------------------------------------------------------------------------------------
# Registration


@dataclass(frozen=True)
class Evidence:
    """What a pose hypothesis is scored against: the frame's edge points in the camera frame
    (n, 3) in m with an image (h, w) int32 of their indices at their pixels (−1 elsewhere), and
    the depth image (h, w) in m with its intrinsics and ``T_cam_world`` (4, 4), to tell which
    model points are hidden behind something nearer (see :func:`confidences`). Built by
    :func:`make_evidence`."""

    points_cam: F64
    index_image: NDArray[np.int32]
    depth: NDArray[np.float32]
    info: CameraInfo
    T_cam_world: F64
    params: DetectorParams


def make_evidence(
    frame: RGBDFrame,
    edges: EdgePoints,
    params: DetectorParams,
    idx: NDArray[np.int64] | None = None,
) -> Evidence:
    """The :class:`Evidence` of the edge points ``idx`` (all when None) of ``frame``."""
    pick = slice(None) if idx is None else idx
    T_cam_world = invert(frame.T_world_cam)
    uv = edges.pixels[pick]
    index = np.full(frame.depth.shape, -1, dtype=np.int32)
    index[uv[:, 1], uv[:, 0]] = np.arange(uv.shape[0], dtype=np.int32)
    return Evidence(
        np.ascontiguousarray(transform_points(T_cam_world, edges.points_world[pick])),
        index,
        frame.depth,
        frame.info,
        T_cam_world,
        params,
    )


def confidence(T_world_box: F64, cloud: ModelCloud, evidence: Evidence) -> float:
    """c = |C| / |P| of one pose (see :func:`confidences`)."""
    eps = evidence.params.eps_confidence
    return float(confidences(T_world_box[None], cloud.points_box, evidence, eps)[0])


@njit(cache=True)
def _confidence_kernel(
    Ts_world_box: F64,
    points_box: F64,
    T_cam_world: F64,
    depth: NDArray[np.float32],
    index_image: NDArray[np.int32],
    points_cam: F64,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    jump_a: float,
    jump_b: float,
    eps: float,
    hit: NDArray[np.bool_],
    hidden: NDArray[np.bool_],
) -> None:
    """For each pose (k) and model point (m): whether the camera cannot see it (outside the
    image, behind it, or measured nearer by more than τ(z) = a + b z²) and whether an edge point
    lies within ``eps`` of it (both (k, m)).

    The edge points within ``eps`` of a point p project within fx · eps · √(p_z² + p_x²) /
    ((p_z − eps) p_z) pixels of it along u (likewise along v), so only the index image's window
    of that size is searched: the same answer as a KD-tree query, without building one.
    """
    h, w = depth.shape
    k, m = Ts_world_box.shape[0], points_box.shape[0]
    eps2 = eps * eps
    T = np.empty((4, 4))
    for i in range(k):
        T[:, :] = T_cam_world @ Ts_world_box[i]
        for j in range(m):
            hit[i, j] = False
            hidden[i, j] = True
            bx, by, bz = points_box[j, 0], points_box[j, 1], points_box[j, 2]
            pz = T[2, 0] * bx + T[2, 1] * by + T[2, 2] * bz + T[2, 3]
            if pz <= 0.0:
                continue
            px = T[0, 0] * bx + T[0, 1] * by + T[0, 2] * bz + T[0, 3]
            py = T[1, 0] * bx + T[1, 1] * by + T[1, 2] * bz + T[1, 3]
            uf = fx * px / pz + cx
            vf = fy * py / pz + cy
            u = np.round(uf)
            v = np.round(vf)
            if u < 0 or u >= w or v < 0 or v >= h:
                continue
            zm = depth[int(v), int(u)]
            hidden[i, j] = zm < pz - (jump_a + jump_b * pz * pz)
            if hidden[i, j]:
                continue
            near = max(pz - eps, 1e-6) * pz
            ru = fx * eps * np.sqrt(pz * pz + px * px) / near + 1e-6
            rv = fy * eps * np.sqrt(pz * pz + py * py) / near + 1e-6
            u0, u1 = max(int(np.ceil(uf - ru)), 0), min(int(np.floor(uf + ru)), w - 1)
            v0, v1 = max(int(np.ceil(vf - rv)), 0), min(int(np.floor(vf + rv)), h - 1)
            found = False
            for vv in range(v0, v1 + 1):
                for uu in range(u0, u1 + 1):
                    q = index_image[vv, uu]
                    if q < 0:
                        continue
                    dx = points_cam[q, 0] - px
                    dy = points_cam[q, 1] - py
                    dz = points_cam[q, 2] - pz
                    if dx * dx + dy * dy + dz * dz < eps2:
                        found = True
                        break
                if found:
                    break
            hit[i, j] = found


def confidences(Ts_world_box: F64, points_box: F64, evidence: Evidence, eps: float) -> F64:
    """Confidence (k,) of k poses (k, 4, 4) for model points P (m, 3) in the box frame.

    c = |C| / max(|P'|, min_visible · |P|), C the visible points of P with an edge point within
    ``eps`` (m). P' leaves out model points that the camera cannot see: outside the image, or
    with a measured depth nearer by more than the discontinuity threshold τ(z) (an occluder in
    front). The floor on the denominator keeps a mostly hidden pose from scoring high on the
    little that is left.
    """
    k, m = Ts_world_box.shape[0], points_box.shape[0]
    info, prm = evidence.info, evidence.params
    hit = np.empty((k, m), dtype=np.bool_)
    hidden = np.empty((k, m), dtype=np.bool_)
    _confidence_kernel(
        np.ascontiguousarray(Ts_world_box, dtype=np.float64),
        np.ascontiguousarray(points_box, dtype=np.float64),
        evidence.T_cam_world,
        evidence.depth,
        evidence.index_image,
        evidence.points_cam,
        info.fx,
        info.fy,
        info.cx,
        info.cy,
        prm.edges.jump_abs,
        prm.edges.jump_quad,
        eps,
        hit,
        hidden,
    )
    n_vis = (~hidden).sum(axis=1)
    n_hit = hit.sum(axis=1)
    return n_hit / np.maximum(n_vis, max(prm.min_visible * m, 1.0))


def rim_support(T_world_box: F64, cloud: ModelCloud, evidence: Evidence) -> float:
    """The smaller of the confidences of the outer and of the inner rim rectangle alone.

    A closed box (a lid) or a tray of the right outer size supports only the outer rectangle; an
    open container shows both rims.
    """
    eps = evidence.params.eps_confidence
    T = T_world_box[None]
    n = cloud.n_outer
    outer = confidences(T, cloud.points_box[:n], evidence, eps)[0]
    inner = confidences(T, cloud.points_box[n:], evidence, eps)[0]
    return float(min(outer, inner))


def in_image_share(T_world_box: F64, cloud: ModelCloud, frame: RGBDFrame) -> float:
    """Share of the model's rim points that project into the image, in front of the camera."""
    p = transform_points(invert(frame.T_world_cam) @ T_world_box, cloud.points_box)
    front = p[:, 2] > 0
    uv = frame.info.project(p[front])
    inside = (
        (uv[:, 0] >= 0)
        & (uv[:, 0] <= frame.info.width - 1)
        & (uv[:, 1] >= 0)
        & (uv[:, 1] <= frame.info.height - 1)
    )
    return float(inside.sum() / p.shape[0])


def canonical_pose(T_world_box: F64) -> F64:
    """The representative of the rim's 180° yaw symmetry whose x has a non-negative world-x
    component (world y if x is perpendicular to world x)."""
    x = T_world_box[:3, 0]
    k = 0 if abs(x[0]) > 1e-3 else 1
    if x[k] >= 0:
        return T_world_box
    T = T_world_box.copy()
    T[:3, 0] *= -1
    T[:3, 1] *= -1
    return T


@dataclass(frozen=True)
class _Candidate:
    model: ContainerModel
    T_world_box: F64
    confidence: float
    segments: tuple[LineSegment, ...]


def register_candidates(
    tuples: Sequence[RimTuple],
    segments: Sequence[LineSegment],
    points: F64,
    cloud: ModelCloud,
    evidence: Evidence,
    params: DetectorParams,
) -> list[_Candidate]:
    """Score all initial poses, ICP-refine the best (at most ``refined_per_place`` per place and
    ``max_refined`` in all, each with a quick score of at least ``min_prescore``), rescore."""
    owner: list[int] = []
    poses: list[F64] = []
    seen: set[tuple[int, ...]] = set()
    for k, tup in enumerate(tuples):
        for T in tup.Ts_world_box:
            # Near-identical initial poses (centre within 1 cm, yaw within 2°) are scored once.
            yaw = np.arctan2(T[1, 0], T[0, 0]) % np.pi
            key = (*np.round(T[:3, 3] / 0.01).astype(int), int(yaw / np.deg2rad(2.0)))
            if key in seen:
                continue
            seen.add(key)
            owner.append(k)
            poses.append(T)
    if not poses:
        return []
    Ts = np.array(poses)
    # Quick score with every 4th model point and a doubled tolerance.
    c0 = confidences(Ts, cloud.points_box[::4], evidence, 2 * params.eps_confidence)
    # The best few per place (centres closer than the NMS distance share a place).
    radius = params.nms_fraction * cloud.model.outer_width
    chosen: list[int] = []
    for i in np.argsort(-c0, kind="stable"):
        if len(chosen) >= params.max_refined or c0[i] < params.min_prescore:
            break
        same = sum(np.linalg.norm(Ts[j, :3, 3] - Ts[i, :3, 3]) < radius for j in chosen)
        if same < params.refined_per_place:
            chosen.append(int(i))
    out: list[_Candidate] = []
    for i in chosen:
        k, T0 = owner[i], Ts[i]
        tup = tuples[k]
        src = points[np.concatenate([segments[s].inliers for s in tup.segments])]
        res = icp_to_rectangles(
            src, rim_half_sizes(cloud.model), invert(T0), params.icp_max_dist, params.icp_iterations
        )
        if res.n_matches == 0:
            continue
        T = invert(res.T_target_source)
        conf = confidence(T, cloud, evidence)
        out.append(_Candidate(cloud.model, T, conf, tuple(segments[i] for i in tup.segments)))
    return out


def refine_with_edges(
    T_world_box: F64, cloud: ModelCloud, edges_world: F64, params: DetectorParams
) -> tuple[F64, float, int]:
    """Final ICP of the edge points within ``refine_radius`` of the rim (thinned to at most about
    2 × ``max_refine_points`` by a regular stride): (T_world_box, rms, n)."""
    m = cloud.model
    r = params.refine_radius
    p_box = transform_points(invert(T_world_box), edges_world)
    near = (
        (np.abs(p_box[:, 0]) < m.outer_length / 2 + r)
        & (np.abs(p_box[:, 1]) < m.outer_width / 2 + r)
        & (np.abs(p_box[:, 2]) < r)
    )
    p_box = p_box[near]
    d, _ = cloud.tree.query(p_box, distance_upper_bound=r)
    p_box = p_box[np.isfinite(d)]
    p_box = p_box[:: max(1, p_box.shape[0] // params.max_refine_points)]
    if p_box.shape[0] < 10:
        return T_world_box, float("nan"), int(p_box.shape[0])
    res = icp_to_rectangles(
        p_box, rim_half_sizes(m), np.eye(4), (r, r / 2), params.refine_iterations
    )
    if res.n_matches == 0:
        return T_world_box, float("nan"), 0
    return T_world_box @ invert(res.T_target_source), res.rms, res.n_matches


def refine_rim_plane(
    T_world_box: F64, model: ContainerModel, frame: RGBDFrame, params: DetectorParams
) -> tuple[F64, int]:
    """Tilt and height of the rim from a plane fit to the depth points on the rim's top face.

    Pixels inside the projected box whose points lie within ``plane_band`` of the rim plane and
    between the inner and the outer rectangle (``plane_margin`` away from both) are fitted by
    z = a x + b y + c in the box frame (one trimmed refit); the pose is tilted onto the plane and
    moved to it. Returns the new ``T_world_box`` and the number of points (pose unchanged if too
    few).
    """
    info = frame.info
    T_cam_box = invert(frame.T_world_cam) @ T_world_box
    hx, hy = model.outer_length / 2, model.outer_width / 2
    corners = transform_points(
        T_cam_box, np.array([[sx * hx, sy * hy, 0.0] for sx in (-1, 1) for sy in (-1, 1)])
    )
    if np.any(corners[:, 2] <= 0):
        return T_world_box, 0
    uv = info.project(corners)
    u0, v0 = np.clip(np.floor(uv.min(axis=0)).astype(int), 0, [info.width, info.height])
    u1, v1 = np.clip(np.ceil(uv.max(axis=0)).astype(int) + 1, 0, [info.width, info.height])
    st = params.plane_stride
    z = frame.depth[v0:v1:st, u0:u1:st].astype(np.float64)
    vv, uu = np.nonzero(np.isfinite(z))
    zz = z[vv, uu]
    uu, vv = uu * st + u0, vv * st + v0
    p_cam = np.stack([(uu - info.cx) / info.fx * zz, (vv - info.cy) / info.fy * zz, zz], axis=1)
    p = transform_points(invert(T_cam_box), p_cam)
    m = params.plane_margin
    ax, ay = np.abs(p[:, 0]), np.abs(p[:, 1])
    on_rim = (
        (np.abs(p[:, 2]) < params.plane_band)
        & (ax < hx - m)
        & (ay < hy - m)
        & ~((ax < model.inner_length / 2 + m) & (ay < model.inner_width / 2 + m))
    )
    p = p[on_rim]
    if p.shape[0] < 50:
        return T_world_box, int(p.shape[0])
    A = np.column_stack([p[:, 0], p[:, 1], np.ones(p.shape[0])])
    coef = np.linalg.lstsq(A, p[:, 2], rcond=None)[0]
    res = p[:, 2] - A @ coef
    keep = np.abs(res) < 3.0 * 1.4826 * np.median(np.abs(res)) + 1e-9
    coef = np.linalg.lstsq(A[keep], p[keep, 2], rcond=None)[0]
    n = np.array([-coef[0], -coef[1], 1.0])
    n /= np.linalg.norm(n)
    axis = np.array([-n[1], n[0], 0.0])  # z × n
    s, c = np.linalg.norm(axis), n[2]
    R = np.eye(3)
    if s > 1e-12:
        k = axis / s
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        R = np.eye(3) + s * K + (1 - c) * K @ K
    T_corr = np.eye(4)
    T_corr[:3, :3] = R
    T_corr[2, 3] = coef[2]
    return T_world_box @ T_corr, int(keep.sum())


def resolve_wall_shift(T_world_box: F64, cloud: ModelCloud, evidence: Evidence) -> F64:
    """The best of the pose and its shifts by one wall thickness along x and/or y (9 poses).

    Beyond the paper: with walls a few pixels wide, ICP can settle with the model's outer edge
    of a side on the data's inner edge (and the inner edge on nothing); such a pose still scores
    about half. The shifted poses are scored with the full confidence and the best is kept.
    """
    m = cloud.model
    shifts = np.array(
        [
            [sx * m.wall_thickness_x, sy * m.wall_thickness_y]
            for sx in (-1, 0, 1)
            for sy in (-1, 0, 1)
        ]
    )
    Ts = np.repeat(T_world_box[None], len(shifts), axis=0)
    Ts[:, :3, 3] += shifts @ T_world_box[:3, :2].T
    c = confidences(Ts, cloud.points_box, evidence, evidence.params.eps_confidence)
    best = int(np.argmax(c))
    return T_world_box if c[best] <= c[4] else Ts[best]


def _cast_on_rim_plane(T_world_box: F64, frame: RGBDFrame, uv: F64) -> F64:
    """Points (k, 2) in the box frame where the rays of pixels ``uv`` (n, 2) meet the rim plane
    z = 0 in front of the camera (rays parallel to it or behind it are left out)."""
    info = frame.info
    rays_cam = np.column_stack(
        [(uv[:, 0] - info.cx) / info.fx, (uv[:, 1] - info.cy) / info.fy, np.ones(uv.shape[0])]
    )
    T_box_cam = invert(T_world_box) @ frame.T_world_cam
    o = T_box_cam[:3, 3]
    d = rays_cam @ T_box_cam[:3, :3].T
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -o[2] / d[:, 2]
    ok = np.isfinite(t) & (t > 0)
    return o[None, :2] + t[ok, None] * d[ok, :2]


def _depth_residuals(
    T_world_box: F64, frame: RGBDFrame, p_box: F64, params: DetectorParams
) -> tuple[F64, F64]:
    """Measured minus own depth (m,) of points ``p_box`` (m, 3) of the box frame (NaN outside
    the image or without a measurement) and its tolerance ``plane_band`` + 0.004 z² (m, about
    3 σ_z of the PTSS at the point's depth z)."""
    info = frame.info
    pc = transform_points(invert(frame.T_world_cam) @ T_world_box, p_box)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.round(info.fx * pc[:, 0] / pc[:, 2] + info.cx)
        v = np.round(info.fy * pc[:, 1] / pc[:, 2] + info.cy)
    inside = (pc[:, 2] > 0) & (u >= 0) & (u < info.width) & (v >= 0) & (v < info.height)
    z = np.full(p_box.shape[0], np.nan)
    z[inside] = frame.depth[v[inside].astype(int), u[inside].astype(int)]
    return z - pc[:, 2], params.plane_band + 0.004 * pc[:, 2] ** 2


def _rim_top_support(
    T_world_box: F64, frame: RGBDFrame, p_box: F64, params: DetectorParams
) -> NDArray[np.bool_]:
    """Which points ``p_box`` (m, 3) of the box frame are measured where they are (m,) bool: in
    the image, with a measured depth within the tolerance of :func:`_depth_residuals`."""
    dz, tol = _depth_residuals(T_world_box, frame, p_box, params)
    with np.errstate(invalid="ignore"):
        return np.abs(dz) < tol


def rim_see_through(
    T_world_box: F64, model: ContainerModel, frame: RGBDFrame, params: DetectorParams
) -> float:
    """Share of the points on the middle line of the rim's top face (40 per side) that the
    camera sees through: measured farther than the face by more than the noise tolerance.

    Beyond the paper: a real rim is solid all around, so its top face is measured where it is or
    hidden behind something nearer (an arm), never seen through. A phantom rectangle made of the
    edges of two neighbouring boxes has parts of its "rim" over a box's inside or the gap between
    the boxes, where the depth lies far below it.
    """
    hx = 0.25 * (model.outer_length + model.inner_length)
    hy = 0.25 * (model.outer_width + model.inner_width)
    s = np.linspace(-1.0, 1.0, 40)
    one = np.ones_like(s)
    xy = np.concatenate(
        [
            np.column_stack([s * hx, hy * one]),
            np.column_stack([s * hx, -hy * one]),
            np.column_stack([hx * one, s * hy]),
            np.column_stack([-hx * one, s * hy]),
        ]
    )
    dz, tol = _depth_residuals(T_world_box, frame, np.column_stack([xy, np.zeros(len(xy))]), params)
    with np.errstate(invalid="ignore"):
        return float(np.mean(dz > tol))


def search_rim_offset(
    T_world_box: F64,
    model: ContainerModel,
    frame: RGBDFrame,
    edges: EdgePoints,
    params: DetectorParams,
) -> F64:
    """The in-plane shift of the rim (x and y searched apart) best supported by the frame.

    Beyond the paper: ICP of noisy edge points can stop about one wall thickness off, where the
    nearest-edge matching of :func:`refine_rim_in_plane` then locks onto the wrong rim line. Here
    the pixels of the colour and occluding edges within ``rim_depth_tol`` of the rim plane are
    cast onto it (no depth noise), and for shifts up to ``offset_range`` (steps of
    ``offset_step``) two supports are counted per axis: the share of cast points within
    ``offset_tol`` of the shifted rim lines (normalized by the best shift), and the share of
    points on the middle of the rim's top face whose measured depth lies on it (that tells the
    true rim from the pose one wall off, where the inner and outer lines swap). The shift with
    the largest sum wins, for y from the edges along x and for x from the edges along y.
    """
    sel = (edges.kinds & np.uint8(EdgeKind.COLOR | EdgeKind.OCCLUDING)) != 0
    z_box = transform_points(invert(T_world_box), edges.points_world[sel])[:, 2]
    uv = edges.pixels[sel][np.abs(z_box) < params.rim_depth_tol].astype(np.float64)
    p = _cast_on_rim_plane(T_world_box, frame, uv)
    if p.shape[0] < 30:
        return T_world_box
    hx, hy = model.outer_length / 2, model.outer_width / 2
    ix, iy = model.inner_length / 2, model.inner_width / 2
    shifts = np.arange(-params.offset_range, params.offset_range + 1e-9, params.offset_step)
    s = np.linspace(-0.8, 0.8, 24)
    best = np.zeros(2)
    for axis in (1, 0):  # y from the edges along x, then x from the edges along y
        h_out, h_in = (hy, iy) if axis == 1 else (hx, ix)
        e_in = ix if axis == 1 else iy  # extent of the inner edges along the other axis
        lines = np.array([-h_out, -h_in, h_in, h_out])
        along = np.abs(p[:, 1 - axis]) < e_in - 0.02
        q = p[along, axis]
        if q.size < 10:
            continue
        # Cast points within offset_tol of the shifted lines, from the sorted offsets to them.
        off = np.sort((q[:, None] - lines[None, :]).ravel())
        n_edge = (
            np.searchsorted(off, shifts + params.offset_tol)
            - np.searchsorted(off, shifts - params.offset_tol)
        ).astype(np.float64)
        # Middle of the rim's top face on both sides, at the shifted pose.
        mid = 0.5 * (h_out + h_in)
        pts = np.zeros((shifts.size, 2 * s.size, 3))
        pts[:, :, 1 - axis] = np.concatenate([s, s])[None, :] * e_in
        pts[:, :, axis] = np.repeat([-mid, mid], s.size)[None, :] + shifts[:, None]
        on = _rim_top_support(T_world_box, frame, pts.reshape(-1, 3), params)
        surface = on.reshape(shifts.size, -1).mean(axis=1)
        score = n_edge / max(float(n_edge.max()), 1.0) + surface
        best[axis] = shifts[int(np.argmax(score))]
    T_corr = np.eye(4)
    T_corr[:2, 3] = best
    return T_world_box @ T_corr


def refine_rim_in_plane(
    T_world_box: F64,
    model: ContainerModel,
    frame: RGBDFrame,
    edges: EdgePoints,
    params: DetectorParams,
) -> tuple[F64, int]:
    """x, y and yaw of the rim from the colour edges cast onto the rim plane.

    Beyond the paper: at the rim's depth discontinuities the sensor's flying pixels and edge
    jitter eat a pixel or two of the rim, so edge points with measured depth, and depth points on
    the rim's top face, sit millimetres off the true edges (towards the camera). A colour edge
    pixel is not moved by depth noise, and every rim edge lies in the rim plane (whose tilt and
    height :func:`refine_rim_plane` has fixed): the pixel's ray meets the plane on the edge. The
    colour edge pixels whose measured point lies within ``rim_depth_tol`` of the plane are
    intersected with it; each intersection within the current radius (``refine_radius``, halved
    at each of ``rim_iterations`` steps) of a rim edge gives its offset across that edge. The yaw
    is the least-squares slope of the offsets along the edges, one slope shared by all edges and
    one intercept per edge (so that an edge whose pixels sit off by a constant does not tilt it);
    then the mean offset across the edges along x and along y, each of the eight edges weighing
    the same, moves the pose. Returns the pose and the number of points of the last step (pose
    unchanged with fewer than 30 along either axis).
    """
    colour = (edges.kinds & np.uint8(EdgeKind.COLOR)) != 0
    z_box = transform_points(invert(T_world_box), edges.points_world[colour])[:, 2]
    uv = edges.pixels[colour][np.abs(z_box) < params.rim_depth_tol].astype(np.float64)
    hx, hy = model.outer_length / 2, model.outer_width / 2
    ix, iy = model.inner_length / 2, model.inner_width / 2
    lines_x = np.array([-hy, -iy, iy, hy])  # y of the rim edges along x
    lines_y = np.array([-hx, -ix, ix, hx])  # x of the rim edges along y
    n_used = 0
    radius = params.refine_radius
    for _ in range(params.rim_iterations):
        p = _cast_on_rim_plane(T_world_box, frame, uv)
        # Offsets across the nearest edge along x (for |x| inside that edge) and along y.
        rx = p[:, 1:2] - lines_x[None, :]
        rx[np.abs(p[:, 0:1]) > np.where(np.abs(lines_x) > iy, hx, ix)[None, :] + radius] = np.inf
        ry = p[:, 0:1] - lines_y[None, :]
        ry[np.abs(p[:, 1:2]) > np.where(np.abs(lines_y) > ix, hy, iy)[None, :] + radius] = np.inf
        kx, ky = np.argmin(np.abs(rx), axis=1), np.argmin(np.abs(ry), axis=1)
        bx, by = rx[np.arange(len(kx)), kx], ry[np.arange(len(ky)), ky]
        use_x = (np.abs(bx) < radius) & (np.abs(bx) <= np.abs(by))
        use_y = (np.abs(by) < radius) & (np.abs(by) < np.abs(bx))
        if use_x.sum() < 30 or use_y.sum() < 30:
            return T_world_box, n_used
        # Each of the eight edges weighs the same, however many pixels it covers.
        groups = np.concatenate([kx[use_x], 4 + ky[use_y]])
        w = 1.0 / np.bincount(groups, minlength=8)[groups]
        wx, wy = w[: int(use_x.sum())], w[int(use_x.sum()) :]
        # Yaw: one slope shared by all edges, an own offset per edge.
        A = np.zeros((len(groups), 9))
        A[np.arange(len(groups)), groups] = 1.0
        A[:, 8] = np.concatenate([p[use_x, 0], -p[use_y, 1]])
        bb = np.concatenate([bx[use_x], by[use_y]])
        sw = np.sqrt(w)
        dth = float(np.linalg.lstsq(A * sw[:, None], bb * sw, rcond=None)[0][8])
        bx = bx - dth * p[:, 0]
        by = by + dth * p[:, 1]
        T_corr = np.eye(4)
        T_corr[:2, :2] = [[np.cos(dth), -np.sin(dth)], [np.sin(dth), np.cos(dth)]]
        T_corr[0, 3] = float(np.sum(wy * by[use_y]) / np.sum(wy))
        T_corr[1, 3] = float(np.sum(wx * bx[use_x]) / np.sum(wx))
        T_world_box = T_world_box @ T_corr
        n_used = int(use_x.sum() + use_y.sum())
        radius /= 2
    return T_world_box, n_used


# --------------------------------------------------------------------------------------------
# The detector


def detect_containers(
    frame: RGBDFrame,
    models: Sequence[ContainerModel],
    params: DetectorParams,
    rng: np.random.Generator,
) -> ContainerDetectionResult:
    """Detect every container of the given ``models`` in ``frame``; best first.

    Never raises on bad sensor input: empty or all-NaN depth, mismatched sizes, invalid
    intrinsics or pose, or models that cannot appear in the image give a typed
    :class:`NoDetection`.
    """
    t0 = time.perf_counter()
    info = frame.info
    bad = check_input(
        frame.color, frame.depth, info.fx, info.fy, info.cx, info.cy, frame.T_world_cam
    )
    if bad is None and frame.depth.shape != (info.height, info.width):
        bad = NoDetection(
            NoDetectionReason.INVALID_INPUT,
            f"depth {frame.depth.shape} does not match the camera info {info.width}×{info.height}.",
        )
    if bad is not None:
        return ContainerDetectionResult((), bad)
    if not models:
        return ContainerDetectionResult(
            (), NoDetection(NoDetectionReason.INVALID_INPUT, "no container model was given.")
        )
    valid = (
        np.isfinite(frame.depth)
        & (frame.depth > params.edges.z_min)
        & (frame.depth < params.edges.z_max)
    )
    if not np.any(valid):
        return ContainerDetectionResult(
            (),
            NoDetection(
                NoDetectionReason.NO_VALID_DEPTH, "the depth image has no valid measurement."
            ),
        )
    fitting = models_that_fit(
        models,
        np.where(valid, frame.depth, np.nan),
        info.fx,
        info.width,
        info.height,
        params.min_model_px,
    )
    if not fitting:
        names = ", ".join(m.name for m in models)
        return ContainerDetectionResult(
            (),
            NoDetection(
                NoDetectionReason.MODEL_DOES_NOT_FIT,
                f"no model ({names}) can appear whole and "
                f"large enough in a {info.width}×{info.height} image at the measured depths.",
            ),
        )

    edges = detect_edges(frame, params.edges)
    t_edges = time.perf_counter()
    if edges.points_world.shape[0] < params.min_edge_points:
        return ContainerDetectionResult(
            (),
            NoDetection(
                NoDetectionReason.NO_EDGES, f"only {edges.points_world.shape[0]} edge points."
            ),
            edges=edges,
            times=StageTimes(edges=t_edges - t0, total=t_edges - t0),
        )
    ds = voxel_downsample(edges.points_world, params.voxel)
    points = np.ascontiguousarray(edges.points_world[ds])
    points_fit = smoothed_points(frame, edges, ds, params.edges)
    lines = detect_lines(points_fit, params.lines, rng)
    t_lines = time.perf_counter()

    evidence = make_evidence(frame, edges, params, ds)
    cam = frame.T_world_cam[:3, 3]
    seg_params = params.segments
    all_segments: list[LineSegment] = []
    candidates: list[_Candidate] = []
    n_tuples = 0
    t_tuples = 0.0
    connected = connected_segments(points_fit, lines, seg_params)
    listed: set[int] = set()
    pools: list[tuple[ContainerModel, Sequence[LineSegment], ModelCloud]] = []
    for model in fitting:
        segs = filter_by_length(
            connected,
            seg_params.min_length_ratio * shortest_rim_edge(model),
            (1 + seg_params.length_tolerance) * longest_rim_edge(model),
        )
        all_segments += [s for s in segs if id(s) not in listed]
        listed.update(id(s) for s in segs)
        ts = time.perf_counter()
        sampling = sample_rim_tuples(segs, model, cam, params, rng)
        t_tuples += time.perf_counter() - ts
        n_tuples += len(sampling.examined)
        cloud = model_cloud(model, params.model_spacing)
        candidates += register_candidates(sampling.tuples, segs, points, cloud, evidence, params)
        pools.append((model, segs, cloud))
    times_partial = dict(edges=t_edges - t0, lines=t_lines - t_edges, tuples=t_tuples)
    if not all_segments:
        return _empty(
            NoDetectionReason.NO_SEGMENTS,
            "no line segment has a plausible length for the models.",
            edges,
            (),
            0,
            t0,
            times_partial,
        )
    final = _final_detections(candidates, frame, edges, evidence, params)
    # Fallbacks (module docstring): lone parallel pairs of rim edges, then lone corners.
    for corners in (False, True):
        if final.detections:
            break
        fallback: list[_Candidate] = []
        for model, pool, cloud in pools:
            ts = time.perf_counter()
            sampling = (
                sample_rim_corners(pool, model, cam, params)
                if corners
                else sample_rim_tuples(pool, model, cam, params, rng, lone_pairs=True)
            )
            t_tuples += time.perf_counter() - ts
            n_tuples += len(sampling.examined)
            fallback += register_candidates(sampling.tuples, pool, points, cloud, evidence, params)
        times_partial["tuples"] = t_tuples
        candidates += fallback
        if fallback:
            second = _final_detections(fallback, frame, edges, evidence, params)
            final = _FinalStage(
                second.detections,
                max(final.best_low, second.best_low),
                final.n_rejected + second.n_rejected,
            )
    if not candidates:
        return _empty(
            NoDetectionReason.NO_CANDIDATES,
            f"none of {n_tuples} segment tuples fits a container rim.",
            edges,
            tuple(all_segments),
            n_tuples,
            t0,
            times_partial,
        )
    t_end = time.perf_counter()
    times = StageTimes(
        edges=t_edges - t0,
        lines=t_lines - t_edges,
        tuples=t_tuples,
        registration=t_end - t_lines - t_tuples,
        total=t_end - t0,
    )
    if not final.detections:
        rejected = (
            f"; {final.n_rejected} confident candidate(s) failed the rim checks"
            if final.n_rejected
            else ""
        )
        return ContainerDetectionResult(
            (),
            NoDetection(
                NoDetectionReason.LOW_CONFIDENCE,
                f"best confidence {final.best_low:.2f} is below {params.min_confidence:.2f}"
                f"{rejected}.",
            ),
            edges,
            tuple(all_segments),
            n_tuples,
            times,
        )
    by_name = {m.name: m for m in fitting}
    kept: list[ContainerDetection] = []
    for det in sorted(final.detections, key=lambda d: -d.confidence):
        model = by_name[det.model_name]
        if not any(
            volumes_overlap(det.T_world_box, model, k.T_world_box, by_name[k.model_name], params)
            for k in kept
        ):
            kept.append(det)
    return ContainerDetectionResult(tuple(kept), None, edges, tuple(all_segments), n_tuples, times)


def volumes_overlap(
    T_world_a: F64,
    model_a: ContainerModel,
    T_world_b: F64,
    model_b: ContainerModel,
    params: DetectorParams,
) -> bool:
    """True if two detected containers would occupy the same space: a point of either's outer
    rim lies inside the other's box (its outer rectangle shrunk by ``overlap_margin``, from the
    rim down to its floor).

    Beyond the paper: a rectangle of edges of two neighbouring boxes (a rim edge of each, as when
    a smaller box stands beside the container, its long side as long as the container's short
    one) can pass every check of its own; but it overlaps the container, and two solid boxes
    never do, so the less confident of two overlapping detections is dropped.
    """
    for T_a, m_a, T_b, m_b in (
        (T_world_a, model_a, T_world_b, model_b),
        (T_world_b, model_b, T_world_a, model_a),
    ):
        cloud = model_cloud(m_b, params.model_spacing)
        p = transform_points(invert(T_a) @ T_b, cloud.points_box[: cloud.n_outer])
        inside = (
            (np.abs(p[:, 0]) < m_a.outer_length / 2 - params.overlap_margin)
            & (np.abs(p[:, 1]) < m_a.outer_width / 2 - params.overlap_margin)
            & (p[:, 2] > -m_a.height)
            & (p[:, 2] < m_b.height)
        )
        if inside.any():
            return True
    return False


@dataclass(frozen=True)
class _FinalStage:
    """Detections of :func:`_final_detections`; ``best_low`` the best confidence below
    ``min_confidence``, ``n_rejected`` confident candidates that failed a rim check."""

    detections: tuple[ContainerDetection, ...]
    best_low: float
    n_rejected: int


def _final_detections(
    candidates: Sequence[_Candidate],
    frame: RGBDFrame,
    edges: EdgePoints,
    evidence: Evidence,
    params: DetectorParams,
) -> _FinalStage:
    """Final refinement and checks of the best ``max_final`` candidates (module docstring)."""
    detections: list[ContainerDetection] = []
    widths: list[float] = []
    best_low = 0.0
    n_rejected = 0
    n_final = 0
    for cand in sorted(candidates, key=lambda c: -c.confidence):
        if n_final >= params.max_final:
            break
        if cand.confidence < params.min_refine_confidence:
            best_low = max(best_low, cand.confidence)
            break
        centre = cand.T_world_box[:3, 3]
        if any(
            np.linalg.norm(d.T_world_box[:3, 3] - centre)
            < params.nms_fraction * min(cand.model.outer_width, w)
            for d, w in zip(detections, widths, strict=True)
        ):
            continue
        n_final += 1
        cloud = model_cloud(cand.model, params.model_spacing)
        near = edges_near(edges, cand.T_world_box, cand.model)
        T, rms, n_pts = refine_with_edges(cand.T_world_box, cloud, near.points_world, params)
        T = resolve_wall_shift(T, cloud, evidence)
        T, _ = refine_rim_plane(T, cand.model, frame, params)
        T = search_rim_offset(T, cand.model, frame, near, params)
        T, _ = refine_rim_in_plane(T, cand.model, frame, near, params)
        conf = confidence(T, cloud, evidence)
        if conf < params.min_confidence:
            best_low = max(best_low, conf)
            continue
        if (
            rim_support(T, cloud, evidence) < params.min_rim_support
            or in_image_share(T, cloud, frame) < params.min_in_image
            or rim_see_through(T, cand.model, frame, params) > params.max_see_through
        ):
            n_rejected += 1
            continue
        detections.append(
            ContainerDetection(
                model_name=cand.model.name,
                T_world_box=canonical_pose(T),
                confidence=conf,
                segments=cand.segments,
                rms=rms,
                n_edge_points=n_pts,
            )
        )
        widths.append(cand.model.outer_width)
    return _FinalStage(tuple(detections), best_low, n_rejected)


def edges_near(
    edges: EdgePoints, T_world_box: F64, model: ContainerModel, margin: float = 0.1
) -> EdgePoints:
    """The edge points within the rim's half diagonal plus ``margin`` (m) of its centre: all
    that the final refinements of a candidate can use (its pose moves by centimetres at most)."""
    r = 0.5 * float(np.hypot(model.outer_length, model.outer_width)) + margin
    d = edges.points_world - T_world_box[:3, 3]
    keep = np.einsum("ij,ij->i", d, d) < r * r
    return EdgePoints(
        edges.points_world[keep], edges.pixels[keep], edges.kinds[keep], edges.T_world_cam
    )


def _empty(
    reason: NoDetectionReason,
    message: str,
    edges: EdgePoints,
    segments: tuple[LineSegment, ...],
    n_tuples: int,
    t0: float,
    times: dict[str, float],
) -> ContainerDetectionResult:
    return ContainerDetectionResult(
        (),
        NoDetection(reason, message),
        edges,
        segments,
        n_tuples,
        StageTimes(**times, total=time.perf_counter() - t0),
    )


def overlay_image(
    frame: RGBDFrame,
    result: ContainerDetectionResult,
    models: Sequence[ContainerModel],
    rng: np.random.Generator,
) -> NDArray[np.uint8]:
    """An RGB picture (h, w, 3) like the paper's Fig. 3: the dimmed colour image, edge points in
    cyan, validated segments in random colours (from ``rng``), detected rims in yellow."""
    img = (frame.color // 2).copy()
    if result.edges is not None:
        uv = result.edges.pixels
        img[uv[:, 1], uv[:, 0]] = (0, 255, 255)
    T_cam_world = invert(frame.T_world_cam)

    def draw(a_world: F64, b_world: F64, color: tuple[int, int, int], width: int) -> None:
        p = transform_points(T_cam_world, np.array([a_world, b_world]))
        if np.all(p[:, 2] > 0):
            uv = np.round(frame.info.project(p)).astype(int)
            cv2.line(
                img, (int(uv[0, 0]), int(uv[0, 1])), (int(uv[1, 0]), int(uv[1, 1])), color, width
            )

    for s in result.segments:
        c = rng.integers(60, 256, 3)
        draw(s.start, s.end, (int(c[0]), int(c[1]), int(c[2])), 1)
    by_name = {m.name: m for m in models}
    for det in result.detections:
        model = by_name.get(det.model_name)
        if model is None:
            continue
        for ab in transform_points(det.T_world_box, rim_edges(model).reshape(-1, 3)).reshape(
            -1, 2, 3
        ):
            draw(ab[0], ab[1], (255, 255, 0), 2)
    return img
