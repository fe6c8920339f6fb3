"""Execution monitoring and fast replanning around unforeseen obstacles (paper §5, Fig. 9).

The arm follows a *nominal* trajectory N(τ) (planned at full speed) through a progress map
τ(t) with a speed scale σ(t) = dτ/dt that ramps linearly between values (speed and separation
monitoring, braking). At every monitor cycle the future of the nominal path, from the current
progress, is checked against the distance field updated from the latest depth frame:

* valid → **continue** (at the speed scale the separation monitor allows: **slow**);
* invalid far enough ahead → **replan** from the state the arm will have at the anchor time
  ``now + plan_latency_s``, warm-started from the rest of the current path; the new nominal
  starts at the anchor configuration with the anchor's path velocity (a clamped-start spline
  timed from that speed), so the switch is continuous in position and velocity; the switch
  happens only if planning (its compute time is charged to the robot clock) finished before the
  anchor time. Slowed down by separation monitoring (scale σ < 1), the new nominal is timed at
  full speed from the anchor velocity over σ and followed at σ, so switching at speed works
  while slowed too; during a separation stop (σ → 0) a blocked path only tightens the brake;
* invalid too close, planning too slow or failed → **stop** along the (still valid) near part of
  the path, before the predicted collision; while stopped, continue when the path clears, retry
  a plan every ``retry_period_s`` and give up (**fail**) after ``max_blocked_s``.

:class:`ExecutionMonitor` is the decision logic without a robot; the executor
(:mod:`kittingbot.execution.arm_executor`) runs it on a RobotInterface.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numba as nb
import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from kittingbot.core.clock import ComputeClock, cpu_clock
from kittingbot.core.records import JointTrajectory
from kittingbot.planning.distance_field import DistanceField
from kittingbot.planning.records import (
    CheckReport,
    HeldPart,
    JointGoal,
    PlanningProblem,
    SMTOConfig,
)
from kittingbot.planning.robot_model import Primitives, RobotModel
from kittingbot.planning.smto import build_problem, check_trajectory, solve
from kittingbot.planning.trajectory import (
    next_interval,
    spline_operators,
    stop_bound_kernel,
    time_parametrize,
)

F64 = NDArray[np.float64]

TANGENT_LENGTHS = (1.0, 1.5, 2.0, 0.5, 3.0)
"""Start tangent lengths tried in turn (the first feasible is kept), in units of the first
keyframe step (a longer tangent carries the current velocity further before the path turns)."""
DECEL_FRACTION = 0.9
"""Braking ramps use this fraction of each joint's acceleration limit for the path speed change."""


# --------------------------------------------------------------------------------------------
# Trajectory helpers: sampling, tails, progress maps (speed scale), timing from a moving start
# --------------------------------------------------------------------------------------------


def sample_many(traj: JointTrajectory, ts: F64) -> tuple[F64, F64]:
    """Positions and velocities (m, n) at times ``ts`` (m,) s, interpolated exactly as
    :meth:`JointTrajectory.sample` does (cubic Hermite, clamped at the ends with zero speed)."""
    t = np.asarray(ts, dtype=np.float64)
    T, P, V = traj.times, traj.positions, traj.velocities
    if P.shape[0] == 1:
        return np.repeat(P, t.shape[0], axis=0), np.zeros((t.shape[0], P.shape[1]))
    i = np.clip(np.searchsorted(T, t, side="right") - 1, 0, T.shape[0] - 2)
    h = T[i + 1] - T[i]
    s = np.clip((t - T[i]) / h, 0.0, 1.0)[:, None]
    hh = h[:, None]
    p0, p1, m0, m1 = P[i], P[i + 1], V[i] * hh, V[i + 1] * hh
    pos = (
        (2 * s**3 - 3 * s**2 + 1) * p0
        + (s**3 - 2 * s**2 + s) * m0
        + (-2 * s**3 + 3 * s**2) * p1
        + (s**3 - s**2) * m1
    )
    vel = (
        (6 * s**2 - 6 * s) * p0
        + (3 * s**2 - 4 * s + 1) * m0
        + (-6 * s**2 + 6 * s) * p1
        + (3 * s**2 - 2 * s) * m1
    ) / hh
    end = t >= T[-1]
    vel[end | (t < T[0])] = 0.0
    pos[end] = P[-1]
    return pos, vel


