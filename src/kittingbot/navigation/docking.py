"""Precise docking at a picking pose: point-to-feature scan matching against the known geometry
at the scanners' height (wall and table edges as line segments, table legs as circles: an exact
model instead of grid cells), and a slow, acceleration-limited proportional approach that stops
within ``tol_xy`` / ``tol_yaw``.

Use: the global planner brings the base to :func:`staging_pose` (free, ``backoff`` m before the
picking pose); :class:`DockingController` then drives the last centimetres, each cycle refining
the localizer's pose by :func:`match_segments` of the current scan.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from kittingbot.core.transforms import se2_compose, wrap_angle
from kittingbot.navigation.local_planner import footprint_clearance, free_distance, stopping_speed
from kittingbot.navigation.localization import ScanMatch
from kittingbot.navigation.records import (
    BaseCommand,
    CommandMode,
    Footprint,
    LocalizationEstimate,
    MotionLimits,
)

F64 = NDArray[np.float64]


def segments_from_boxes(centers_xy: F64, sizes_xy: F64, yaws: F64) -> F64:
    """Edges (4m, 2, 2) in m of m rectangles (world frame): centres (m, 2), full sizes (m, 2)
    along their own x and y, yaws (m,) in rad."""
    c = np.atleast_2d(np.asarray(centers_xy, dtype=np.float64))
    sz = np.atleast_2d(np.asarray(sizes_xy, dtype=np.float64))
    yaw = np.atleast_1d(np.asarray(yaws, dtype=np.float64))
    corners = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=np.float64) * 0.5
    out = []
    for k in range(len(c)):
        cs, sn = np.cos(yaw[k]), np.sin(yaw[k])
        R = np.array([[cs, -sn], [sn, cs]])
        q = c[k] + (corners * sz[k]) @ R.T
        out.append(np.stack([q, np.roll(q, -1, axis=0)], axis=1))
    return np.concatenate(out) if out else np.zeros((0, 2, 2))


def raycast_segments(origin_xy: F64, angles_world: F64, segments: F64, range_max: float) -> F64:
    """Ranges (n,) in m from ``origin_xy`` (2,) along world beam angles (n,) to the nearest of the
    segments (m, 2, 2); NaN without a hit within ``range_max``."""
    o = np.asarray(origin_xy, dtype=np.float64)
    d = np.stack([np.cos(angles_world), np.sin(angles_world)], axis=1)[:, None, :]  # (n, 1, 2)
    a = segments[None, :, 0, :]
    e = segments[None, :, 1, :] - a  # (1, m, 2)
    ao = a - o
    den = d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ao[..., 0] * e[..., 1] - ao[..., 1] * e[..., 0]) / den
        s = (ao[..., 0] * d[..., 1] - ao[..., 1] * d[..., 0]) / den
    ok = (np.abs(den) > 1e-12) & (s >= 0) & (s <= 1) & (t > 0) & (t <= range_max)
    r = np.where(ok, t, np.inf).min(axis=1)
    r[~np.isfinite(r)] = np.nan
    return r


def _nearest_feature(q: F64, segments: F64, circles: F64) -> tuple[F64, F64]:
    """For points (n, 2): the signed residual (n,) to the nearest feature and its normal (n, 2).

    Segments give the distance to their closest point (normal from that point to q); circles
    (x, y, r) give |q − c| − r (normal from the centre).
    """
    n = len(q)
    best = np.full(n, np.inf)
    res = np.full(n, np.inf)
    nrm = np.zeros((n, 2))
    if len(segments):
        a = segments[None, :, 0, :]
        e = segments[None, :, 1, :] - a
        ll = np.maximum((e**2).sum(-1), 1e-18)
        t = np.clip(((q[:, None, :] - a) * e).sum(-1) / ll, 0.0, 1.0)
        c = a + t[..., None] * e  # (n, m, 2)
        d2 = ((q[:, None, :] - c) ** 2).sum(-1)
        k = np.argmin(d2, axis=1)
        idx = np.arange(n)
        d = np.sqrt(d2[idx, k])
        best, res = d.copy(), d
        nrm = (q - c[idx, k]) / np.maximum(d, 1e-12)[:, None]
    if len(circles):
        diff = q[:, None, :] - circles[None, :, :2]  # (n, k, 2)
        rho = np.sqrt((diff**2).sum(-1))
        r = rho - circles[None, :, 2]
        k = np.argmin(np.abs(r), axis=1)
        idx = np.arange(n)
        rk = r[idx, k]
        closer = np.abs(rk) < best
        res = np.where(closer, rk, res)
        nk = diff[idx, k] / np.maximum(rho[idx, k], 1e-12)[:, None]
        nrm = np.where(closer[:, None], nk, nrm)
    return res, nrm


def match_segments(
    points_base: F64,
    segments_world: F64,
    pose_init: F64,
    max_dist: float = 0.08,
    huber: float = 0.01,
    iterations: int = 20,
    max_points: int = 500,
    circles_world: F64 | None = None,
) -> ScanMatch:
    """Point-to-feature ICP: the base pose (3,) that puts ``points_base`` (n, 2) on the line
    segments (m, 2, 2) and circles (k, 3) = (x, y, radius) (e.g. table legs), world frame.

    Points farther than ``max_dist`` m from every feature (people, unmodelled objects) are
    ignored; at most ``max_points`` evenly spread points are used. The covariance is σ²·H⁻¹ of
    the final Gauss–Newton system.
    """
    pts = np.asarray(points_base, dtype=np.float64).reshape(-1, 2)
    if len(pts) > max_points:
        pts = pts[np.linspace(0, len(pts) - 1, max_points).round().astype(np.int64)]
    segs = np.asarray(segments_world, dtype=np.float64).reshape(-1, 2, 2)
    circ = np.zeros((0, 3)) if circles_world is None else np.asarray(circles_world).reshape(-1, 3)
    pose = np.asarray(pose_init, dtype=np.float64).copy()
    H = np.eye(3)
    cost, n_in = 0.0, 0
    for it in range(iterations + 1):
        c, s = np.cos(pose[2]), np.sin(pose[2])
        rp = pts @ np.array([[c, s], [-s, c]])
        res, nrm = _nearest_feature(rp + pose[:2], segs, circ)
        inl = np.abs(res) < max_dist
        n_in = int(inl.sum())
        if n_in < 3:
            break
        r, nv = res[inl], nrm[inl]
        J = np.column_stack([nv[:, 0], nv[:, 1], -nv[:, 0] * rp[inl, 1] + nv[:, 1] * rp[inl, 0]])
        w = np.where(np.abs(r) <= huber, 1.0, huber / np.maximum(np.abs(r), 1e-12))
        H = (J * w[:, None]).T @ J
        g = (J * w[:, None]).T @ r
        cost = float((w * r * r).sum())
        if it == iterations:
            break
        step = -np.linalg.solve(H + 1e-9 * np.trace(H) * np.eye(3), g)
        pose = pose + step
        pose[2] = float(wrap_angle(pose[2]))
        if np.abs(step[:2]).max() < 1e-6 and abs(step[2]) < 1e-6:
            break
    if n_in < 3:
        return ScanMatch(pose, np.diag([1e2, 1e2, 1e1]), 0.0, n_in)
    var = max(cost / max(n_in - 3, 1), 1e-8)
    cov = var * np.linalg.inv(H + 1e-12 * np.eye(3))
    return ScanMatch(pose, 0.5 * (cov + cov.T), float(n_in / max(len(pts), 1)), n_in)


def corner_circles(centers_xy: F64, sizes_xy: F64, yaws: F64, inset: float, radius: float) -> F64:
    """Circles (4m, 3) = (x, y, r) at the corners of m rectangles, ``inset`` m inside each corner
    along both axes (e.g. the legs of tables, centred under the top's corners)."""
    out = []
    for c, sz, yaw in zip(
        np.atleast_2d(centers_xy), np.atleast_2d(sizes_xy), np.atleast_1d(yaws), strict=True
    ):
        cs, sn = np.cos(yaw), np.sin(yaw)
        for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            lx, ly = sx * (0.5 * sz[0] - inset), sy * (0.5 * sz[1] - inset)
            out.append([c[0] + cs * lx - sn * ly, c[1] + sn * lx + cs * ly, radius])
    return np.array(out).reshape(-1, 3)


def raycast_circles(origin_xy: F64, angles_world: F64, circles: F64, range_max: float) -> F64:
    """Ranges (n,) in m from ``origin_xy`` (2,) along world beam angles (n,) to the nearest of
    the circles (k, 3); NaN without a hit within ``range_max``."""
    o = np.asarray(origin_xy, dtype=np.float64)
    d = np.stack([np.cos(angles_world), np.sin(angles_world)], axis=1)[:, None, :]  # (n, 1, 2)
    oc = o - circles[None, :, :2]  # (1, k, 2)
    b = (d * oc).sum(-1)
    disc = b**2 - ((oc**2).sum(-1) - circles[None, :, 2] ** 2)
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(disc)
    ok = (disc >= 0) & (t > 0) & (t <= range_max)
    r = np.where(ok, t, np.inf).min(axis=1) if circles.size else np.full(len(angles_world), np.inf)
    r[~np.isfinite(r)] = np.nan
    return r


def pose_at_edge(
    edge_world: F64,
    gap: float,
    along: float = 0.0,
    facing: str = "left",
    *,
    footprint: Footprint,
) -> tuple[F64, tuple[float, float]]:
    """Base pose (3,) ``gap`` m outside an obstacle edge (2, 2) (world, m) and the approach
    direction (base frame) that moves into it.

    The base stands on the right of the edge walked from its first to its second point (the
    outside of the counter-clockwise edges of :func:`segments_from_boxes`), ``along`` m from the
    edge's midpoint towards its second point, with its ``facing`` side ("left" or "front")
    parallel to the edge.
    """
    fp = footprint
    a, b = np.asarray(edge_world, dtype=np.float64)
    t = (b - a) / np.linalg.norm(b - a)
    n = np.array([t[1], -t[0]])  # outward normal: right of a → b
    mid = 0.5 * (a + b) + along * t
    if facing == "left":
        x_axis = np.array([-n[1], n[0]])  # base y = −n points at the edge
        centre = mid + n * (gap + 0.5 * fp.width)
        approach = (0.0, 1.0)
    elif facing == "front":
        x_axis = -n
        centre = mid + n * (gap + 0.5 * fp.length)
        approach = (1.0, 0.0)
    else:
        raise ValueError(f"facing must be 'left' or 'front', got {facing!r}")
    return np.array([centre[0], centre[1], float(np.arctan2(x_axis[1], x_axis[0]))]), approach


def staging_pose(
    goal: F64, approach_base: tuple[float, float] = (1.0, 0.0), backoff: float = 0.3
) -> F64:
    """Pose (3,) ``backoff`` m before ``goal`` against the unit approach direction given in the
    goal's base frame (e.g. (0, 1): the base moves left into the picking pose)."""
    a = np.asarray(approach_base, dtype=np.float64)
    a = a / np.linalg.norm(a)
    return se2_compose(
        np.asarray(goal, dtype=np.float64), np.array([-backoff * a[0], -backoff * a[1], 0.0])
    )


@dataclass(frozen=True)
class DockingParams:
    """Docking tuning (m, s, rad): speed caps, gains (1/s), arrival tolerances, matcher gate, the
    gap kept from scan points by the unpadded footprint, reaction time, and the largest
    correction of the prior that the segment match may make."""

    v_max: float = 0.35
    w_max: float = 0.4
    k_xy: float = 6.0
    k_yaw: float = 3.0
    tol_xy: float = 0.003
    tol_yaw: float = float(np.deg2rad(0.15))
    max_match_dist: float = 0.08
    min_inliers: int = 30
    safety_margin: float = 0.005
    latency: float = 0.1
    max_correction: float = 0.15


@dataclass(frozen=True)
class DockingStep:
    """One docking cycle: the command, and the pose estimate (map frame) used for it."""

    command: BaseCommand
    estimate: LocalizationEstimate


class DockingController:
    """Drives the base to a picking pose with scan matching against line segments (m, 2, 2) and
    circles (k, 3) = (x, y, r) in the world frame (table edges or legs, walls)."""

    def __init__(
        self,
        segments_world: F64,
        circles_world: F64 | None = None,
        *,
        footprint: Footprint,
        limits: MotionLimits,
        params: DockingParams | None = None,
    ) -> None:
        seg = np.asarray(segments_world, dtype=np.float64).reshape(-1, 2, 2)
        circ = np.zeros((0, 3)) if circles_world is None else np.asarray(circles_world)
        if len(seg) + len(circ) == 0:
            raise ValueError("docking needs at least one segment or circle to match against")
        self.segments = seg
        self.circles = circ.reshape(-1, 3).astype(np.float64)
        self.footprint = footprint
        self.limits = limits
        self.params = params or DockingParams()

    def refine(
        self, pose_prior: LocalizationEstimate, points_base: F64, stamp: float
    ) -> LocalizationEstimate:
        """The prior refined by segment matching, or the prior if the match is not trusted."""
        p = self.params
        m = match_segments(
            points_base,
            self.segments,
            pose_prior.pose,
            p.max_match_dist,
            circles_world=self.circles,
        )
        jump = float(np.hypot(*(m.pose[:2] - pose_prior.pose[:2])))
        if m.n_inliers < p.min_inliers or jump > p.max_correction:
            return pose_prior
        return LocalizationEstimate(m.pose, m.covariance, m.score, m.n_inliers, stamp)

    def step(
        self,
        pose_prior: LocalizationEstimate,
        twist_base: F64,
        points_base: F64,
        goal: F64,
        stamp: float,
        dt: float,
        keepout_base: F64 | None = None,
    ) -> DockingStep:
        """Command towards ``goal`` (3,) for the next ``dt`` s; ARRIVED once within tolerance.

        ``keepout_base`` (k, 2): extra points (base frame, m) to keep clear of that are not
        measured (e.g. outlines of unseen keep-out zones); they are not matched."""
        p, lim = self.params, self.limits
        est = self.refine(pose_prior, points_base, stamp)
        if keepout_base is not None and len(keepout_base):
            points_base = np.vstack([np.asarray(points_base).reshape(-1, 2), keepout_base])
        pose = est.pose
        c, s = np.cos(pose[2]), np.sin(pose[2])
        e_world = np.asarray(goal[:2], dtype=np.float64) - pose[:2]
        e = np.array([c * e_world[0] + s * e_world[1], -s * e_world[0] + c * e_world[1]])
        e_yaw = float(wrap_angle(goal[2] - pose[2]))
        d = float(np.hypot(*e))
        cur = np.asarray(twist_base, dtype=np.float64)
        hx, hy = 0.5 * self.footprint.length, 0.5 * self.footprint.width
        box = (hx + p.safety_margin, hy + p.safety_margin)
        if d < p.tol_xy and abs(e_yaw) < p.tol_yaw:
            return DockingStep(BaseCommand(np.zeros(3), CommandMode.ARRIVED, stamp), est)
        # braking profile of the discrete loop: this command holds for dt before the next one
        v = min(p.v_max, p.k_xy * d, stopping_speed(d, 0.8 * lim.a_max, dt))
        mode = CommandMode.SLOW
        u = e / d if d > 1e-12 else np.zeros(2)
        if v > 0:
            v_ok = stopping_speed(free_distance(points_base, u, box), lim.a_max, p.latency)
            if v_ok < v:
                v = v_ok
                mode = CommandMode.YIELD if v < 1e-3 else CommandMode.SLOW
        w = float(np.clip(p.k_yaw * e_yaw, -p.w_max, p.w_max))
        w = float(np.sign(w) * min(abs(w), np.sqrt(2.0 * lim.alpha_max * abs(e_yaw))))
        pts = np.asarray(points_base, dtype=np.float64).reshape(-1, 2)
        if w != 0.0 and len(pts):
            # the turn (until it could stop) must not swing a corner into a point
            ang = w * (p.latency + abs(w) / lim.alpha_max)
            c2, s2 = np.cos(ang), np.sin(ang)
            now = footprint_clearance(pts, (hx, hy))
            after = footprint_clearance(pts @ np.array([[c2, -s2], [s2, c2]]), (hx, hy))
            if after < p.safety_margin and after < now:
                w = 0.0
                mode = CommandMode.YIELD if v < 1e-3 else mode
        cmd = np.array([v * u[0], v * u[1], w])
        dv = cmd[:2] - cur[:2]
        ndv = float(np.hypot(*dv))
        if ndv > lim.a_max * dt:
            dv *= lim.a_max * dt / ndv
        dw = float(np.clip(cmd[2] - cur[2], -lim.alpha_max * dt, lim.alpha_max * dt))
        out = np.array([cur[0] + dv[0], cur[1] + dv[1], cur[2] + dw])
        return DockingStep(BaseCommand(out, mode, stamp), est)
