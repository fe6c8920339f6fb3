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
from dataclasses import dataclass, field, replace
from enum import StrEnum

import cv2
import numpy as np
from numba import njit
from numpy.typing import NDArray

from kittingbot.assets.containers import ContainerModel, SlotInsert
from kittingbot.assets.parts.cad import ES1, ES2, PIPE
from kittingbot.core.records import RGBDFrame
from kittingbot.core.transforms import invert
from kittingbot.perception.hose_pieces import (
    CentreLine,
    centre_line,
    fit_cylinders,
    height_map,
    merge_occluded,
    piece_ends,
)

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]
B8 = NDArray[np.bool_]
I32 = NDArray[np.int32]


class PartKind(StrEnum):
    """What a segment is: the container's part kind, or not a part at all."""

    SUPPORT = "support"
    PIPE = "pipe"
    UNKNOWN = "unknown"


class SegmentationFailure(StrEnum):
    """Why a view gave no part segment."""

    INVALID_INPUT = "invalid_input"
    NO_VALID_DEPTH = "no_valid_depth"
    EMPTY_CONTAINER = "empty_container"
    ONLY_UNKNOWN = "only_unknown"


@dataclass(frozen=True)
class SegmentationParams:
    """Segmentation settings (lengths in m).

    ``wall_margin``/``floor_margin``/``insert_margin``: content starts this far inside the inner
    walls, above the floor and above the insert blocks. ``max_above_rim``: content may stick
    out of the box this far. ``min_valid_fraction``: a view needs this share of finite depth
    inside the box's inner opening. ``support_window_px``/``support_link``: Euclidean
    clustering of supports (pixel window, link distance). ``pipe_window_px``/``pipe_link``: the
    same for pipes, on points smoothed over ``smooth_px`` px within ``smooth_band`` in z (the
    wrist camera's σ_z is ≈ 3 mm on rubber at 0.45 m); pixels lying ``valley_depth`` below the
    mean height around them (``valley_px`` window) are creases between hoses and join no
    cluster. For every kind, pixels with less than ``min_support`` of their smoothing window
    within ``smooth_band`` are flying pixels (between a part's edge and what lies behind it)
    and are dropped from the content. Links between pipe pixels are also refused where the
    surface turns concave by more than ``concave_tol`` (normals over ``normal_px`` px).
    ``min_points``: smaller clusters are dropped as noise. A pipe cluster whose median
    visible width is above ``split_width`` hose diameters (two hoses pressed together at one
    height, the groove between them too shallow for a crease) is clustered again with
    ``split_link`` and ``split_concave_tol`` (:func:`_split_wide`). The kept clusters then
    grow back over the content pixels they left out (creases, flying pixels, small
    fragments), up to ``grow_px`` px, each step within ``grow_link`` (:func:`_grow_kernel`);
    the points of a segment are its cluster's, its mask is the grown region. Content that no
    grown region reached goes, as whole connected pieces of at least ``claim_min_px`` px, to the
    one pipe whose hose volume around its centre line holds ``claim_share`` of it (radius plus
    ``claim_tol``; hidden stretches up to ``claim_chord`` bridged: :func:`_claim_leftovers`).
    ``fill_px``: holes (no depth) of a mask up to this radius are closed. ``bin``: centre-line
    bin length of pipes; ``cylinder_tol``: largest deviation of the centre line from one
    cylinder piece. ``max_fit_points``: fits use at most about this many points.
    ``pipe_min_width``: a pipe segment's median visible width is at least this many hose
    diameters (a hose lying beside a higher one shows a strip). ``top_band``: a part's top
    height is the median of its points within this of its 95th height percentile (unbiased
    by the axial noise on a flat top). Pieces of one hose cut by a hose lying across it are joined
    (:func:`merge_occluded`, :func:`join_cost`; ``merge_*``, height map of ``occluder_cell``;
    ``merge_weights``: the join's log-odds (:func:`join_costs`), fitted by logistic regression on
    the 3216 candidate joins of 200 dev views — suite seeds 7000… and 11000…, never the benchmark's
    — with the weight of an open hidden stretch raised to −6 by hand, as that is physical evidence
    against the join, and the bias raised by 7 on the precision and recall of dev views (the
    regression judges each candidate pair alone; the joins taken are the set of least total
    cost, :func:`assign_joins`); a joined chain of pieces and gaps is at most
    ``merge_max_length`` hoses long) at their ends from :func:`piece_ends` (``short_piece``,
    ``short_min_spread``, ``end_radius``; a piece shorter than ``short_piece`` joined at both
    ends bridges only two ends that are a likely join themselves), with the ends' height slopes
    over ``slope_bins`` centre-line bins (:func:`end_slopes`). ``pipe_min_length``: a
    pipe segment (after joining) whose centre line is shorter is a fragment that cannot be told
    apart from the end of a hose hidden elsewhere, and is returned as ``UNKNOWN``.
    """

    wall_margin: float = 0.010
    floor_margin: float = 0.006
    insert_margin: float = 0.008
    max_above_rim: float = 0.12
    min_valid_fraction: float = 0.05
    support_window_px: int = 3
    support_link: float = 0.008
    pipe_window_px: int = 2
    pipe_link: float = 0.005
    smooth_px: int = 2
    smooth_band: float = 0.008
    valley_px: int = 6
    valley_depth: float = 0.0015
    min_support: float = 0.5
    normal_px: int = 3
    concave_tol: float = 0.5
    min_points: int = 250
    fill_px: int = 3
    bin: float = 0.02
    cylinder_tol: float = 0.006
    max_fit_points: int = 2000
    top_band: float = 0.015
    occluder_cell: float = 0.004
    merge_gap: float = 0.30
    merge_angle_deg: float = 70.0
    merge_top_tol: float = 0.005
    merge_weights: tuple[float, ...] = (
        13.3,
        -36.95,
        -113.97,
        -30.03,
        3.32,
        -6.0,
        12.92,
        21.27,
        260.51,
        74.82,
        -45.38,
        79.26,
        292.17,
    )
    merge_max_length: float = 1.0
    pipe_min_width: float = 0.25
    pipe_min_length: float = 0.10
    grow_link: float = 0.006
    grow_px: int = 10
    short_piece: float = 0.06
    split_width: float = 1.5
    split_link: float = 0.002
    split_concave_tol: float = 0.15
    end_radius: float = 0.035
    short_min_spread: float = 0.02
    slope_bins: int = 4
    claim_min_px: int = 20
    claim_tol: float = 0.012
    claim_share: float = 0.8
    claim_chord: float = 0.22


