"""Grasp candidates and their ranking for segmented parts (paper §4.2, plus grasp quality).

All grasps approach straight down the container's −z (the paper's rule) with the parallel jaws
closing horizontally; a grasp is a TCP pose (z = approach, y = closing direction, x = y × z).

* Engine supports: the jaws close across the part's top section (one pad on the plate's back
  face, the other on the flange's front edge), which is the only section the fingers can reach
  from above (the flange overhangs the plate's front face). Candidates sit at several offsets
  along the plate; the centre one is blocked on ES2 by the boss behind the plate, which the
  finger-column check sees.
* Engine pipes: candidates every ``station_step`` along each hose's fitted centre line, across
  the local tangent, the TCP ``PIPE_GRASP_LIFT`` above the axis.

Each candidate's fingers are checked against a height map of the content (what the wrist camera
saw) and the container's inner walls, opening with the widest clearance that is free. The score
(in [0, 1], :class:`GraspTerms`) weighs the expected hold — closeness to the part's middle
(small torque; a hose grasped at its widest bend pivots and slips), low local curvature —
against clearance, exposure (a hose partly hidden under another is pinned) and height.
:func:`paper_grasp` is the paper's rule alone (centroid of the highest cylinder / cluster) for
comparison.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numba import njit
from numpy.typing import NDArray

from kittingbot.assets.containers import ContainerModel
from kittingbot.assets.parts.cad import PIPE
from kittingbot.perception.segmentation import (
    HeightMap,
    PartSegment,
    SegmentationFailure,
    SegmentationResult,
    SegmentKind,
    height_map,
)

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]

PAD_HALF_LENGTH = 0.012
"""m, half the pads' extent along the TCP x (``kmr_iiwa.xml``: pads 24 mm wide)."""
PAD_HALF_HEIGHT = 0.020
"""m, the pads span ±20 mm about the TCP along the approach."""
FINGER_THICKNESS = 0.014
"""m, pad (4 mm) plus finger plate (10 mm) outward from a pad's contact face."""
SUPPORT_GRASP_DEPTH = 0.012
"""m below a support's top surface of the TCP (the pads reach 32 mm down the top section)."""
PIPE_GRASP_LIFT = 0.012
"""m above the hose axis of the TCP: the pads reach 8 mm below the axis, across the diameter."""


@dataclass(frozen=True)
class GraspParams:
    """Candidate generation and ranking (lengths in m).

    ``support_offsets``: candidate positions along the plate from its middle.
    ``support_clearances``/``pipe_clearances``: clearance per side between pad and part while
    the open fingers descend, widest first. ``check_margin``: added per side when checking that
    the fingers fit. ``station_step``/``end_margin``: pipe candidates along the centre line and
    their distance from the visible ends. ``cell``: height-map cell size. ``height_tol``: content
    this far above a pad's lower edge blocks it; ``max_blocked_cells``: blocked cells tolerated
    per finger (flying pixels). ``wall_clearance``: fingers stay this far inside the inner walls.
    ``approach_distance``: pre-grasp above the grasp along −approach. ``lift_height``: lift
    after closing (world z). ``bend_scale``: distance from a hose's middle at which the balance
    term reaches 0 (the widest bends sit at ¼ and ¾ of the 380 mm, 95 mm from the middle).
    ``max_lean`` (rad): a support's top plane tilted more than this is not trusted (approach
    straight down). ``max_slope`` (rad): no pipe grasp where the hose axis slopes more.
    ``stroke``: full opening of the gripper the grasps are for (its robot's description).
    """

    stroke: float
    support_offsets: tuple[float, ...] = (0.0, -0.035, 0.035, -0.05, 0.05)
    support_clearances: tuple[float, ...] = (0.004, 0.003, 0.002)
    pipe_clearances: tuple[float, ...] = (0.010, 0.007, 0.005)
    check_margin: float = 0.0015
    station_step: float = 0.02
    end_margin: float = 0.03
    cell: float = 0.002
    height_tol: float = 0.003
    max_blocked_cells: int = 4
    wall_clearance: float = 0.003
    approach_distance: float = 0.10
    lift_height: float = 0.20
    bend_scale: float = 0.095
    max_lean: float = 0.15
    max_slope: float = 0.45


@dataclass(frozen=True)
class GraspTerms:
    """Score terms in [0, 1]: ``balance`` (close to the part's middle), ``straightness``
    (low local curvature and slope of the axis), ``clearance`` (free room per side relative to
    the widest), ``exposure`` (visible share of the part), ``height`` (rank of its top among
    the parts)."""

    balance: float
    straightness: float
    clearance: float
    exposure: float
    height: float