def tail(traj: JointTrajectory, t: float) -> JointTrajectory:
    """The part of ``traj`` from time ``t`` on, re-based to start at 0 (starts with the sampled
    state at ``t``)."""
    T = traj.times
    if t <= 0.0:
        return traj
    if t >= T[-1]:
        q = traj.positions[-1:].copy()
        z = np.zeros_like(q)
        return JointTrajectory(traj.joint_names, np.zeros(1), q, z, z.copy())
    k = int(np.searchsorted(T, t, side="right"))
    if T[k] - t < 1e-6 and k + 1 < T.shape[0]:
        k += 1  # no knot closer than a µs to the new start
    q0, v0 = sample_many(traj, np.array([t]))
    return JointTrajectory(
        traj.joint_names,
        np.concatenate([[0.0], T[k:] - t]),
        np.concatenate([q0, traj.positions[k:]]),
        np.concatenate([v0, traj.velocities[k:]]),
    )


@dataclass(frozen=True)
class Progress:
    """The progress map of a nominal trajectory: from sim time ``t_ref`` (s) the progress
    ``tau_ref`` (s of nominal time) advances with a speed scale ramping linearly from
    ``sigma_ref`` to ``sigma_target`` over ``ramp_s`` s, then constant."""

    t_ref: float
    tau_ref: float
    sigma_ref: float
    sigma_target: float
    ramp_s: float

    def at(self, t: float) -> tuple[float, float]:
        """(τ, σ) at sim time ``t``."""
        u = max(t - self.t_ref, 0.0)
        a = (self.sigma_target - self.sigma_ref) / self.ramp_s if self.ramp_s > 0 else 0.0
        if u <= self.ramp_s:
            return self.tau_ref + self.sigma_ref * u + 0.5 * a * u * u, self.sigma_ref + a * u
        tau_r = self.tau_ref + 0.5 * (self.sigma_ref + self.sigma_target) * self.ramp_s
        return tau_r + self.sigma_target * (u - self.ramp_s), self.sigma_target


def ramp_time(model: RobotModel, nominal: JointTrajectory, d_sigma: float) -> float:
    """Time (s) to change the speed scale by ``d_sigma`` at ``DECEL_FRACTION`` of the joints'
    acceleration limits, for the largest nominal joint speeds (≥ one 10 ms control period)."""
    vmax = np.abs(nominal.velocities).max(axis=0) if nominal.velocities.size else 0.0
    return max(0.01, abs(d_sigma) * float(np.max(vmax / (DECEL_FRACTION * model.a_max))))


def command(
    nominal: JointTrajectory, prog: Progress, t0: float, dt: float = 0.02
) -> JointTrajectory:
    """The commanded trajectory from sim time ``t0`` (s; re-based to 0) that follows ``nominal``
    through the progress map: N(τ(t)) with velocity σ(t)·Ṅ(τ(t)). Knots every ``dt`` s while
    the scale ramps, then at the nominal's own knots; it ends at rest (end of the nominal, or
    σ = 0)."""
    t_ramp_end = prog.t_ref + prog.ramp_s
    ts = [t0]
    if t0 < t_ramp_end:
        k = max(1, int(np.ceil((t_ramp_end - t0) / dt)))
        ts += list(np.linspace(t0, t_ramp_end, k + 1)[1:])
    t_last = ts[-1]
    tau_last, sig = prog.at(t_last)
    T = nominal.times
    if sig > 1e-9 and tau_last < T[-1]:
        later = T[tau_last + 1e-6 < T]
        ts += list(t_last + (later - tau_last) / sig)
    t_arr = np.asarray(ts)
    taus = np.empty_like(t_arr)
    sigs = np.empty_like(t_arr)
    for i, t in enumerate(t_arr):
        taus[i], sigs[i] = prog.at(float(t))
    q, v = sample_many(nominal, np.minimum(taus, T[-1]))
    v = v * sigs[:, None]
    keep = np.concatenate([[True], np.diff(t_arr) > 1e-7])
    t_arr, q, v = t_arr[keep], q[keep], v[keep]
    return JointTrajectory(nominal.joint_names, t_arr - t0, q, v)


