"""Simulated human workers: capsule bodies that walk along paths, give way to the robot and reach
into containers.

Each worker is two mocap bodies (kinematic, so the robot cannot push them): ``worker_<name>``
(legs, torso, head, left arm) and ``worker_<name>_arm`` (the right arm, which reaches). Sizes
after adult anthropometry (stature ≈ 1.75 m, shoulder breadth ≈ 0.45 m; assumption after
DIN 33402-2 mean values).

A walking person who sees the robot's base in the way ahead slows down and stops short of it,
after a reaction time, and walks on once the way is clear (:class:`Reaction`; a plan without a
reaction walks blind). People see the robot as it is (they are part of the world, not of the
robot's software); the robot knows nothing of this and must still keep clear on its own. Without
the robot in the way the walk is the same function of time as a blind walk, so runs are
repeatable; the state is kept per control tick, and a clock set back (a restored simulation
state) resumes from the state recorded at that time.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from kittingbot.config.robot import BaseSpec

F64 = NDArray[np.float64]

SHOULDER_HEIGHT = 1.45  # m, standing adult (assumption, DIN 33402-2 mean ≈ 1.43–1.46 m)
SHOULDER_OFFSET = 0.21  # m from the body's centre line to the shoulder joint
ARM_LENGTH = 0.74  # m shoulder to fingertip (assumption, ≈ 0.42 × stature)
ARM_RADIUS = 0.045  # m
SKIN_RGBA = (0.86, 0.68, 0.55, 1.0)
CLOTH_RGBA = (0.15, 0.25, 0.55, 1.0)  # dark blue work clothes
HI_VIS_RGBA = (0.95, 0.55, 0.05, 1.0)
MAX_TICK_S = 0.2
"""A clock step longer than this (s) is a jump (a test placing the workers at some time), not a
tick: the walk moves on without reacting."""


@dataclass(frozen=True)
class Reaction:
    """How a walking person gives way to the robot's base ahead of them (m, s, m/s²).

    The person looks along their walking direction, and along the one they will walk in
    ``anticipation_s`` (where the path turns back or bends): ``gap`` is how far they can walk
    before their body, widened to ``corridor_half_width`` (body radius 0.25 m plus a lateral
    clearance), meets the base's footprint as it is now or where its velocity takes it in
    ``anticipation_s``. They
    walk at full speed while gap ≥ ``slow_gap``, at a speed falling linearly to zero at
    ``stop_gap``, and react to what they saw ``reaction_time_s`` ago, changing speed within
    ``decel`` / ``accel``. A base beside or behind them does not slow them.

    Assumptions: the personal zone of proxemics spans 0.45–1.2 m and the social zone 1.2–3.6 m
    (Hall 1966): people start giving way at a social distance and the stop gap leaves ≈ 0.45 m
    between body and base; reaction ≈ 0.5 s (perception–reaction of walking
    people, 0.3–1 s in studies of pedestrian collision avoidance); a walker stops from 1.2 m/s
    within about two steps (≈ 1.5 m/s²).
    """

    reaction_time_s: float = 0.5
    slow_gap: float = 2.0
    stop_gap: float = 0.3
    corridor_half_width: float = 0.4
    anticipation_s: float = 1.0
    decel: float = 1.5
    accel: float = 1.0


@dataclass(frozen=True)
class Reach:
    """A reach into a container: the worker steps to ``stand_xy`` (2,) m, the arm goes from rest
    to ``target_world`` (3,) m, then both return.

    Starts at ``start_s`` (s, sim time) and lasts ``duration_s``; the walk pauses meanwhile.
    With ``then_leave`` the worker then walks the path back to its first waypoint and stays.
    """

    target_world: F64
    stand_xy: F64
    start_s: float
    duration_s: float
    then_leave: bool = False


@dataclass(frozen=True)
class WorkerPlan:
    """A worker's walk: waypoints (n, 2) in m (world x, y), speed m/s, loop back and forth;
    ``reaction`` to the robot (None: walks blind)."""

    name: str
    waypoints: F64
    speed: float
    loop: bool
    start_delay_s: float
    reach: Reach | None = None
    reaction: Reaction | None = field(default_factory=Reaction)


def add_worker(spec: mujoco.MjSpec, plan: WorkerPlan) -> None:
    """Add the two mocap bodies of a worker (standing at its first waypoint) to ``spec``."""
    x, y = plan.waypoints[0]
    body = spec.worldbody.add_body(name=f"worker_{plan.name}", pos=[x, y, 0.0], mocap=True)

    def capsule(
        b: mujoco.MjsBody,
        name: str,
        a: list[float],
        c: list[float],
        r: float,
        rgba: tuple[float, ...],
    ) -> None:
        b.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[*a, *c],
            size=[r, 0, 0],
            rgba=list(rgba),
            group=2,
            contype=1,
            conaffinity=1,
        )

    n = plan.name
    capsule(body, f"worker_{n}_leg_l", [0, 0.1, 0.1], [0, 0.1, 0.85], 0.07, CLOTH_RGBA)
    capsule(body, f"worker_{n}_leg_r", [0, -0.1, 0.1], [0, -0.1, 0.85], 0.07, CLOTH_RGBA)
    capsule(body, f"worker_{n}_torso", [0, 0, 0.95], [0, 0, 1.35], 0.17, HI_VIS_RGBA)
    body.add_geom(
        name=f"worker_{n}_head",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[0.11, 0, 0],
        pos=[0, 0, 1.64],
        rgba=list(SKIN_RGBA),
        group=2,
        contype=1,
        conaffinity=1,
    )
    capsule(
        body,
        f"worker_{n}_arm_l",
        [0, SHOULDER_OFFSET, SHOULDER_HEIGHT],
        [0, SHOULDER_OFFSET + 0.03, SHOULDER_HEIGHT - ARM_LENGTH + 0.05],
        ARM_RADIUS,
        HI_VIS_RGBA,
    )
    arm = spec.worldbody.add_body(
        name=f"worker_{n}_arm", pos=[x, y - SHOULDER_OFFSET, SHOULDER_HEIGHT], mocap=True
    )
    # The arm body's frame sits at the shoulder; the arm extends along its local +x.
    capsule(
        arm,
        f"worker_{n}_arm_r",
        [0, 0, 0],
        [ARM_LENGTH - ARM_RADIUS, 0, 0],
        ARM_RADIUS,
        HI_VIS_RGBA,
    )


def _along(waypoints: F64, s: float, loop: bool) -> tuple[tuple[float, float], float]:
    """Point (x, y) and heading (rad) at arc length ``s`` along the polyline (ping-pong if loop).

    Scalar math: this runs for every worker at every control tick.
    """
    pts = [(float(x), float(y)) for x, y in waypoints]
    lengths = [math.dist(pts[k], pts[k + 1]) for k in range(len(pts) - 1)]
    total = sum(lengths)
    if total <= 0.0:
        return pts[0], 0.0
    backward = False
    if loop:
        period = 2.0 * total
        s = s % period
        if s > total:
            s, backward = period - s, True
    s = min(max(s, 0.0), total)
    i, s0 = 0, 0.0
    while i < len(lengths) - 1 and s0 + lengths[i] <= s:
        s0 += lengths[i]
        i += 1
    u = (s - s0) / lengths[i] if lengths[i] > 0 else 0.0
    (x0, y0), (x1, y1) = pts[i], pts[i + 1]
    dx, dy = x1 - x0, y1 - y0
    if backward:
        dx, dy = -dx, -dy
    return (x0 + u * (x1 - x0), y0 + u * (y1 - y0)), math.atan2(dy, dx)


def _quat_yaw_pitch(yaw: float, pitch: float) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of Rz(yaw) · Ry(pitch)."""
    cz, sz = math.cos(yaw / 2), math.sin(yaw / 2)
    cy, sy = math.cos(pitch / 2), math.sin(pitch / 2)
    return (cz * cy, -sz * sy, cz * sy, sz * cy)