SUPPORT_WEIGHTS = GraspTerms(balance=0.5, straightness=0.0, clearance=0.3, exposure=0.0, height=0.2)
"""Score weights of support grasps."""
PIPE_WEIGHTS = GraspTerms(balance=0.45, straightness=0.2, clearance=0.1, exposure=0.15, height=0.1)
"""Score weights of pipe grasps."""


@dataclass(frozen=True)
class Grasp:
    """A top grasp. TCP poses (4, 4) in world: ``T_world_pregrasp`` (``approach_distance`` above
    along −approach), ``T_world_grasp``, ``T_world_lift`` (``lift_height`` straight up).
    ``width`` (m): expected distance between the pads at contact; ``opening`` (m): how far to
    open before descending (≤ stroke). ``score`` in [0, 1] (higher first); ``terms`` its parts.
    ``segment``: index into the segmentation's ``segments``; ``kind`` of that part; ``label``
    names the rule ("support", "pipe", "paper")."""

    T_world_pregrasp: F64
    T_world_grasp: F64
    T_world_lift: F64
    width: float
    opening: float
    score: float
    terms: GraspTerms
    segment: int
    kind: SegmentKind
    label: str


class NoGraspReason(StrEnum):
    """Why there is nothing to grasp."""

    INVALID_INPUT = "invalid_input"
    NO_VALID_DEPTH = "no_valid_depth"
    EMPTY_CONTAINER = "empty_container"
    ONLY_UNKNOWN = "only_unknown"
    NO_ROOM = "no_room"


@dataclass(frozen=True)
class GraspResult:
    """Ranked grasps, best first (retry with the next after a failure); empty with ``reason``
    and ``detail`` when there is nothing to grasp."""

    grasps: tuple[Grasp, ...]
    reason: NoGraspReason | None = None
    detail: str = ""

    @property
    def ok(self) -> bool:
        """At least one grasp."""
        return bool(self.grasps)


_FROM_SEGMENTATION = {
    SegmentationFailure.INVALID_INPUT: NoGraspReason.INVALID_INPUT,
    SegmentationFailure.NO_VALID_DEPTH: NoGraspReason.NO_VALID_DEPTH,
    SegmentationFailure.EMPTY_CONTAINER: NoGraspReason.EMPTY_CONTAINER,
    SegmentationFailure.ONLY_UNKNOWN: NoGraspReason.ONLY_UNKNOWN,
}


# ------------------------------------------------------------------------------ fingers
@njit(cache=True)
def _fingers_kernel(
    z: F32,
    x0: float,
    y0: float,
    cell: float,
    px: float,
    py: float,
    yx: float,
    yy: float,
    opening: float,
    pad_bottom: float,
    tol: float,
    lim_x: float,
    lim_y: float,
    max_blocked: int,
) -> bool:
    nx, ny = z.shape
    xx, xy = -yy, yx  # TCP x in the box's xy plane
    nu = int(2 * PAD_HALF_LENGTH / cell) + 1
    nv = int(FINGER_THICKNESS / cell) + 1
    for side in (1.0, -1.0):
        blocked = 0
        for a in range(nu):
            su = -PAD_HALF_LENGTH + a * cell
            for b in range(nv):
                off = side * (0.5 * opening + b * cell)
                qx = px + su * xx + off * yx
                qy = py + su * xy + off * yy
                if pad_bottom < 0.0 and (abs(qx) > lim_x or abs(qy) > lim_y):
                    return True
                i = int(np.floor((qx - x0) / cell))
                j = int(np.floor((qy - y0) / cell))
                if 0 <= i < nx and 0 <= j < ny and z[i, j] > pad_bottom + tol:
                    blocked += 1
        if blocked > max_blocked:
            return True
    return False