@lru_cache(maxsize=16)
def _clamped_operators(n_knots: int, per_segment: int) -> tuple[F64, F64, F64, F64, F64, F64]:
    """Matrices (G, N) and vectors (G,) of a cubic spline with a given start derivative and a
    natural end: value/1st/2nd derivative = B·θ + b·d0 on the grid of :func:`spline_operators`."""
    s, _, _, _ = spline_operators(n_knots, per_segment)
    x = np.arange(n_knots, dtype=float)
    bc_zero = ((1, np.zeros(n_knots)), (2, np.zeros(n_knots)))
    cs = CubicSpline(x, np.eye(n_knots), bc_type=bc_zero)
    cd = CubicSpline(x, np.zeros(n_knots), bc_type=((1, 1.0), (2, 0.0)))
    return cs(s), cs(s, 1), cs(s, 2), cd(s), cd(s, 1), cd(s, 2)


@nb.njit(cache=True)
def _topp_from_kernel(dq, ddq, vmax, amax, ds, x0, x_out, u_out):  # pragma: no cover
    """Like :func:`kittingbot.planning.trajectory.topp_kernel` but starting at squared path
    speed ``x0``; returns False if that start cannot be followed (too fast to stop in time)."""
    G = dq.shape[0]
    stop_bound_kernel(dq, ddq, vmax, amax, ds, x_out)
    if x0 > x_out[0] * 1.02 + 1e-9:
        return False
    bound = x_out.copy()
    x_out[0] = x0
    for k in range(G - 1):
        xk = x_out[k]
        lo, hi = next_interval(
            dq[k], ddq[k], dq[k + 1], ddq[k + 1], amax * 1.05, ds, xk, 0.0, max(bound[k + 1], 0.0)
        )
        if lo > hi:
            return False
        xn = hi
        u_out[k] = (xn - xk) / (2 * ds)
        x_out[k + 1] = xn
    return True


def time_from_state(
    keyframes: F64, v0: F64, model: RobotModel, per_segment: int = 10, safety: float = 0.97
) -> JointTrajectory | None:
    """Timed trajectory through keyframes (N, n) that starts with joint velocity ``v0`` (n,)
    rad/s at ``keyframes[0]`` and ends at rest; the path is a cubic spline whose start tangent is
    along ``v0`` (the first feasible of ``TANGENT_LENGTHS``). None if no such start can be
    followed within the limits."""
    theta = np.asarray(keyframes, dtype=np.float64)
    N, _ = theta.shape
    v0 = np.asarray(v0, dtype=np.float64)
    L = float(np.linalg.norm(theta[1] - theta[0]))
    sp = float(np.linalg.norm(v0))
    if sp < 1e-6 or L < 1e-9:
        return None
    B0, B1, B2, b0, b1, b2 = _clamped_operators(N, per_segment)
    s, _, _, _ = spline_operators(N, per_segment)
    ds = float(s[1] - s[0])
    vm = model.v_max * safety
    am = model.a_max * safety
    for c in TANGENT_LENGTHS:
        d0 = v0 * (c * L / sp)  # path tangent at s = 0 (rad per unit s)
        q = B0 @ theta + b0[:, None] * d0
        dq = B1 @ theta + b1[:, None] * d0
        ddq = B2 @ theta + b2[:, None] * d0
        x = np.empty(s.shape[0])
        u = np.empty(s.shape[0] - 1)
        x0 = (sp / (c * L)) ** 2
        if not _topp_from_kernel(
            np.ascontiguousarray(dq), np.ascontiguousarray(ddq), vm, am, ds, x0, x, u
        ):
            continue
        sd = np.sqrt(np.maximum(x, 0.0))
        dt = 2 * ds / np.maximum(sd[:-1] + sd[1:], 1e-12)
        t = np.concatenate([[0.0], np.cumsum(dt)])
        vel = dq * sd[:, None]
        vel[0] = v0
        uu = np.concatenate([u, u[-1:]])
        acc = dq * uu[:, None] + ddq * x[:, None]
        return JointTrajectory(model.joint_names, t, q, vel, acc)
    return None


def warm_start(nominal: JointTrajectory, tau: float, n_keyframes: int) -> F64:
    """Keyframes (N, n) of the rest of ``nominal`` from progress ``tau``, equally spaced in time."""
    ts = np.linspace(tau, nominal.duration, n_keyframes)
    return sample_many(nominal, ts)[0]