def walk_gap(
    p_xy: tuple[float, float],
    heading: float,
    radius: float,
    rect: tuple[float, float, float],
    half_extents: tuple[float, float],
) -> float:
    """How far (m) a disc of ``radius`` m at ``p_xy`` can move along ``heading`` (rad) before it
    touches the rectangle at pose ``rect`` = (x, y, yaw) with ``half_extents`` (m); inf if never.
    A disc already touching gives 0 if it moves towards the rectangle's centre, else inf.

    Scalar math (every worker, every control tick): the ray from the disc's centre against the
    rectangle grown by ``radius`` with rounded corners.
    """
    c, s = math.cos(rect[2]), math.sin(rect[2])
    dx, dy = p_xy[0] - rect[0], p_xy[1] - rect[1]
    qx, qy = c * dx + s * dy, -s * dx + c * dy
    ch, sh = math.cos(heading), math.sin(heading)
    ux, uy = c * ch + s * sh, -s * ch + c * sh
    hx, hy = half_extents
    ex, ey = max(abs(qx) - hx, 0.0), max(abs(qy) - hy, 0.0)
    if ex * ex + ey * ey <= radius * radius:
        return 0.0 if qx * ux + qy * uy < 0.0 else math.inf
    best = math.inf
    for bx, by in ((hx + radius, hy), (hx, hy + radius)):
        t_lo, t_hi = 0.0, math.inf
        for q, u, e in ((qx, ux, bx), (qy, uy, by)):
            if abs(u) < 1e-12:
                if abs(q) > e:
                    t_lo, t_hi = 1.0, 0.0
            else:
                t1, t2 = (-e - q) / u, (e - q) / u
                t_lo, t_hi = max(t_lo, min(t1, t2)), min(t_hi, max(t1, t2))
        if t_lo <= t_hi:
            best = min(best, t_lo)
    for cx, cy in ((hx, hy), (hx, -hy), (-hx, hy), (-hx, -hy)):
        ox, oy = qx - cx, qy - cy
        b = ox * ux + oy * uy
        disc = b * b - (ox * ox + oy * oy - radius * radius)
        if disc >= 0.0:
            t = -b - math.sqrt(disc)
            if t >= 0.0:
                best = min(best, t)
    return best