@dataclass(frozen=True)
class Cylinder:
    """A straight piece of a pipe: axis from ``p0_world`` to ``p1_world`` (3,) m, ``radius`` m."""

    p0_world: F64
    p1_world: F64
    radius: float

    @property
    def centroid_world(self) -> F64:
        """Axis midpoint (3,) in world, m."""
        out: F64 = 0.5 * (self.p0_world + self.p1_world)
        return out

    @property
    def length(self) -> float:
        """Axis length in m."""
        return float(np.linalg.norm(self.p1_world - self.p0_world))


@dataclass(frozen=True)
class PartSegment:
    """One segmented part.

    ``kind``: what it was recognised as (``UNKNOWN``: its geometry fits no part of the box's
    kind; ``reason`` says why). ``points_world``/``points_box`` (n, 3) m: its content points.
    ``mask`` (h, w) bool: its pixels in the frame (holes without depth closed). ``centroid_world``
    (3,) m; ``axes_world`` (3, 3): principal axes as columns, largest variance first, of the
    points' horizontal spread (columns 0, 1 horizontal in the box frame, 2 = box z);
    ``extent`` (3,) m: robust extent along those axes. ``top_z_box`` (m): height of its top
    surface in the box frame (see ``SegmentationParams.top_band``).
    ``centre_line``/``cylinders``: pipes only.
    """

    kind: PartKind
    points_world: F64
    points_box: F64
    mask: B8
    centroid_world: F64
    axes_world: F64
    extent: F64
    top_z_box: float
    centre_line: CentreLine | None = None
    cylinders: tuple[Cylinder, ...] = ()
    reason: str = ""