# --------------------------------------------------------------------------------------------
# Replanning
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MonitorConfig:
    """Monitor settings. ``rate_hz`` monitor cycles per s of sim time (the PTSS frame rate);
    ``plan_latency_s`` the anchor lookahead (a plan must be ready this soon after detection);
    ``horizon_margin_s`` slack kept between a stop and a predicted collision (nominal time);
    ``retry_period_s`` between plan attempts while stopped; ``max_blocked_s`` until a blocked
    motion fails; ``control_period_s`` the robot's command grid; ``switch_slack_s`` the time
    allowed for timing and checking the switch once the optimizer is done (a switch that is
    not ready by then is dropped for a stop); ``ssm_stop_hold_s`` the shortest separation stop
    (no flicker between stop and slow when the separation is noisy). ``replan`` the SMTO settings
    of replanning (a short budget: the arm is moving). ``clock`` the compute time of a cycle and
    of a replan is read from (see :mod:`kittingbot.core.clock`)."""

    rate_hz: float = 15.0
    plan_latency_s: float = 0.15
    horizon_margin_s: float = 0.1
    retry_period_s: float = 1.0
    max_blocked_s: float = 8.0
    control_period_s: float = 0.01
    switch_slack_s: float = 0.03
    ssm_stop_hold_s: float = 0.5
    replan: SMTOConfig = field(
        default_factory=lambda: SMTOConfig(n_keyframes=12, time_budget_s=0.1, max_iters_phase2=2)
    )
    clock: ComputeClock = cpu_clock


@dataclass(frozen=True)
class ReplanResult:
    """One replanning attempt: ``trajectory`` the new nominal (None on failure; it starts at
    the anchor), ``command`` the arm command from sim time ``t_command`` s (the current path up
    to the anchor at ``t_anchor`` s, then the new one), ``switch_fraction`` of the speed kept at
    the switch; ``reason`` why not; ``wall_s`` the compute time (s) from the call to a checked
    trajectory; ``plan_status`` the SMTO status."""

    trajectory: JointTrajectory | None
    command: JointTrajectory | None
    reason: str
    wall_s: float
    plan_status: str
    t_command: float = float("nan")
    t_anchor: float = float("nan")
    switch_fraction: float = float("nan")


