"""Local control of the holonomic base: follow a path at the speed and acceleration limits and
never touch what the laser scanners see.

Every cycle: project the pose on the path, aim at a carrot ``lookahead`` m further, set the speed
from the deceleration profile of the discrete loop to the goal and so that the drive does not
arrive before the turn, turn towards the path's yaw ``yaw_lead`` m ahead (a turn longer than the
drive starts at once) within the braking profile of the rotation still to go, and cap the speed
by the stopping distance along the motion direction: the padded footprint (plus
``safety_margin``) swept along that direction must stop, after ``latency`` s at the current
speed and braking at ``a_max``, before any scan point. When the path ahead (within ``horizon``
s) or the way to the carrot is blocked by what the scanners see, directions up to ±90° around it
are scored by the progress of moving along them for half the horizon (or until they must stop)
and then straight on; the side of a detour is kept for ``commit_time`` s while it helps. If none
moves on, the base stops and yields, and after ``patience`` s reports BLOCKED so that the caller
replans.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from kittingbot.core.transforms import wrap_angle
from kittingbot.navigation.records import (
    BaseCommand,
    CommandMode,
    Footprint,
    MotionLimits,
    Path2D,
)

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class LocalPlannerParams:
    """Tuning of the path follower (m, s, rad).

    lookahead: carrot distance. goal_tolerance_xy/yaw: arrival. k_xy, k_yaw: proportional gains
    (1/s) near the goal and for the yaw. safety_margin: gap kept from any scan point. latency:
    reaction time budget (sensing, compute, one control period). decel_fraction: share of a_max
    planned for the approach to the goal. patience: stopped time before BLOCKED. max_deviation:
    how far avoidance may leave the path. avoid_angles: candidate direction offsets. horizon:
    look-ahead time for avoidance scoring. min_speed: an obstacle-capped speed below this stops
    the base instead of creeping. commit_time: how long the side of a detour is kept. yaw_lead:
    how far ahead along the path the yaw is taken from; the speed is reduced only while the yaw
    lags behind the path's yaw here by more than ``yaw_slowdown`` (falling to 0 at 3× that).
    """

    lookahead: float = 0.4
    goal_tolerance_xy: float = 0.01
    goal_tolerance_yaw: float = float(np.deg2rad(0.5))
    k_xy: float = 3.0
    k_yaw: float = 4.0
    safety_margin: float = 0.05
    latency: float = 0.1
    decel_fraction: float = 0.8
    patience: float = 3.0
    max_deviation: float = 1.0
    avoid_angles: tuple[float, ...] = tuple(np.deg2rad([15, 30, 45, 60, 75, 90]).tolist())
    horizon: float = 1.5
    min_speed: float = 0.02
    commit_time: float = 2.0
    yaw_lead: float = 0.6
    yaw_slowdown: float = float(np.deg2rad(15.0))


def free_distance(
    points_base: F64, direction_base: F64, half_extents: tuple[float, float]
) -> float:
    """How far (m) the rectangle ``[-hx, hx] × [-hy, hy]`` (base frame) can translate along the
    unit ``direction_base`` (2,) before it touches one of ``points_base`` (n, 2); inf if no point
    is in the way. A point already inside gives 0 if the motion heads towards it (q·u > 0) and is
    ignored otherwise, so that the base can always back away."""
    pts = np.asarray(points_base, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return float("inf")
    hx, hy = half_extents
    ux, uy = float(direction_base[0]), float(direction_base[1])
    # a point q hits the moving rectangle when q − u·t enters it: slab test on the ray q − u·t
    t_lo = np.zeros(len(pts))
    t_hi = np.full(len(pts), np.inf)
    for q, d, e in ((pts[:, 0], -ux, hx), (pts[:, 1], -uy, hy)):
        if abs(d) < 1e-12:
            outside = np.abs(q) > e
            t_hi = np.where(outside, -np.inf, t_hi)
        else:
            t1, t2 = (-e - q) / d, (e - q) / d
            t_lo = np.maximum(t_lo, np.minimum(t1, t2))
            t_hi = np.minimum(t_hi, np.maximum(t1, t2))
    hit = t_lo <= t_hi
    # a point already inside (within the margin) blocks only a motion towards it
    inside = (np.abs(pts[:, 0]) <= hx) & (np.abs(pts[:, 1]) <= hy)
    hit &= ~inside | (pts[:, 0] * ux + pts[:, 1] * uy > 0.0)
    return float(t_lo[hit].min()) if hit.any() else float("inf")


def footprint_clearance(points_base: F64, half_extents: tuple[float, float]) -> float:
    """Smallest distance (m) from the rectangle to the points (n, 2) (0 inside, inf if none)."""
    pts = np.asarray(points_base, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return float("inf")
    dx = np.maximum(np.abs(pts[:, 0]) - half_extents[0], 0.0)
    dy = np.maximum(np.abs(pts[:, 1]) - half_extents[1], 0.0)
    return float(np.hypot(dx, dy).min())


def stopping_speed(distance: float, a_max: float, latency: float) -> float:
    """Largest speed (m/s) from which the base, after ``latency`` s, brakes at ``a_max`` within
    ``distance`` m: v·T + v²/(2a) = d."""
    if distance <= 0:
        return 0.0
    if not np.isfinite(distance):
        return float("inf")
    return float(a_max * (-latency + np.sqrt(latency**2 + 2.0 * distance / a_max)))


def _rot(a: float) -> F64:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s], [s, c]])


class LocalPlanner:
    """Path follower with obstacle-aware speed for the holonomic base.

    Call :meth:`set_path`, then :meth:`step` every control period with the estimated pose, the
    current base twist and the scan points in the base frame.
    """

    def __init__(
        self,
        footprint: Footprint,
        limits: MotionLimits,
        params: LocalPlannerParams | None = None,
    ) -> None:
        self.footprint = footprint
        self.limits = limits
        self.params = params or LocalPlannerParams()
        self._poses = np.zeros((0, 3))
        self._s = np.zeros(0)
        self._idx = 0
        self._stopped_since: float | None = None
        self._stopped_at: F64 | None = None
        self._avoid_side = 0.0
        self._avoid_until = -np.inf
        self._rot = np.zeros(0)

    def set_path(self, path: Path2D) -> None:
        """Follow ``path`` from its start (resampled every 2 cm)."""
        dense = path.resampled(0.02).poses
        self._poses = dense
        seg = np.linalg.norm(np.diff(dense[:, :2], axis=0), axis=1)
        self._s = np.concatenate([[0.0], np.cumsum(seg)])
        # signed rotation (rad) from each vertex to the end, along the path's own yaws
        turns = np.asarray(wrap_angle(np.diff(dense[:, 2])), dtype=np.float64)
        self._rot = np.concatenate([np.cumsum(turns[::-1])[::-1], [0.0]])
        self._idx = 0
        self._stopped_since = self._stopped_at = None

    def reset_patience(self) -> None:
        """Restart the stopped-time count (e.g. after a replanning attempt that found nothing)."""
        self._stopped_since = self._stopped_at = None

    @property
    def goal(self) -> F64:
        """The final pose (3,) of the current path."""
        return self._poses[-1].copy()

    def _project(self, xy: F64) -> int:
        s = self._s
        hi = int(np.searchsorted(s, s[self._idx] + 2.0, side="right"))
        lo = max(self._idx - 5, 0)
        d = np.linalg.norm(self._poses[lo:hi, :2] - xy, axis=1)
        i = lo + int(np.argmin(d))
        # in-place turns share a position: stay on the last of them only once reached
        self._idx = max(self._idx, i)
        return self._idx

    def _path_deviation(self, xy: F64) -> float:
        return float(np.linalg.norm(self._poses[:, :2] - xy, axis=1).min())

    def step(
        self, pose_world_base: F64, twist_base: F64, points_base: F64, stamp: float, dt: float
    ) -> BaseCommand:
        """Velocity command for the next ``dt`` s.

        pose_world_base (3,): estimated pose. twist_base (3,): current (vx, vy, wz) in the base
        frame. points_base (n, 2): scan points in the base frame (m).
        """
        if len(self._poses) == 0:
            raise ValueError("no path: call set_path first")
        pose = np.asarray(pose_world_base, dtype=np.float64)
        cur = np.asarray(twist_base, dtype=np.float64)
        pts = np.asarray(points_base, dtype=np.float64).reshape(-1, 2)
        p, lim = self.params, self.limits
        hx, hy = self.footprint.half_extents
        box = (hx + p.safety_margin, hy + p.safety_margin)
        clearance = footprint_clearance(pts, self.footprint.half_extents)
        goal = self._poses[-1]
        to_goal = goal[:2] - pose[:2]
        d_goal = float(np.hypot(*to_goal))
        e_goal_yaw = float(wrap_angle(goal[2] - pose[2]))
        if d_goal < p.goal_tolerance_xy and abs(e_goal_yaw) < p.goal_tolerance_yaw:
            self._stopped_since = self._stopped_at = None
            stop = self._limit_accel(np.zeros(3), cur, dt)  # brakes within one period
            return BaseCommand(stop, CommandMode.ARRIVED, stamp, clearance)

        i = self._project(pose[:2])
        remaining = float(self._s[-1] - self._s[i]) + float(
            np.hypot(*(self._poses[i, :2] - pose[:2]))
        )
        j = int(np.searchsorted(self._s, self._s[i] + p.lookahead, side="left"))
        j = min(j, len(self._poses) - 1)
        carrot = goal[:2] if remaining <= p.lookahead else self._poses[j, :2]
        to_carrot = carrot - pose[:2]
        # yaw: the path's yaw a little ahead (in-place turns of the path are taken there)
        last = len(self._poses) - 1
        k = min(int(np.searchsorted(self._s, self._s[i] + 0.1, side="right")), last)
        k_lead = min(int(np.searchsorted(self._s, self._s[i] + p.yaw_lead, side="right")), last)
        near_end = remaining <= p.lookahead
        # the yaw here on the path and the one it is led towards (the same near the end)
        e_here = float(wrap_angle((goal[2] if near_end else self._poses[k, 2]) - pose[2]))
        e_yaw = e_here if near_end else e_here + float(self._rot[k] - self._rot[k_lead])
        # a yaw outside the range from the path's yaw here to the one ahead slows down
        lag = min(abs(e_here), abs(e_yaw)) if e_here * e_yaw > 0.0 else 0.0

        a_dec = p.decel_fraction * lim.a_max
        v_des = min(
            lim.v_max,
            stopping_speed(remaining, a_dec, dt),  # this command holds for dt
            p.k_xy * d_goal if near_end else lim.v_max,
        )
        # the rotation still to go along the path: reach the end when it is done, not before
        rot_left = e_goal_yaw if near_end else e_here + float(self._rot[k])
        if abs(rot_left) > p.goal_tolerance_yaw:
            t_rot = abs(rot_left) / lim.w_max + 0.5 * lim.w_max / lim.alpha_max
            v_des = min(v_des, max(remaining, 0.01) / t_rot)
        v_path = v_des
        v_des *= float(  # turn first on sharp yaw lags
            np.clip(1.0 - (lag - p.yaw_slowdown) / (2.0 * p.yaw_slowdown), 0.0, 1.0)
        )
        n = float(np.hypot(*to_carrot))
        u_world = to_carrot / n if n > 1e-9 else np.zeros(2)
        R_base_world = _rot(-pose[2])
        u = R_base_world @ u_world
        mode = CommandMode.FOLLOW
        v = 0.0
        if v_des > 1e-4 and n > 1e-9:
            d_ahead = free_distance(pts, u, box)
            v = self._allowed(pts, u, v_des, box)
            if v < 0.95 * v_des:
                mode = CommandMode.SLOW
            # a detour when the path ahead (not beyond the goal) or the way to the carrot is blocked
            ahead = min(lim.v_max * p.horizon, remaining)
            if d_ahead < n or self._path_blocked(pose, pts, i, ahead):
                u, v, mode = self._detour(pose, pts, u, v, v_des, d_ahead, box, stamp, mode)
        w = float(np.clip(p.k_yaw * e_yaw, -lim.w_max, lim.w_max))
        w = float(np.sign(w) * min(abs(w), stopping_speed(abs(e_yaw), lim.alpha_max, dt)))
        # and within the braking profile of the whole rotation left to the goal's yaw
        if w * rot_left > 0.0:
            w = float(np.sign(w) * min(abs(w), stopping_speed(abs(rot_left), lim.alpha_max, dt)))
        if w != 0.0 and len(pts):
            # a turn must not sweep a corner into a point within the reaction and braking time
            t_turn = p.latency + abs(w) / lim.alpha_max
            ang = w * t_turn
            after = footprint_clearance(pts @ _rot(-ang).T, self.footprint.half_extents)
            if after < p.safety_margin and after < clearance:
                w = 0.0
        cmd = self._limit_accel(np.array([v * u[0], v * u[1], w]), cur, dt)
        # the velocity actually sent must stay stoppable along its own direction; else brake
        v_out = float(np.hypot(cmd[0], cmd[1]))
        if v_out > 1e-3:
            d_out = free_distance(pts, cmd[:2] / v_out, box)
            if stopping_speed(d_out, lim.a_max, p.latency) < v_out:
                v_now = float(np.hypot(cur[0], cur[1]))
                scale = max(0.0, 1.0 - lim.a_max * dt / v_now) if v_now > 1e-9 else 0.0
                cmd[:2] = cur[:2] * scale
        wants = v_path > 1e-3 or abs(e_yaw) > p.goal_tolerance_yaw
        held = wants and v < 1e-3 and abs(w) < 1e-2  # wants to move, may not
        if self._stopped_at is not None and np.hypot(*(pose[:2] - self._stopped_at)) > 0.05:
            self._stopped_since = self._stopped_at = None  # it got going again
        if held:
            if self._stopped_since is None:
                self._stopped_since, self._stopped_at = stamp, pose[:2].copy()
            mode = (
                CommandMode.BLOCKED
                if stamp - self._stopped_since >= p.patience
                else CommandMode.YIELD
            )
        return BaseCommand(cmd, mode, stamp, clearance)

    def _detour(
        self,
        pose: F64,
        pts: F64,
        u: F64,
        v: float,
        v_des: float,
        d_ahead: float,
        box: tuple[float, float],
        stamp: float,
        mode: CommandMode,
    ) -> tuple[F64, float, CommandMode]:
        """Direction, speed and mode after scoring detours around what lies ahead."""
        p = self.params
        R_world_base = _rot(pose[2])
        half = 0.5 * p.horizon

        # the path's direction here (base frame): detours are scored by the progress along it
        i = min(self._idx + 1, len(self._poses) - 1)
        tangent = self._poses[i, :2] - self._poses[max(i - 1, 0), :2]
        n_t = float(np.hypot(*tangent))
        tangent_base = R_world_base.T @ (tangent / n_t) if n_t > 1e-9 else u

        def progress(uk: F64, vk: float) -> float:
            # along uk for half the horizon (or until it must stop), then parallel to the path
            step = min(free_distance(pts, uk, box), vk * half)
            then = free_distance(pts - step * uk, tangent_base, box)
            return float(step * (uk @ tangent_base) + min(then, v_des * half))

        best_prog = progress(u, v)
        best_u, best_v, best_side = u, v, 0.0
        # sides are left/right of the path, kept for commit_time s while they help
        side = self._avoid_side if stamp < self._avoid_until else 0.0
        for sides in ((side,), (1.0, -1.0)) if side else ((1.0, -1.0),):
            for a in p.avoid_angles:
                for sgn in (1.0, -1.0):
                    uk = _rot(sgn * a) @ tangent_base
                    k_side = float(np.sign(tangent_base[0] * uk[1] - tangent_base[1] * uk[0]))
                    if k_side not in sides:
                        continue
                    vk = self._allowed(pts, uk, v_des, box)
                    ahead = pose[:2] + (R_world_base @ uk) * min(vk * half, 0.3)
                    if vk <= 0.0 or self._path_deviation(ahead) > p.max_deviation:
                        continue
                    prog = progress(uk, vk)
                    if prog > best_prog + 0.05:
                        best_prog, best_u, best_v, best_side = prog, uk, vk, k_side
            if best_side:
                break
        if best_side:
            self._avoid_side, self._avoid_until = best_side, stamp + p.commit_time
        if best_u is u:
            return u, v, mode
        return best_u, best_v, CommandMode.AVOID

    def _path_blocked(self, pose: F64, pts: F64, i: int, length: float) -> bool:
        """Whether a scan point (base frame) lies in the footprint (plus half the safety margin)
        at the path's poses every 10 cm over ``length`` m from vertex ``i``."""
        if len(pts) == 0 or length <= 0.0:
            return False
        idx = np.searchsorted(self._s, self._s[i] + np.arange(0.0, length, 0.1))
        ahead = self._poses[np.minimum(idx, len(self._poses) - 1)]
        pw = pts @ _rot(pose[2]).T + pose[:2]
        hx, hy = self.footprint.half_extents
        m = 0.5 * self.params.safety_margin
        d = pw[None, :, :] - ahead[:, None, :2]  # (k, n, 2)
        c, s = np.cos(ahead[:, 2])[:, None], np.sin(ahead[:, 2])[:, None]
        qx = c * d[..., 0] + s * d[..., 1]
        qy = -s * d[..., 0] + c * d[..., 1]
        return bool(np.any((np.abs(qx) <= hx + m) & (np.abs(qy) <= hy + m)))

    def _allowed(self, pts: F64, u: F64, v_des: float, box: tuple[float, float]) -> float:
        """Speed along ``u`` capped by the stopping distance; below ``min_speed`` it stops."""
        v = min(
            v_des,
            stopping_speed(free_distance(pts, u, box), self.limits.a_max, self.params.latency),
        )
        return v if v >= min(self.params.min_speed, v_des) else 0.0

    def _limit_accel(self, cmd: F64, cur: F64, dt: float) -> F64:
        lim = self.limits
        dv = cmd[:2] - cur[:2]
        ndv = float(np.hypot(*dv))
        if ndv > lim.a_max * dt:
            dv *= lim.a_max * dt / ndv
        dw = float(np.clip(cmd[2] - cur[2], -lim.alpha_max * dt, lim.alpha_max * dt))
        out = np.array([cur[0] + dv[0], cur[1] + dv[1], cur[2] + dw])
        vn = float(np.hypot(out[0], out[1]))
        if vn > lim.v_max:
            out[:2] *= lim.v_max / vn
        return out