@dataclass(frozen=True)
class ContainerContent:
    """The extracted content of a container as an organized cloud.

    ``points_box`` (h, w, 3) float32 m in the box frame (meaningful where ``valid``; smoothed
    for pipes); ``content`` (h, w) bool: pixels whose point lies inside the inner volume (flying
    pixels removed); ``valid`` (h, w):
    finite depth; ``labels`` (h, w) int32: cluster id per content pixel (−1 elsewhere) of the
    clusters kept (at least ``min_points``), before the pieces of one hose are joined.
    """

    points_box: F32
    content: B8
    valid: B8
    labels: I32


@dataclass(frozen=True)
class SegmentationResult:
    """Segments of one view: ``segments`` (parts of the expected kind, highest first) and
    ``unknown`` (clusters that fit no part). ``failure`` is set when there is no part segment
    (``detail`` explains). ``T_world_box`` (4, 4), ``container``, ``insert`` as given;
    ``time_s`` wall time of the segmentation."""

    segments: tuple[PartSegment, ...]
    unknown: tuple[PartSegment, ...]
    content: ContainerContent | None
    T_world_box: F64
    container: ContainerModel
    insert: SlotInsert | None
    expected: PartKind
    failure: SegmentationFailure | None = None
    detail: str = ""
    time_s: float = 0.0
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """At least one part segment."""
        return self.failure is None


# ------------------------------------------------------------------------------------ kernels
@njit(cache=True)
def _content_kernel(
    depth: F32,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    R: F64,
    t: F64,
    lo: F64,
    hi: F64,
    opening: F64,
    P: F32,
    content: B8,
    valid: B8,
) -> tuple[int, int]:
    """Back-project into the box frame; flag content points. Returns (finite in the opening,
    pixels looking into the opening), both counted on the even pixels of even rows."""
    h, w = depth.shape
    n_open = 0
    n_finite = 0
    for v in range(h):
        for u in range(w):
            z = depth[v, u]
            content[v, u] = False
            if not (z > 0.0 and z < 1e6):
                valid[v, u] = False
                P[v, u, 0] = np.nan
                P[v, u, 1] = np.nan
                P[v, u, 2] = np.nan
                continue
            valid[v, u] = True
            xc = (u - cx) / fx * z
            yc = (v - cy) / fy * z
            px = R[0, 0] * xc + R[0, 1] * yc + R[0, 2] * z + t[0]
            py = R[1, 0] * xc + R[1, 1] * yc + R[1, 2] * z + t[1]
            pz = R[2, 0] * xc + R[2, 1] * yc + R[2, 2] * z + t[2]
            P[v, u, 0] = px
            P[v, u, 1] = py
            P[v, u, 2] = pz
            if (v | u) & 1 == 0 and abs(px) <= opening[0] and abs(py) <= opening[1]:
                n_finite += 1
            if lo[0] <= px <= hi[0] and lo[1] <= py <= hi[1] and lo[2] <= pz <= hi[2]:
                content[v, u] = True
    # pixels whose ray crosses the rim plane inside the opening (with or without depth); both
    # counts on every second pixel and row
    for v in range(0, h, 2):
        for u in range(0, w, 2):
            dx = (u - cx) / fx
            dy = (v - cy) / fy
            ox = R[0, 0] * dx + R[0, 1] * dy + R[0, 2]
            oy = R[1, 0] * dx + R[1, 1] * dy + R[1, 2]
            oz = R[2, 0] * dx + R[2, 1] * dy + R[2, 2]
            if oz >= 0.0:
                continue
            s = -t[2] / oz
            if s <= 0.0:
                continue
            if abs(t[0] + s * ox) <= opening[0] and abs(t[1] + s * oy) <= opening[1]:
                n_open += 1
    return n_finite, n_open