def _lead_progress(
    nominal: JointTrajectory, tau: float, tau_limit: float, n_keyframes: int
) -> float:
    """Progress past ``tau`` (before ``tau_limit``) whose configuration is about one keyframe
    spacing (the rest of the path's joint-space length over ``n_keyframes − 1``) further on."""
    ts = np.linspace(tau, nominal.duration, 64)
    q = sample_many(nominal, ts)[0]
    seg = np.linalg.norm(np.diff(q, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    k = int(np.searchsorted(cum, cum[-1] / (n_keyframes - 1)))
    return float(min(ts[min(k, ts.shape[0] - 1)], tau_limit))


SWITCH_SPEEDS = (1.0, 0.5, 0.25, 0.0)
"""Fractions of the current speed at which a switch to a new plan is tried (the arm slows along
the current path first when the new path cannot be entered at full speed; 0: from rest)."""


def concat(first: JointTrajectory, t_switch: float, second: JointTrajectory) -> JointTrajectory:
    """``first`` up to ``t_switch`` (s, its time), then ``second`` (which must start where
    ``first`` is at ``t_switch``)."""
    keep = first.times < t_switch - 1e-6
    q, v = sample_many(first, np.array([t_switch]))
    times = np.concatenate([first.times[keep], [t_switch], t_switch + second.times[1:]])
    pos = np.concatenate([first.positions[keep], q, second.positions[1:]])
    vel = np.concatenate([first.velocities[keep], v, second.velocities[1:]])
    return JointTrajectory(first.joint_names, times, pos, vel)


def replan(
    model: RobotModel,
    nominal: JointTrajectory,
    progress: Progress,
    t_detect: float,
    q_goal: F64,
    rng: np.random.Generator,
    *,
    T_world_root: F64,
    field: DistanceField | None,
    obstacles: Primitives | None = None,
    config: MonitorConfig | None = None,
    tau_limit: float = float("inf"),
    base: PlanningProblem | None = None,
    scale: float = 1.0,
    held: HeldPart | None = None,
) -> ReplanResult:
    """Replan, at sim time ``t_detect``, the motion along ``nominal`` (followed through
    ``progress``) to ``q_goal`` (n,), warm-started from the rest of ``nominal``.

    The plan starts at a lead point about one keyframe spacing ahead on the current path
    (before ``tau_limit``, the last progress known to be valid). The command then follows the
    current path from when planning is done (its compute time counts) to an anchor at least
    ``plan_latency_s`` ahead, at the current speed or, if the new path cannot be entered that
    fast, slowing to a fraction of it (``SWITCH_SPEEDS``), and enters the new path there with
    the anchor's position and velocity. The new nominal is timed at full speed and followed at
    the speed scale ``scale`` in (0, 1] (separation monitoring): it enters with the anchor's
    velocity over ``scale``, so the command (``scale`` × its velocity) is continuous. The whole
    command is checked against the field. ``base`` (optional) a problem with the same robot,
    scene and goal to reuse (skips packing the scene again).
    """
    if not 0.0 < scale <= 1.0:
        raise ValueError(f"replan needs a speed scale in (0, 1], got {scale}")
    mc = config if config is not None else MonitorConfig()
    w0 = mc.clock()
    cfg = mc.replan
    dtc = mc.control_period_s
    tau_d, sig_d = progress.at(t_detect + mc.plan_latency_s)
    at_rest = sig_d < 1e-9 and progress.sigma_target < 1e-9
    tau_b = tau_d
    if not at_rest:  # ahead by a keyframe spacing, and beyond where a full stop would end
        tau_stop = tau_d + 0.5 * sig_d * ramp_time(model, nominal, sig_d) + 0.05
        tau_b = max(_lead_progress(nominal, tau_d, tau_limit, cfg.n_keyframes), tau_stop)
        tau_b = min(tau_b, tau_limit, nominal.duration)
    qb = sample_many(nominal, np.array([tau_b]))[0][0]
    guess = warm_start(nominal, tau_b, cfg.n_keyframes)
    if base is not None:
        problem = replace(base, q_start=qb, initial_guess=guess, config=cfg)
    else:
        problem = build_problem(
            model,
            qb,
            JointGoal(np.asarray(q_goal, dtype=np.float64)),
            T_world_root=T_world_root,
            field=field,
            obstacles=obstacles,
            held=held,
            config=cfg,
        )
        problem = replace(problem, initial_guess=guess)
    res = solve(problem, rng)
    if not res.success:
        return ReplanResult(None, None, res.reason, mc.clock() - w0, res.status.value)
    t_ready = t_detect + mc.clock() - w0 + mc.switch_slack_s
    t_r = float(np.ceil(t_ready / dtc - 1e-6) * dtc)
    if at_rest:
        new = time_parametrize(
            res.keyframes, model.v_max, model.a_max, model.joint_names, cfg.timing_per_segment
        )
        return ReplanResult(new, new, "", mc.clock() - w0, res.status.value, t_r, t_r, 0)
    tau_r, sig_r = progress.at(t_r)
    why = "no switch speed gives a valid entry"
    for f in SWITCH_SPEEDS:
        ramp = ramp_time(model, nominal, sig_r * (1 - f))
        p_f = Progress(t_r, tau_r, sig_r, sig_r * f, ramp if f < 1 else 0.0)
        t_a = t_r + max(mc.plan_latency_s - (t_r - t_detect), ramp if f < 1 else 0.0, dtc)
        t_a = float(np.ceil(t_a / dtc - 1e-6) * dtc)
        tau_a, sig_a = p_f.at(t_a)
        if tau_a >= tau_b - 1e-3:
            continue
        qa, va = (x[0] for x in sample_many(nominal, np.array([tau_a])))
        va = va * (sig_a / scale)  # the new nominal's entry velocity (followed at ``scale``)
        keys = np.concatenate([qa[None], res.keyframes])
        if sig_a < 1e-9:
            new = time_parametrize(
                keys, model.v_max, model.a_max, model.joint_names, cfg.timing_per_segment
            )
        else:
            cand = time_from_state(keys, va, model, cfg.timing_per_segment)
            if cand is None:
                why = "the new path cannot be entered at the current speed"
                continue
            new = cand
        follow = new if scale == 1.0 else command(new, Progress(0.0, 0.0, scale, scale, 0.0), 0.0)
        cmd = concat(command(nominal, p_f, t_r), t_a - t_r, follow)
        rep = check_trajectory(problem, cmd)
        if not rep.ok:
            why = f"the switch fails the check: {rep.reason}"
            continue
        return ReplanResult(new, cmd, "", mc.clock() - w0, res.status.value, t_r, t_a, f)
    return ReplanResult(None, None, why, mc.clock() - w0, res.status.value)


# --------------------------------------------------------------------------------------------
# The monitor
# --------------------------------------------------------------------------------------------


class Action(enum.Enum):
    """What a monitor cycle decided."""

    CONTINUE = "continue"
    SLOW = "slow"  # a new speed scale (separation monitoring)
    REPLAN = "replan"  # switch to a replanned trajectory without stopping
    STOP = "stop"  # brake along the path
    RESUME = "resume"  # restart after a stop (path clear again, or a new plan)
    DONE = "done"
    FAIL = "fail"


@dataclass(frozen=True)
class MonitorStep:
    """One monitor cycle. ``trajectory`` (if not None) is the new arm command, to start at sim
    time ``start_time`` s (its t = 0); ``compute_s`` the wall time this cycle took (to charge to
    the robot clock before the command starts); ``replan_s`` the planning time when a plan was
    made (NaN otherwise); ``t_collision`` the predicted collision time (sim s, NaN if none).
    Compute times are CPU time of this process (single-threaded code: its wall time on a
    dedicated core, unaffected by other processes on a shared machine). ``path_blocked``: the
    rest of the path was found invalid this cycle (whatever was decided)."""

    action: Action
    reason: str = ""
    trajectory: JointTrajectory | None = None
    start_time: float = float("nan")
    compute_s: float = 0.0
    replan_s: float = float("nan")
    replan_ok: bool = False
    t_collision: float = float("nan")
    scale: float = 1.0
    path_blocked: bool = False


class ExecutionMonitor:
    """Monitors one arm motion to ``q_goal`` along ``nominal`` (started at sim time ``t_start``).

    ``field`` is the live distance field (updated in place by the caller before each
    :meth:`step`); ``obstacles`` known primitives in world; ``start_scale`` the speed scale
    the motion starts with (separation monitoring; 0: it waits at the start until allowed);
    ``held`` a part in the gripper: its spheres are checked, its constraint and payload kept
    by every replan.
    """

    def __init__(
        self,
        model: RobotModel,
        nominal: JointTrajectory,
        t_start: float,
        rng: np.random.Generator,
        *,
        T_world_root: F64,
        field: DistanceField | None,
        obstacles: Primitives | None = None,
        config: MonitorConfig | None = None,
        start_scale: float = 1.0,
        held: HeldPart | None = None,
    ) -> None:
        self.model = model
        self.cfg = config if config is not None else MonitorConfig()
        self.rng = rng
        self.T_world_root = np.asarray(T_world_root, dtype=np.float64)
        self.field = field
        self.obstacles = obstacles
        self.q_goal = nominal.positions[-1].copy()
        self.nominal = nominal
        sc = float(np.clip(start_scale, 0.0, 1.0))
        self.progress = Progress(t_start, 0.0, sc, sc, 0.0)
        self.allowed = 1.0  # speed scale allowed by separation monitoring
        self.stopped_for_path = False  # braking or at rest because the path is blocked
        self.blocked_since = float("nan")
        self.last_attempt = -np.inf
        self.hold_until = -np.inf
        self.ssm_stop_until = -np.inf
        self._blocked = False
        self._problem = build_problem(
            model,
            nominal.positions[0],
            JointGoal(self.q_goal),
            T_world_root=self.T_world_root,
            field=field,
            obstacles=obstacles,
            held=held,
            config=self.cfg.replan,
        )

    # ---------------------------------------------------------------- queries
    def state(self, t: float) -> tuple[F64, F64]:
        """Commanded position and velocity (n,) at sim time ``t``."""
        tau, sig = self.progress.at(t)
        q, v = sample_many(self.nominal, np.array([tau]))
        return q[0], v[0] * sig

    def check_future(self, t: float) -> CheckReport:
        """The rest of the nominal path from the progress at ``t`` against the current field;
        ``t_first_failure`` is in nominal seconds from that progress."""
        tau, _ = self.progress.at(t)
        return check_trajectory(self._problem, tail(self.nominal, tau))

    def done(self, t: float) -> bool:
        """Whether the nominal has been followed to its end."""
        return self.progress.at(t)[0] >= self.nominal.duration - 1e-9

    # ---------------------------------------------------------------- decisions
    def _retarget(self, t: float, sigma: float, ramp: float | None = None) -> JointTrajectory:
        tau, sig = self.progress.at(t)
        r = ramp if ramp is not None else ramp_time(self.model, self.nominal, sigma - sig)
        self.progress = Progress(t, tau, sig, sigma, r)
        return command(self.nominal, self.progress, t)

    def _grid(self, t: float) -> float:
        dt = self.cfg.control_period_s
        return float(np.ceil(t / dt - 1e-6) * dt)

    def _brake(
        self,
        t: float,
        tau_hit: float,
        reason: str,
        replan_s: float = float("nan"),
        t_collision: float = float("nan"),
    ) -> MonitorStep:
        """Stop along the path, before nominal progress ``tau_hit`` (inf: no deadline)."""
        tau, sig = self.progress.at(t)
        ramp = ramp_time(self.model, self.nominal, sig)
        room = tau_hit - self.cfg.horizon_margin_s - tau
        if sig > 1e-9 and np.isfinite(tau_hit) and 0.5 * sig * ramp > room:
            ramp = max(2 * max(room, 0.0) / sig, self.cfg.control_period_s)  # brake harder
        traj = self._retarget(t, 0.0, ramp)
        if np.isnan(self.blocked_since):
            self.blocked_since = t
        self.stopped_for_path = True
        return MonitorStep(
            Action.STOP, reason, traj, t, replan_s=replan_s, t_collision=t_collision, scale=0.0
        )

    def step(self, t: float, allowed_scale: float = 1.0) -> MonitorStep:
        """One monitor cycle at sim time ``t`` (the field already holds the latest frame), with
        the speed scale allowed by separation monitoring. Commands start at ``step.start_time``
        (on the control grid, after ``compute_s``)."""
        self._blocked = False
        st = self._step(t, allowed_scale)
        return replace(st, path_blocked=self._blocked) if self._blocked else st

    def _step(self, t: float, allowed_scale: float) -> MonitorStep:
        w0 = self.cfg.clock()
        self.allowed = float(np.clip(allowed_scale, 0.0, 1.0))
        if self.allowed == 0.0:  # a separation stop lasts at least ssm_stop_hold_s
            self.ssm_stop_until = t + self.cfg.ssm_stop_hold_s
        elif t < self.ssm_stop_until:
            self.allowed = 0.0
        if self.done(t):
            return MonitorStep(Action.DONE, compute_s=self.cfg.clock() - w0)
        if t < self.hold_until:  # entering a new plan: the arm is still on the previous path
            return MonitorStep(Action.CONTINUE, "switching", compute_s=self.cfg.clock() - w0)
        tau, sig = self.progress.at(t)
        rep = self.check_future(t)
        if rep.ok:
            self.blocked_since = float("nan")
            target = self.allowed
            if self.stopped_for_path or abs(target - self.progress.sigma_target) > 0.05:
                was_stopped = self.stopped_for_path
                self.stopped_for_path = False
                ts = self._grid(t + self.cfg.clock() - w0)
                traj = self._retarget(ts, target)
                act = Action.RESUME if was_stopped and target > 0 else Action.SLOW
                if target == 0.0:
                    act = Action.STOP
                return MonitorStep(
                    act, "path clear" if was_stopped else "separation", traj, ts,
                    self.cfg.clock() - w0, scale=target,
                )  # fmt: skip
            return MonitorStep(
                Action.CONTINUE,
                compute_s=self.cfg.clock() - w0,
                scale=self.progress.sigma_target,
            )
        self._blocked = True
        tau_hit = tau + rep.t_first_failure
        t_hit = t + rep.t_first_failure / max(sig, 1e-3) if sig > 1e-3 else float("inf")
        moving = sig > 1e-6 or self.progress.sigma_target > 1e-6
        if moving and not self.stopped_for_path and self.allowed == 0.0:
            # stopping for a person anyway: brake, before the predicted collision
            ts = self._grid(t + self.cfg.clock() - w0)
            st = self._brake(ts, tau_hit, f"path blocked during a separation stop: {rep.reason}",
                             t_collision=t_hit)  # fmt: skip
            return replace(st, compute_s=self.cfg.clock() - w0)
        if moving and not self.stopped_for_path:
            brake_after = 0.5 * sig * ramp_time(self.model, self.nominal, sig)
            tau_free = tau_hit - self.cfg.horizon_margin_s
            if tau + sig * self.cfg.plan_latency_s + brake_after < tau_free:
                res = replan(
                    self.model, self.nominal, self.progress, t, self.q_goal, self.rng,
                    T_world_root=self.T_world_root, field=self.field, obstacles=self.obstacles,
                    config=self.cfg, tau_limit=tau_free, base=self._problem, scale=self.allowed,
                )  # fmt: skip
                late = t + self.cfg.clock() - w0 > res.t_command
                if res.trajectory is not None and res.command is not None and not late:
                    self.nominal = res.trajectory
                    a = self.allowed
                    self.progress = Progress(res.t_anchor, 0.0, a, a, 0.0)
                    self.hold_until = res.t_anchor
                    return MonitorStep(
                        Action.REPLAN, rep.reason, res.command, res.t_command,
                        self.cfg.clock() - w0, res.wall_s, True, t_hit, a,
                    )  # fmt: skip
                why = "switch not ready in time" if res.command is not None else res.reason
                ts = self._grid(t + self.cfg.clock() - w0)
                st = self._brake(ts, tau_hit, f"replanning failed ({why}); {rep.reason}",
                                 replan_s=res.wall_s, t_collision=t_hit)  # fmt: skip
                return replace(st, compute_s=self.cfg.clock() - w0)
            ts = self._grid(t + self.cfg.clock() - w0)
            st = self._brake(ts, tau_hit, f"collision too close to replan: {rep.reason}",
                             t_collision=t_hit)  # fmt: skip
            return replace(st, compute_s=self.cfg.clock() - w0)
        # stopped (or stopping) in front of a blocked path
        if np.isnan(self.blocked_since):
            self.blocked_since = t
        if sig > 1e-6:
            return MonitorStep(
                Action.CONTINUE, "braking", compute_s=self.cfg.clock() - w0, t_collision=t_hit,
                scale=0.0,
            )  # fmt: skip
        if t - self.blocked_since > self.cfg.max_blocked_s:
            return MonitorStep(
                Action.FAIL,
                f"path blocked for {t - self.blocked_since:.1f} s: {rep.reason}",
                compute_s=self.cfg.clock() - w0,
            )
        if t - self.last_attempt < self.cfg.retry_period_s:
            return MonitorStep(
                Action.CONTINUE, "waiting", compute_s=self.cfg.clock() - w0, scale=0.0
            )
        self.last_attempt = t
        res = replan(
            self.model, self.nominal, self.progress, t, self.q_goal, self.rng,
            T_world_root=self.T_world_root, field=self.field, obstacles=self.obstacles,
            config=self.cfg, base=self._problem,
        )  # fmt: skip
        if (
            res.trajectory is None
            or res.command is None
            or t + self.cfg.clock() - w0 > res.t_command
        ):
            return MonitorStep(
                Action.CONTINUE, f"replanning from rest failed: {res.reason or 'too slow'}",
                compute_s=self.cfg.clock() - w0, replan_s=res.wall_s, scale=0.0,
            )  # fmt: skip
        self.nominal = res.trajectory
        self.progress = Progress(res.t_command, 0.0, 0.0, 0.0, 0.0)
        self.stopped_for_path = False
        self.blocked_since = float("nan")
        traj = self._retarget(res.t_command, self.allowed)
        return MonitorStep(
            Action.RESUME, "new plan from rest", traj, res.t_command, self.cfg.clock() - w0,
            res.wall_s, True, scale=self.allowed,
        )  # fmt: skip


def warm_up_monitor(model: RobotModel) -> None:
    """Compile (or load from numba's cache) the kernels of a switch at speed, so that timed
    replans measure planning, not JIT."""
    q0 = (model.lower + model.upper) / 2
    keys = np.linspace(q0, q0 + 0.2, 6)
    time_from_state(keys, 0.1 * (keys[1] - keys[0]), model)