def speed_factor(gap: float, reaction: Reaction) -> float:
    """Share (0..1) of the walking speed a person keeps with ``gap`` m free ahead."""
    r = reaction
    return min(max((gap - r.stop_gap) / (r.slow_gap - r.stop_gap), 0.0), 1.0)


class Workers:
    """Moves every worker's mocap bodies at each control tick (see the module docstring)."""

    def __init__(
        self, model: mujoco.MjModel, plans: list[WorkerPlan], base: BaseSpec | None = None
    ) -> None:
        """``base``: the robot's base the workers give way to (None: a world without it)."""
        self.plans = plans
        self._body = [model.body_mocapid[model.body(f"worker_{p.name}").id] for p in plans]
        self._arm = [model.body_mocapid[model.body(f"worker_{p.name}_arm").id] for p in plans]
        joints = [model.joint(j) for j in base.joints] if base is not None else []
        self._base_q = [int(model.jnt_qposadr[j.id]) for j in joints]
        self._base_v = [int(model.jnt_dofadr[j.id]) for j in joints]
        footprint = base.footprint_m if base is not None else (0.0, 0.0)
        self._half = (0.5 * footprint[0], 0.5 * footprint[1])
        # per tick: time, and per worker the lag behind the blind walk (m), speed (m/s) and
        # the speed factor seen at that time (what the person reacts to a reaction time later)
        self._t: list[float] = []
        self._lag: list[list[float]] = [[] for _ in plans]
        self._v: list[list[float]] = [[] for _ in plans]
        self._seen: list[list[float]] = [[] for _ in plans]

    @staticmethod
    def pose_on_path(plan: WorkerPlan, t: float) -> F64:
        """Planar position (2,) on the path at time ``t`` if the worker never reached nor gave
        way."""
        s = plan.speed * max(0.0, t - plan.start_delay_s)
        return np.array(_along(plan.waypoints, s, plan.loop)[0])

    @staticmethod
    def _walk_time(plan: WorkerPlan, t: float) -> float:
        """Time (s) walked by ``t`` without giving way (the walk pauses for the reach)."""
        walk_t = max(0.0, t - plan.start_delay_s)
        r = plan.reach
        if r is not None and t >= r.start_s:
            walk_t = max(0.0, r.start_s - plan.start_delay_s) + max(
                0.0, t - r.start_s - r.duration_s
            )
        return walk_t

    @classmethod
    def _arc(cls, plan: WorkerPlan, t: float, lag: float) -> tuple[float, bool]:
        """Arc length (m) along the path at time ``t``, ``lag`` m behind the blind walk, and
        whether it is read back and forth. A worker who leaves after the reach walks the path
        there and back once: from the end of the reach on, the arc runs from the path's length
        (where they waited) to twice it."""
        s = plan.speed * cls._walk_time(plan, t) - lag
        r = plan.reach
        if r is None or not r.then_leave:
            return s, plan.loop
        total = float(np.sum(np.linalg.norm(np.diff(plan.waypoints, axis=0), axis=1)))
        if t < r.start_s + r.duration_s:
            return min(s, total), True
        waited = max(plan.speed * (r.start_s - plan.start_delay_s) - total, 0.0)
        return min(s - waited, 2.0 * total), True

    @staticmethod
    def _walking(plan: WorkerPlan, t: float) -> bool:
        r = plan.reach
        reaching = r is not None and r.start_s <= t < r.start_s + r.duration_s
        return t >= plan.start_delay_s and not reaching

    def lag(self, k: int) -> float:
        """How far (m) worker ``k`` is behind its blind walk after giving way so far."""
        return self._lag[k][-1] if self._t else 0.0

    def pose(
        self, plan: WorkerPlan, t: float, lag: float = 0.0
    ) -> tuple[tuple[float, float], float, float]:
        """Planar position (x, y), heading (rad) and reach fraction in [0, 1] at time ``t``,
        ``lag`` m behind the blind walk."""
        frac = 0.0
        r = plan.reach
        if r is not None and t >= r.start_s:
            phase = (t - r.start_s) / r.duration_s
            if phase < 1.0:
                frac = min(max(min(phase, 1.0 - phase) / 0.3, 0.0), 1.0)
        (x, y), heading = _along(plan.waypoints, *self._arc(plan, t, lag))
        if frac > 0.0 and r is not None:
            x += frac * (float(r.stand_xy[0]) - x)
            y += frac * (float(r.stand_xy[1]) - y)
            heading = math.atan2(float(r.target_world[1]) - y, float(r.target_world[0]) - x)
        return (x, y), heading, frac

    def _rewind(self, t: float) -> None:
        """Drop the ticks at and after ``t``."""
        i = bisect.bisect_left(self._t, t)
        del self._t[i:]
        for hist in (*self._lag, *self._v, *self._seen):
            del hist[i:]

    def _seen_at(self, k: int, t: float) -> float:
        """The speed factor worker ``k`` saw at time ``t`` (1 before the first tick)."""
        i = bisect.bisect_right(self._t, t) - 1
        return self._seen[k][i] if i >= 0 else 1.0

    def _robot(
        self, data: mujoco.MjData
    ) -> tuple[tuple[float, float, float], tuple[float, float]] | None:
        """The base's true pose (x, y, yaw) and planar velocity (world, m/s), or None."""
        if not self._base_q:
            return None
        x, y, yaw = (float(data.qpos[a]) for a in self._base_q)
        vx, vy = (float(data.qvel[a]) for a in self._base_v[:2])
        return (x, y, yaw), (vx, vy)

    def update(self, data: mujoco.MjData, t: float) -> None:
        """Advance the walks to time ``t`` (s), reacting to the robot in ``data``, and write the
        mocap poses."""
        if self._t and t <= self._t[-1]:
            self._rewind(t)  # the clock was set back (or the same tick again): recompute from t
        dt = t - self._t[-1] if self._t else 0.0
        robot = self._robot(data)
        self._t.append(t)
        for k, (plan, b, a) in enumerate(zip(self.plans, self._body, self._arm, strict=True)):
            lag = self._lag[k][-1] if self._lag[k] else 0.0
            v = self._v[k][-1] if self._v[k] else plan.speed
            rx = plan.reaction
            if rx is not None and 0.0 < dt <= MAX_TICK_S and self._walking(plan, t):
                target = plan.speed * self._seen_at(k, t - rx.reaction_time_s)
                v = min(max(target, v - rx.decel * dt), v + rx.accel * dt)
                lag += (plan.speed - v) * dt
            (x, y), heading, frac = self.pose(plan, t, lag)
            seen = 1.0
            if rx is not None and robot is not None and frac == 0.0:
                rect, vel = robot
                ahead = (
                    rect[0] + vel[0] * rx.anticipation_s,
                    rect[1] + vel[1] * rx.anticipation_s,
                    rect[2],
                )
                # where they walk next too: at the end of the path they turn and look back
                heading_next = _along(plan.waypoints, *self._arc(plan, t + rx.anticipation_s, lag))[
                    1
                ]
                gap = min(
                    walk_gap((x, y), h, rx.corridor_half_width, r, self._half)
                    for r in (rect, ahead)
                    for h in (heading, heading_next)
                )
                seen = speed_factor(gap, rx)
            self._lag[k].append(lag)
            self._v[k].append(v)
            self._seen[k].append(seen)
            self._write(data, plan, b, a, (x, y), heading, frac)

    @staticmethod
    def _write(
        data: mujoco.MjData,
        plan: WorkerPlan,
        b: int,
        a: int,
        xy: tuple[float, float],
        heading: float,
        frac: float,
    ) -> None:
        x, y = xy
        c, s = math.cos(heading), math.sin(heading)
        data.mocap_pos[b] = (x, y, 0.0)
        data.mocap_quat[b] = _quat_yaw_pitch(heading, 0.0)
        shoulder = (x + s * SHOULDER_OFFSET, y - c * SHOULDER_OFFSET, SHOULDER_HEIGHT)
        # hanging arm, slightly forward; blended toward the reach target
        dx, dy, dz = 0.05 * c, 0.05 * s, -1.0
        if plan.reach is not None and frac > 0.0:
            tx, ty, tz = (
                float(v) - sv for v, sv in zip(plan.reach.target_world, shoulder, strict=True)
            )
            nt = math.sqrt(tx * tx + ty * ty + tz * tz)
            nr = math.sqrt(dx * dx + dy * dy + dz * dz)
            dx = (1.0 - frac) * dx / nr + frac * tx / nt
            dy = (1.0 - frac) * dy / nr + frac * ty / nt
            dz = (1.0 - frac) * dz / nr + frac * tz / nt
        data.mocap_pos[a] = shoulder
        data.mocap_quat[a] = _quat_yaw_pitch(
            math.atan2(dy, dx), math.atan2(-dz, math.hypot(dx, dy))
        )