@njit(cache=True)
def _smooth_kernel(
    P: F32, content: B8, r: int, band: float, points: bool, S: F32, support: F32
) -> None:
    """Edge-preserving mean (h, w, 3) of content points over a (2 r + 1)² window, only over
    neighbours whose z is within ``band`` of the centre's (does not blend across hoses), and
    the share of the window's content neighbours inside that band (``support``, (h, w); low on
    flying pixels, which sit between a foreground and a background surface). With ``points``
    False only ``support`` is written (``S`` may be any (1, 1, 3) array)."""
    h, w = content.shape
    for v in range(h):
        for u in range(w):
            support[v, u] = 0.0
            if not content[v, u]:
                if points:
                    S[v, u, 0] = np.nan
                    S[v, u, 1] = np.nan
                    S[v, u, 2] = np.nan
                continue
            zc = P[v, u, 2]
            n = 0
            m = 0
            v0, v1, u0, u1 = max(0, v - r), min(h, v + r + 1), max(0, u - r), min(w, u + r + 1)
            if points:
                sx = 0.0
                sy = 0.0
                sz = 0.0
                for vv in range(v0, v1):
                    for uu in range(u0, u1):
                        if content[vv, uu]:
                            m += 1
                            if abs(P[vv, uu, 2] - zc) < band:
                                sx += P[vv, uu, 0]
                                sy += P[vv, uu, 1]
                                sz += P[vv, uu, 2]
                                n += 1
                S[v, u, 0] = sx / n
                S[v, u, 1] = sy / n
                S[v, u, 2] = sz / n
            else:  # counts only, without branches
                for vv in range(v0, v1):
                    for uu in range(u0, u1):
                        c = content[vv, uu]
                        m += c
                        n += c & (abs(P[vv, uu, 2] - zc) < band)
            support[v, u] = n / m


@njit(cache=True)
def _normals_kernel(P: F32, content: B8, k: int, cam: F64, N: F32) -> None:
    """Unit normals (h, w, 3) by central differences over ``k`` px (NaN where a neighbour is
    missing), oriented towards the camera position ``cam`` (3,)."""
    h, w = content.shape
    for v in range(h):
        for u in range(w):
            N[v, u, 0] = np.nan
            N[v, u, 1] = np.nan
            N[v, u, 2] = np.nan
            ul, ur, vu, vd = u - k, u + k, v - k, v + k
            if not content[v, u] or ul < 0 or ur >= w or vu < 0 or vd >= h:
                continue
            if not (content[v, ul] and content[v, ur] and content[vu, u] and content[vd, u]):
                continue
            ax = P[v, ur, 0] - P[v, ul, 0]
            ay = P[v, ur, 1] - P[v, ul, 1]
            az = P[v, ur, 2] - P[v, ul, 2]
            bx = P[vd, u, 0] - P[vu, u, 0]
            by = P[vd, u, 1] - P[vu, u, 1]
            bz = P[vd, u, 2] - P[vu, u, 2]
            nx = ay * bz - az * by
            ny = az * bx - ax * bz
            nz = ax * by - ay * bx
            nn = np.sqrt(nx * nx + ny * ny + nz * nz)
            if nn <= 0.0:
                continue
            to_cam = nx * (cam[0] - P[v, u, 0]) + ny * (cam[1] - P[v, u, 1])
            if to_cam + nz * (cam[2] - P[v, u, 2]) < 0.0:
                nn = -nn
            N[v, u, 0] = nx / nn
            N[v, u, 1] = ny / nn
            N[v, u, 2] = nz / nn