def fingers_blocked(
    hm: HeightMap,
    container: ContainerModel,
    p_box: F64,
    closing_box: F64,
    opening: float,
    pad_bottom_z: float,
    p: GraspParams,
) -> bool:
    """Whether the open fingers, descending vertically to a TCP at ``p_box`` (3,) with closing
    direction ``closing_box`` (3,, horizontal) and ``opening`` (m), hit content higher than
    ``pad_bottom_z`` + ``p.height_tol`` on more than ``p.max_blocked_cells`` samples (one per
    cell) of a finger, or — below the rim — leave the inner walls (box frame)."""
    y = np.asarray(closing_box, dtype=float)[:2]
    y = y / np.hypot(y[0], y[1])
    return bool(
        _fingers_kernel(
            hm.z,
            hm.x0,
            hm.y0,
            hm.cell,
            float(p_box[0]),
            float(p_box[1]),
            float(y[0]),
            float(y[1]),
            opening,
            pad_bottom_z,
            p.height_tol,
            container.inner_length / 2 - p.wall_clearance,
            container.inner_width / 2 - p.wall_clearance,
            p.max_blocked_cells,
        )
    )


# ------------------------------------------------------------------------------ poses
_DOWN = np.array([0.0, 0.0, -1.0])


def top_normal(points_box: F64, max_tilt: float, max_points: int = 500) -> F64:
    """Upward unit normal (3,) of the plane fitted to points (n, 3) of a flat top (box frame,
    least squares trimmed at 2.5 robust σ, on at most about ``max_points`` of them); straight
    up when it tilts more than ``max_tilt`` rad (not a flat top) or too few points remain."""
    up = np.array([0.0, 0.0, 1.0])
    if len(points_box) < 10:
        return up
    pts = points_box[:: max(1, len(points_box) // max_points)]
    q = pts
    for _ in range(3):  # trimmed refits: drop what lies off the plane (edge faces, outliers)
        c = q.mean(axis=0)
        d = q - c
        n = np.linalg.eigh(d.T @ d)[1][:, 0]  # direction of least spread
        r = np.abs((pts - c) @ n)
        q = pts[r <= 2.5 * 1.4826 * np.median(r) + 1e-6]
        if len(q) < 10:
            return up
    n = n if n[2] >= 0 else -n
    return n if np.arccos(min(float(n[2]), 1.0)) <= max_tilt else up


def _T_box_tcp(p_box: F64, closing_box: F64, approach_box: F64 = _DOWN) -> F64:
    """TCP pose in the box frame: z along ``approach_box`` (default straight down), y along
    ``closing_box`` made orthogonal to it, x = y × z (the sign of y chosen so that x points
    along +box x where possible)."""
    z = np.asarray(approach_box, dtype=float)
    z = z / np.sqrt(z @ z)
    y = np.asarray(closing_box, dtype=float)
    y = y - (y @ z) * z
    y = y / np.sqrt(y @ y)
    x = np.array([y[1] * z[2] - y[2] * z[1], y[2] * z[0] - y[0] * z[2], y[0] * z[1] - y[1] * z[0]])
    if x[0] < 0 or (x[0] == 0 and x[1] < 0):
        x, y = -x, -y
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, p_box
    return T


def _grasp(
    T_world_box: F64,
    T_box_tcp: F64,
    width: float,
    opening: float,
    terms: GraspTerms,
    weights: GraspTerms,
    segment: int,
    kind: SegmentKind,
    label: str,
    p: GraspParams,
) -> Grasp:
    T_grasp = T_world_box @ T_box_tcp
    T_pre = T_grasp.copy()
    T_pre[:3, 3] -= p.approach_distance * T_grasp[:3, 2]
    T_lift = T_grasp.copy()
    T_lift[2, 3] += p.lift_height
    score = (
        terms.balance * weights.balance
        + terms.straightness * weights.straightness
        + terms.clearance * weights.clearance
        + terms.exposure * weights.exposure
        + terms.height * weights.height
    )
    return Grasp(T_pre, T_grasp, T_lift, width, opening, float(score), terms, segment, kind, label)


def _free_clearance(
    hm: HeightMap,
    container: ContainerModel,
    p_box: F64,
    closing: F64,
    width: float,
    pad_bottom_z: float,
    clearances: tuple[float, ...],
    p: GraspParams,
) -> float | None:
    """The widest clearance whose fingers are free (None when none is)."""
    for c in clearances:
        opening = width + 2 * (c + p.check_margin)
        if opening > p.stroke:
            continue
        if not fingers_blocked(hm, container, p_box, closing, opening, pad_bottom_z, p):
            return c
    return None


def _height_terms(segments: tuple[PartSegment, ...]) -> list[float]:
    n = len(segments)
    return [1.0 - k / n for k in range(n)]  # segments come highest first


def support_candidates(seg: SegmentationResult, hm: HeightMap, p: GraspParams) -> list[Grasp]:
    """Top-section grasps of every support segment at ``p.support_offsets``."""
    out = []
    heights = _height_terms(seg.segments)
    for k, s in enumerate(seg.segments):
        c_box = s.points_box.mean(axis=0)
        R_box_world = seg.T_world_box[:3, :3].T
        axes = R_box_world @ s.axes_world
        along, across = axes[:, 0], axes[:, 1]
        top = s.points_box[s.points_box[:, 2] > s.top_z_box - 0.010]
        if len(top) < 20:
            continue
        # the top section's plane gives the part's lean: approach along its −normal
        n = top_normal(top, p.max_lean)
        across = across - (across @ n) * n
        across /= np.linalg.norm(across)
        along = np.cross(across, n)
        la = (top - c_box) @ along
        lc = (top - c_box) @ across
        a_lo, a_hi = np.percentile(la, [1, 99])
        c_lo, c_hi = np.percentile(lc, [2, 98])
        width = float(c_hi - c_lo)
        mid = c_box + 0.5 * (a_lo + a_hi) * along + 0.5 * (c_lo + c_hi) * across
        mid = mid + (s.top_z_box - mid[2]) / n[2] * n  # onto the top surface
        half = 0.5 * float(a_hi - a_lo)
        tcp0 = mid - SUPPORT_GRASP_DEPTH * n
        for off in p.support_offsets:
            if abs(off) > half - PAD_HALF_LENGTH:
                continue
            p_box = tcp0 + off * along
            clear = _free_clearance(
                hm,
                seg.container,
                p_box,
                across,
                width,
                p_box[2] - PAD_HALF_HEIGHT,
                p.support_clearances,
                p,
            )
            if clear is None:
                continue
            terms = GraspTerms(
                balance=1.0 - abs(off) / half,
                straightness=1.0,
                clearance=clear / max(p.support_clearances),
                exposure=1.0,
                height=heights[k],
            )
            opening = width + 2 * clear
            out.append(
                _grasp(
                    seg.T_world_box,
                    _T_box_tcp(p_box, across, -n),
                    width,
                    opening,
                    terms,
                    SUPPORT_WEIGHTS,
                    k,
                    SegmentKind.SUPPORT,
                    "support",
                    p,
                )
            )
    return out


def pipe_candidates(seg: SegmentationResult, hm: HeightMap, p: GraspParams) -> list[Grasp]:
    """Grasps across every pipe segment's centre line, every ``p.station_step``."""
    out = []
    heights = _height_terms(seg.segments)
    width = PIPE.outer_diameter
    k_max = np.pi * PIPE.bend_angle / PIPE.length  # peak curvature of the S (κ ∝ sin 2πs/L)
    for k, s in enumerate(seg.segments):
        line = s.centre_line
        if line is None or line.points_box.shape[0] < 2:
            continue
        L = line.length
        exposure = min(L / PIPE.length, 1.0)
        s_mid = L / 2
        st = np.arange(p.end_margin, L - p.end_margin + 1e-9, p.station_step)
        if st.size == 0:
            st = np.array([s_mid])
        i = np.clip(np.searchsorted(line.s, st) - 1, 0, len(line.s) - 2)
        t = (st - line.s[i]) / np.maximum(line.s[i + 1] - line.s[i], 1e-9)
        q = line.points_box
        axis_pts = (1 - t)[:, None] * q[i] + t[:, None] * q[i + 1]
        tangent = q[i + 1] - q[i]
        horiz = np.hypot(tangent[:, 0], tangent[:, 1])
        kappa = (1 - t) * line.curvature[i] + t * line.curvature[i + 1]
        slope = np.arctan2(np.abs(tangent[:, 2]), horiz)
        balance = np.maximum(0.0, 1.0 - np.abs(st - s_mid) / p.bend_scale) * exposure
        straight = np.maximum(0.0, 1.0 - kappa / k_max) * np.cos(slope) ** 2
        for n in np.flatnonzero((horiz > 1e-9) & (slope <= p.max_slope)):
            closing = np.array([-tangent[n, 1], tangent[n, 0], 0.0])
            p_box = axis_pts[n] + np.array([0.0, 0.0, PIPE_GRASP_LIFT])
            clear = _free_clearance(
                hm,
                seg.container,
                p_box,
                closing,
                width,
                p_box[2] - PAD_HALF_HEIGHT,
                p.pipe_clearances,
                p,
            )
            if clear is None:
                continue
            terms = GraspTerms(
                balance=float(balance[n]),
                straightness=float(straight[n]),
                clearance=clear / max(p.pipe_clearances),
                exposure=exposure,
                height=heights[k],
            )
            out.append(
                _grasp(
                    seg.T_world_box,
                    _T_box_tcp(p_box, closing),
                    width,
                    width + 2 * clear,
                    terms,
                    PIPE_WEIGHTS,
                    k,
                    SegmentKind.PIPE,
                    "pipe",
                    p,
                )
            )
    return out


def _nothing(seg: SegmentationResult) -> GraspResult | None:
    if seg.failure is not None:
        return GraspResult((), _FROM_SEGMENTATION[seg.failure], seg.detail)
    if seg.content is None:
        return GraspResult((), NoGraspReason.INVALID_INPUT, "segmentation has no content cloud")
    return None


def plan_grasps(seg: SegmentationResult, p: GraspParams) -> GraspResult:
    """Ranked grasps (best first) for the parts of a segmentation, or why there are none."""
    nothing = _nothing(seg)
    if nothing is not None:
        return nothing
    assert seg.content is not None
    hm = height_map(seg.content.points_box, seg.content.content, seg.container, p.cell)
    if seg.expected is SegmentKind.SUPPORT:
        cands = support_candidates(seg, hm, p)
    else:
        cands = pipe_candidates(seg, hm, p)
    if not cands:
        return GraspResult(
            (), NoGraspReason.NO_ROOM, f"no finger room beside any of {len(seg.segments)} parts"
        )
    cands.sort(key=lambda g: -g.score)
    return GraspResult(tuple(cands))


def paper_grasp(seg: SegmentationResult, p: GraspParams) -> GraspResult:
    """The paper's rule alone (no ranking, no clearance check): pipes at the centroid of the
    highest fitted cylinder, across its axis; supports at the highest cluster's top-section
    centre, across its minor principal axis. Fingers open ``max(pipe_clearances)`` /
    ``max(support_clearances)`` per side."""
    nothing = _nothing(seg)
    if nothing is not None:
        return nothing
    R_box_world = seg.T_world_box[:3, :3].T
    t_box_world = -R_box_world @ seg.T_world_box[:3, 3]
    zero = GraspTerms(0.0, 0.0, 0.0, 0.0, 0.0)
    if seg.expected is SegmentKind.PIPE:
        best: tuple[float, int, F64, F64] | None = None
        for k, s in enumerate(seg.segments):
            for cyl in s.cylinders:
                c = R_box_world @ cyl.centroid_world + t_box_world
                if best is None or c[2] > best[0]:
                    best = (float(c[2]), k, c, R_box_world @ (cyl.p1_world - cyl.p0_world))
        if best is None:
            return GraspResult((), NoGraspReason.NO_ROOM, "no cylinder fitted")
        _, k, c, axis = best
        closing = np.array([-axis[1], axis[0], 0.0])
        if np.linalg.norm(closing) < 1e-9:
            return GraspResult((), NoGraspReason.NO_ROOM, "highest cylinder stands vertical")
        p_box = c + np.array([0.0, 0.0, PIPE_GRASP_LIFT])
        w = PIPE.outer_diameter
        g = _grasp(
            seg.T_world_box,
            _T_box_tcp(p_box, closing),
            w,
            w + 2 * max(p.pipe_clearances),
            zero,
            zero,
            k,
            SegmentKind.PIPE,
            "paper",
            p,
        )
        return GraspResult((g,))
    s = seg.segments[0]
    axes = R_box_world @ s.axes_world
    c = s.points_box.mean(axis=0)
    c[2] = s.top_z_box - SUPPORT_GRASP_DEPTH
    w = float(s.extent[1])
    g = _grasp(
        seg.T_world_box,
        _T_box_tcp(c, axes[:, 1]),
        w,
        w + 2 * max(p.support_clearances),
        zero,
        zero,
        0,
        SegmentKind.SUPPORT,
        "paper",
        p,
    )
    return GraspResult((g,))


__all__ = [
    "PIPE_GRASP_LIFT",
    "PIPE_WEIGHTS",
    "SUPPORT_GRASP_DEPTH",
    "SUPPORT_WEIGHTS",
    "Grasp",
    "GraspParams",
    "GraspResult",
    "GraspTerms",
    "NoGraspReason",
    "fingers_blocked",
    "paper_grasp",
    "pipe_candidates",
    "plan_grasps",
    "support_candidates",
]