@njit(cache=True)
def _cluster_kernel(
    P: F32, content: B8, N: F32, win: int, link: float, concave_tol: float, labels: I32
) -> int:
    """Euclidean clustering of an organized cloud: neighbours in a (2 win + 1)² pixel window
    join when closer than ``link`` (m) and, where both have normals ``N`` (NaN: none), the step
    does not turn concave by more than ``concave_tol``: (n_b − n_a)·(p_b − p_a)/|p_b − p_a| ≥
    −concave_tol (a hose is convex, the crease between two touching hoses is not); with
    ``concave_tol`` > 0 a pixel without a normal links only within ``link`` / 2 (with
    ``concave_tol`` 0 the normals are not read: ``N`` may be any (1, 1, 3) array). Writes
    ``labels`` (−1 outside ``content``); returns the cluster count."""
    h, w = content.shape
    link2 = link * link
    stack = np.empty(h * w, np.int64)
    for v in range(h):
        for u in range(w):
            labels[v, u] = -1 if content[v, u] else -2  # −2: not content, while searching
    n = 0
    for v0 in range(h):
        for u0 in range(w):
            if labels[v0, u0] != -1:
                continue
            labels[v0, u0] = n
            stack[0] = v0 * w + u0
            top = 1
            while top > 0:
                top -= 1
                idx = stack[top]
                v = idx // w
                u = idx - v * w
                px, py, pz = P[v, u, 0], P[v, u, 1], P[v, u, 2]
                nx = ny = nz = np.float32(0.0)
                if concave_tol > 0.0:
                    nx, ny, nz = N[v, u, 0], N[v, u, 1], N[v, u, 2]
                for vv in range(max(0, v - win), min(h, v + win + 1)):
                    for uu in range(max(0, u - win), min(w, u + win + 1)):
                        if labels[vv, uu] != -1:  # labelled, or not content
                            continue
                        dx = P[vv, uu, 0] - px
                        dy = P[vv, uu, 1] - py
                        dz = P[vv, uu, 2] - pz
                        d2 = dx * dx + dy * dy + dz * dz
                        if d2 > link2:
                            continue
                        if concave_tol > 0.0:
                            mx = N[vv, uu, 0]
                            if not (nx == nx and mx == mx):
                                if d2 > 0.25 * link2:
                                    continue
                            elif d2 > 0.0:
                                turn = (mx - nx) * dx + (N[vv, uu, 1] - ny) * dy
                                turn += (N[vv, uu, 2] - nz) * dz
                                if turn < -concave_tol * np.sqrt(d2):
                                    continue
                        labels[vv, uu] = n
                        stack[top] = vv * w + uu
                        top += 1
            n += 1
    for v in range(h):
        for u in range(w):
            if labels[v, u] == -2:
                labels[v, u] = -1
    return n


@njit(cache=True)
def _grow_kernel(
    P: F32, content: B8, valid: B8, seeds: I32, link: float, max_steps: int, max_blind: int
) -> I32:
    """Labels (h, w) grown from ``seeds`` (−1: none) by a breadth-first search over 8-neighbours,
    all clusters at once (a pixel goes to the cluster that reaches it first): into ``content``
    pixels whose point ``P`` lies within ``link`` (m) of the pixel they are reached from, at
    most ``max_steps`` px from the seed, and through pixels without depth at most
    ``max_blind`` px from the last pixel with depth. Gives back the pixels that clustering
    left out (creases, flying pixels at the part's edge, dropouts) to the part they belong to."""
    h, w = content.shape
    out = seeds.copy()
    steps = np.zeros((h, w), np.int32)
    blind = np.zeros((h, w), np.int32)
    anchor = np.empty((h, w), np.int64)  # last pixel with depth on the way (flat index)
    queue = np.empty(h * w, np.int64)
    head = 0
    tail = 0
    for v in range(h):
        for u in range(w):
            if seeds[v, u] >= 0:
                queue[tail] = v * w + u
                anchor[v, u] = v * w + u
                tail += 1
    while head < tail:
        idx = queue[head]
        head += 1
        v = idx // w
        u = idx - v * w
        if steps[v, u] >= max_steps:
            continue
        a = anchor[v, u]
        av = a // w
        au = a - av * w
        reach = link * (blind[v, u] + 1)
        for dv in (-1, 0, 1):
            vv = v + dv
            if vv < 0 or vv >= h:
                continue
            for du in (-1, 0, 1):
                uu = u + du
                if uu < 0 or uu >= w or out[vv, uu] >= 0:
                    continue
                if valid[vv, uu]:
                    if not content[vv, uu]:
                        continue
                    dx = P[vv, uu, 0] - P[av, au, 0]
                    dy = P[vv, uu, 1] - P[av, au, 1]
                    dz = P[vv, uu, 2] - P[av, au, 2]
                    if dx * dx + dy * dy + dz * dz > reach * reach:
                        continue
                    blind[vv, uu] = 0
                    anchor[vv, uu] = vv * w + uu
                else:
                    if blind[v, u] >= max_blind:
                        continue
                    blind[vv, uu] = blind[v, u] + 1
                    anchor[vv, uu] = a
                out[vv, uu] = out[v, u]
                steps[vv, uu] = steps[v, u] + 1
                queue[tail] = vv * w + uu
                tail += 1
    return out


# ------------------------------------------------------------------------------------ stages
def _inner_bounds(
    container: ContainerModel, insert: SlotInsert | None, p: SegmentationParams
) -> tuple[F64, F64]:
    floor = container.floor_z + p.floor_margin
    if insert is not None:
        floor = container.floor_z + insert.height + p.insert_margin
    lo = np.array(
        [
            -container.inner_length / 2 + p.wall_margin,
            -container.inner_width / 2 + p.wall_margin,
            floor,
        ]
    )
    hi = np.array(
        [
            container.inner_length / 2 - p.wall_margin,
            container.inner_width / 2 - p.wall_margin,
            p.max_above_rim,
        ]
    )
    return lo, hi


def extract_content(
    frame: RGBDFrame,
    T_world_box: F64,
    container: ContainerModel,
    insert: SlotInsert | None = None,
    params: SegmentationParams | None = None,
) -> tuple[F32, B8, B8, float]:
    """Organized box-frame cloud (h, w, 3), content mask, finite-depth mask and the share of the
    box opening's pixels with finite depth."""
    p = params or SegmentationParams()
    T_box_cam = invert(T_world_box) @ frame.T_world_cam
    h, w = frame.depth.shape
    P = np.empty((h, w, 3), np.float32)
    content = np.empty((h, w), np.bool_)
    valid = np.empty((h, w), np.bool_)
    lo, hi = _inner_bounds(container, insert, p)
    opening = np.array([container.inner_length / 2, container.inner_width / 2])
    info = frame.info
    n_finite, n_open = _content_kernel(
        np.ascontiguousarray(frame.depth, dtype=np.float32),
        info.fx,
        info.fy,
        info.cx,
        info.cy,
        np.ascontiguousarray(T_box_cam[:3, :3]),
        np.ascontiguousarray(T_box_cam[:3, 3]),
        lo,
        hi,
        opening,
        P,
        content,
        valid,
    )
    frac = n_finite / n_open if n_open else 0.0
    return P, content, valid, float(frac)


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


@njit(cache=True)
def _counting_sort_kernel(flat: I32, n: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Flat indices of the pixels with a label 0 … n − 1, grouped by label in increasing index
    order, and the (n + 1,) start of each label's run."""
    starts = np.zeros(n + 1, np.int64)
    for i in range(len(flat)):
        if flat[i] >= 0:
            starts[flat[i] + 1] += 1
    for k in range(n):
        starts[k + 1] += starts[k]
    fill = starts[:-1].copy()
    order = np.empty(starts[n], np.int64)
    for i in range(len(flat)):
        k = flat[i]
        if k >= 0:
            order[fill[k]] = i
            fill[k] += 1
    return order, starts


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
    kind: PartKind,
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
    if kind is PartKind.SUPPORT:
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
    expected: PartKind,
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

    if expected is PartKind.UNKNOWN:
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
    pipes = expected is PartKind.PIPE  # only pipes are clustered on the smoothed points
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
        if expected is PartKind.PIPE:
            line = centre_line(sub, axes, c, p)
            cyls = tuple(
                Cylinder(e[0] @ R_wb.T + t_wb, e[1] @ R_wb.T + t_wb, PIPE.outer_radius)
                for e in fit_cylinders(line, p.cylinder_tol)
            )
        why = _classify(expected, ext, top_z, line, container, p.pipe_min_width, p.pipe_min_length)
        return PartSegment(
            expected if not why else PartKind.UNKNOWN,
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
    if expected is PartKind.PIPE:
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
    if expected is PartKind.PIPE and len(segs) > 1:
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
    if expected is PartKind.PIPE and segs:
        held = np.zeros(content.size, np.bool_)
        for idx in masks:
            held[idx] = True
        left = content & ~held.reshape(content.shape)
        extra = _claim_leftovers(P, left, [s.centre_line for s in segs], p)
        masks = [np.concatenate([a, b]) for a, b in zip(masks, extra, strict=True)]
    segs = [
        replace(sg, mask=_mask(idx, free, p.fill_px)) for sg, idx in zip(segs, masks, strict=True)
    ]
    parts = [s for s in segs if s.kind is not PartKind.UNKNOWN]
    unknown = [s for s in segs if s.kind is PartKind.UNKNOWN]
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


__all__ = [
    "ContainerContent",
    "Cylinder",
    "PartKind",
    "PartSegment",
    "SegmentationFailure",
    "SegmentationParams",
    "SegmentationResult",
    "extract_content",
    "segment_content",
]
