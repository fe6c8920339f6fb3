"""SMTO: stochastic multicriteria trajectory optimization after STOMP (paper §5).

A trajectory is N keyframes in joint space with start and goal fixed. Each iteration samples K
smooth noisy trajectories around the mean, evaluates every transition with the weighted cost
components (each in [0, 1]), and moves the mean by the probability-weighted noise (lower cost →
higher weight), smoothed. The new mean (or the best rollout) is accepted only if it lowers the
cost, so accepted iterations never raise it. Phase 1 uses q_o + q_l + q_c until the first valid
trajectory (restarting through a random via configuration when it stalls, and after a few
restarts trying a sampling-based path as the start of phase 2); phase 2 the full cost
(+ q_d + q_t) while keeping validity, until no improvement, the iteration or the time budget.
Validity is checked on the natural cubic spline through the keyframes — the very curve that is
then timed — densely and with a small margin; the timed trajectory is checked again (and by an
optional independent checker) before a success is returned.

``build_problem`` resolves the goal (for a pose: IK from several seeds plus the end of the tool's
swing from the start; the candidate with the best initial trajectory is kept) and packs the
scene; ``solve`` returns a :class:`PlanResult` with a status and a reason, never raises for a
failure. Baselines can reuse the evaluator and costs (``two_phase=False``; ``make_costs``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from dataclasses import field as dc_field
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from kittingbot.core.records import JointTrajectory
from kittingbot.planning.collision import build_scene
from kittingbot.planning.costs import (
    ConstraintCost,
    CostTerm,
    DurationCost,
    JointLimitCost,
    ObstacleCost,
    RolloutBatch,
    TorqueCost,
)
from kittingbot.planning.distance_field import DistanceField
from kittingbot.planning.dynamics import Payload, inertial_params
from kittingbot.planning.evaluation import Evaluator, config_ok, path_check
from kittingbot.planning.kinematics import (
    fk_tip,
    project_tool_axis,
    solve_ik,
    swing_poses,
    track_poses,
)
from kittingbot.planning.records import (
    CheckReport,
    EndEffectorConstraint,
    HeldPart,
    JointGoal,
    PlanningProblem,
    PlanResult,
    PlanStatus,
    PoseGoal,
    SMTOConfig,
    TrajectoryChecker,
)
from kittingbot.planning.robot_model import PRIM_BOX, Primitives, RobotModel
from kittingbot.planning.sampling import RRTConfig, sampled_keyframes
from kittingbot.planning.trajectory import densify, spline_operators, time_parametrize

F64 = NDArray[np.float64]


# --------------------------------------------------------------------------------------------
# Problem
# --------------------------------------------------------------------------------------------


def build_problem(
    model: RobotModel,
    q_start: F64,
    goal: JointGoal | PoseGoal,
    rng: np.random.Generator | None = None,
    *,
    T_world_root: F64 | None = None,
    field: DistanceField | None = None,
    obstacles: Primitives | None = None,
    constraint: EndEffectorConstraint | None = None,
    payload: Payload | None = None,
    attached_spheres_tip: F64 | None = None,
    held: HeldPart | None = None,
    gravity_world: F64 | None = None,
    config: SMTOConfig | None = None,
) -> PlanningProblem:
    """Pack a planning problem for ``model`` at base pose ``T_world_root`` (default identity).

    The environment is the distance ``field`` (sensor points) and ``obstacles`` (world
    primitives) plus the model's own static shapes; ``attached_spheres_tip`` (A, 4) are spheres
    of a held part in the tip frame. ``held`` gives a held part's spheres, payload and
    constraint in one (instead of those three). A :class:`PoseGoal` is solved by IK (``rng``
    seeds it): of the collision-free, constraint-satisfying solutions the goal's ``accept`` keeps,
    the one closest to the start; if there is none the problem carries the failure
    (``goal_status``).
    """
    if held is not None:
        if constraint is not None or payload is not None or attached_spheres_tip is not None:
            raise ValueError("build_problem takes a held part or its constraint, payload and "
                             "spheres, not both")  # fmt: skip
        constraint, payload, attached_spheres_tip = held.constraint, held.payload, held.spheres_tip
    cfg = config if config is not None else SMTOConfig()
    T0 = np.eye(4) if T_world_root is None else np.asarray(T_world_root, dtype=np.float64)
    q0 = np.asarray(q_start, dtype=np.float64).reshape(-1)
    if q0.shape != (model.dof,):
        raise ValueError(f"q_start has shape {q0.shape}, the model has {model.dof} joints")
    scene = build_scene(
        model, T0, field=field, obstacles=obstacles, attached_spheres_tip=attached_spheres_tip
    )
    g_world = np.array([0.0, 0.0, -9.81]) if gravity_world is None else np.asarray(gravity_world)
    problem = PlanningProblem(
        model=model,
        scene=scene,
        q_start=q0,
        q_goal=q0.copy(),
        constraint=constraint,
        inertia=inertial_params(model, payload),
        gravity_root=T0[:3, :3].T @ g_world,
        config=cfg,
        goal_source="joint",
    )
    if isinstance(goal, JointGoal):
        qg = np.asarray(goal.q, dtype=np.float64).reshape(-1)
        if qg.shape != (model.dof,):
            raise ValueError(f"goal has shape {qg.shape}, the model has {model.dof} joints")
        return replace(problem, q_goal=qg)
    if rng is None:
        raise ValueError("a PoseGoal needs an rng to seed the IK")
    ik = solve_ik(model, goal.T_world_tip, rng, q_seed=q0, T_world_root=T0, n_seeds=goal.n_seeds)
    if not ik.success:
        return replace(
            problem,
            q_goal=ik.q,
            goal_source="ik",
            goal_status=PlanStatus.GOAL_UNREACHABLE,
            goal_reason=(
                f"IK found no solution within the joint limits ({goal.n_seeds}"
                f" seeds; best position error {ik.position_error:.3f} m, "
                f"rotation error {ik.rotation_error:.3f} rad)"
            ),
        )
    ev = Evaluator(problem, 1)
    last = ""

    def goal_ok(q: F64) -> tuple[bool, str]:
        ok, _, why = config_ok(problem, ev, q)
        if ok and goal.accept is not None:
            why = goal.accept(q)
            ok = not why
        return ok, why

    candidates: list[tuple[F64, F64 | None]] = []  # (goal, its initial keyframes or None)
    # the goal reached by following a swing of the tool from the start (same arm branch)
    poses = swing_poses(model, q0, goal.T_world_tip, cfg.n_keyframes, T0)
    Q, ep, er = track_poses(model, q0, poses, T0)
    if ep[-1] < 1e-4 and er[-1] < 1e-3 and goal_ok(Q[-1])[0]:
        Q[0] = q0
        # the followed path is a good start only if it stayed on the swing (no jump)
        candidates.append((Q[-1].copy(), Q if ep.max() < 0.02 and er.max() < 0.05 else None))
    for q in ik.solutions:
        ok, why = goal_ok(q)
        if ok:
            candidates.append((q, None))
            if len(candidates) == goal.n_candidates:
                break
        else:
            last = why
    if candidates:
        q_goal, theta0 = _best_goal(problem, candidates)
        return replace(problem, q_goal=q_goal, goal_source="ik", initial_guess=theta0)
    status = PlanStatus.GOAL_IN_COLLISION if "collision" in last else PlanStatus.GOAL_UNREACHABLE
    return replace(
        problem,
        q_goal=ik.solutions[0].copy(),
        goal_source="ik",
        goal_status=status,
        goal_reason=f"all {ik.solutions.shape[0]} IK solutions are invalid: {last}",
    )


def _best_goal(
    problem: PlanningProblem, candidates: list[tuple[F64, F64 | None]]
) -> tuple[F64, F64 | None]:
    """The (goal, initial keyframes) to plan with: of the candidates whose initial trajectory
    (given, or the straight line projected on the constraint) is already valid the quickest,
    otherwise the one with the lowest phase-1 cost; ties go to the earlier one."""
    if len(candidates) == 1:
        return candidates[0][0].copy(), candidates[0][1]
    cfg = problem.config
    _, B, _, _ = spline_operators(cfg.n_keyframes, cfg.samples_per_segment)
    ev = Evaluator(problem, B.shape[0] * len(candidates))
    thetas = np.stack([
        th if th is not None else initial_keyframes(replace(problem, q_goal=q))
        for q, th in candidates
    ])  # fmt: skip
    phase1, _ = make_costs(problem)
    batch = ev.rollouts(thetas, B, cfg.samples_per_segment)
    c, valid = _Terms(phase1).evaluate(batch)
    order = 1e-6 * np.arange(len(candidates))
    if np.any(valid):  # phase 1 is done for these: the quickest wins
        k = int(np.argmin(np.where(valid, batch.dt.sum(axis=1), np.inf) + order))
    else:
        k = int(np.argmin(c.sum(axis=1) + order))
    return candidates[k][0].copy(), candidates[k][1]


def make_costs(problem: PlanningProblem) -> tuple[list[CostTerm], list[CostTerm]]:
    """The phase-1 (q_o, q_l, q_c) and full (+ q_d, q_t) cost components of a problem."""
    cfg, m, w = problem.config, problem.model, problem.config.weights
    phase1: list[CostTerm] = [
        ObstacleCost(w.obstacle, cfg.safety_distance),
        JointLimitCost(w.joint_limits, m.lower, m.upper, cfg.limit_buffer),
    ]
    if problem.constraint is not None:
        phase1.append(ConstraintCost(w.constraint, problem.constraint))
    dt_line = float(np.max(np.abs(problem.q_goal - problem.q_start) / m.v_max)) / (
        cfg.n_keyframes - 1
    )
    full = [*phase1, DurationCost(w.duration, dt_line), TorqueCost(w.torque, m.tau_max)]
    return phase1, full


# --------------------------------------------------------------------------------------------
# Solver
# --------------------------------------------------------------------------------------------


@lru_cache(maxsize=16)
def _noise_operators(n_keyframes: int) -> tuple[F64, F64]:
    """Cholesky factor (N−2, N−2) of the normalized inverse acceleration metric R⁻¹ (smooth
    noise with unit peak variance) and the smoothing matrix (rows of R⁻¹ normalized to sum 1)."""
    N = n_keyframes
    A = np.zeros((N, N - 2))
    for i in range(N - 2):  # second differences of the interior, ends fixed
        A[i, i] = 1.0
        A[i + 1, i] = -2.0
        A[i + 2, i] = 1.0
    Rinv = np.linalg.inv(A.T @ A)
    L = np.linalg.cholesky(Rinv / np.max(np.diag(Rinv)))
    Msm = Rinv / Rinv.sum(axis=1, keepdims=True)
    return L, Msm


@dataclass
class _Terms:
    terms: list[CostTerm]

    def evaluate(self, batch: RolloutBatch) -> tuple[F64, NDArray[np.bool_]]:
        """Weighted per-transition costs (K, N−1) and validity (K,) of the hard terms."""
        c = np.zeros(batch.dt.shape)
        valid = np.ones(batch.dt.shape[0], bool)
        for t in self.terms:
            if t.weight > 0:
                c += t.weight * t(batch)
            f = t.feasible(batch)
            if f is not None:
                valid &= f
        return c, valid


class _Clock:
    """Wall-clock and CPU time since creation (s)."""

    def __init__(self) -> None:
        self.t0, self.c0 = time.perf_counter(), time.process_time()

    def wall(self) -> float:
        return time.perf_counter() - self.t0

    def cpu(self) -> float:
        return time.process_time() - self.c0


@dataclass
class _Run:
    """What a plan accumulates (turned into a PlanResult at the end)."""

    keyframes: F64
    cost: float = float("nan")
    history: list[float] = dc_field(default_factory=list)
    phases: list[int] = dc_field(default_factory=list)
    restarts: list[int] = dc_field(default_factory=list)
    it1: int = 0
    it2: int = 0
    t_phase1: float = 0.0
    sampled: bool = False


def _result(
    problem: PlanningProblem,
    status: PlanStatus,
    reason: str,
    clock: _Clock,
    run: _Run,
    trajectory: JointTrajectory | None = None,
    clearance: float = float("nan"),
) -> PlanResult:
    return PlanResult(
        status,
        reason,
        trajectory,
        run.keyframes,
        run.cost,
        tuple(run.history),
        tuple(run.phases),
        (run.it1, run.it2),
        clock.wall(),
        run.t_phase1,
        clearance,
        problem.q_goal.copy(),
        clock.cpu(),
        tuple(run.restarts),
        run.sampled,
    )


def initial_keyframes(problem: PlanningProblem, q_via: F64 | None = None) -> F64:
    """The problem's ``initial_guess`` if any (and no ``q_via``), else the straight line in joint
    space (through ``q_via`` if given) with the interior keyframes projected onto the tool-axis
    constraint when the problem has one."""
    N, m = problem.config.n_keyframes, problem.model
    if q_via is None and problem.initial_guess is not None:
        return m.clip(problem.initial_guess.copy())
    if q_via is None:
        theta = np.linspace(problem.q_start, problem.q_goal, N)
    else:
        h = N // 2
        theta = np.concatenate(
            [
                np.linspace(problem.q_start, q_via, h + 1)[:-1],
                np.linspace(q_via, problem.q_goal, N - h),
            ]
        )
    c = problem.constraint
    if c is not None and c.axis_tip is not None and c.axis_world is not None and N > 2:
        theta[1:-1] = project_tool_axis(
            m, theta[1:-1], c.axis_tip, c.axis_world, c.max_angle, problem.scene.T_world_root
        )
    return theta


def _endpoint_failure(
    problem: PlanningProblem, ev: Evaluator, clock: _Clock, run: _Run
) -> PlanResult | None:
    """A typed failure if the start or the goal configuration is invalid, else None."""
    for name, q, st in (
        ("start", problem.q_start, PlanStatus.START_IN_COLLISION),
        ("goal", problem.q_goal, PlanStatus.GOAL_IN_COLLISION),
    ):
        ok, _, why = config_ok(problem, ev, q)
        if not ok:
            status = st if "collision" in why else PlanStatus.INVALID_INPUT
            return _result(problem, status, f"the {name} configuration is {why}", clock, run)
    return None


def solve(
    problem: PlanningProblem, rng: np.random.Generator, checker: TrajectoryChecker | None = None
) -> PlanResult:
    """Optimize, time-parametrize and check a trajectory for ``problem``.

    Success only if the timed trajectory passes the dense sphere check and, when given, the
    independent ``checker``. Every failure is a :class:`PlanResult` with a status and reason.
    Phase 1 restarts through a random via configuration after ``restart_after`` iterations
    without a relative improvement of ``rel_tol``, or ``max_attempt`` iterations in all.
    """
    clock = _Clock()
    m, cfg = problem.model, problem.config
    run = _Run(np.stack([problem.q_start, problem.q_goal]))
    if problem.goal_status is not PlanStatus.SUCCESS:
        return _result(problem, problem.goal_status, problem.goal_reason, clock, run)
    N, K, n = cfg.n_keyframes, cfg.n_rollouts, m.dof
    ev = Evaluator(problem, (K + 1) * ((N - 1) * cfg.samples_per_segment + 1))
    if (bad := _endpoint_failure(problem, ev, clock, run)) is not None:
        return bad
    if np.max(np.abs(problem.q_goal - problem.q_start)) < 1e-9:
        traj = time_parametrize(problem.q_start[None], m.v_max, m.a_max, m.joint_names)
        run.cost = 0.0
        return _finish(problem, ev, checker, traj, run, clock)

    _, B, _, _ = spline_operators(N, cfg.samples_per_segment)
    _, Bf, _, _ = spline_operators(N, cfg.timing_per_segment)
    phase1_terms, full_terms = make_costs(problem)
    L, Msm = _noise_operators(N)
    span = np.minimum(1.0, (m.upper - m.lower) / (2 * np.pi))
    sigma0 = cfg.noise_std * span
    spp = cfg.samples_per_segment

    def fine_ok(th: F64) -> bool:
        return path_check(problem, ev, Bf @ th, with_margin=True)[0]

    def start_phase2(th: F64) -> tuple[_Terms, float]:
        run.t_phase1 = clock.wall()
        terms = _Terms(full_terms)
        c, _ = terms.evaluate(ev.rollouts(th[None], B, spp))
        return terms, float(c.sum())

    theta = initial_keyframes(problem)
    phase = 1 if cfg.two_phase else 2
    terms = _Terms(phase1_terms if phase == 1 else full_terms)
    c, valid = terms.evaluate(ev.rollouts(theta[None], B, spp))
    cost = float(c.sum())
    is_valid = bool(valid[0]) and fine_ok(theta)
    if is_valid and phase == 1:
        phase = 2
        terms, cost = start_phase2(theta)
    run.history.append(cost)
    run.phases.append(phase)
    sigma = sigma0.copy()
    stall = since_restart = attempt = 0
    ref_cost: float | None = None  # phase-2 cost at the last significant improvement
    ref1: float | None = None  # the same in phase 1 (restarts)
    while clock.cpu() < cfg.time_budget_s:
        if phase == 1 and run.it1 >= cfg.max_iters_phase1:
            break
        if phase == 2 and (run.it2 >= cfg.max_iters_phase2 or stall >= cfg.patience):
            break
        if phase == 1:
            run.it1 += 1
        else:
            run.it2 += 1
        eps = (L @ rng.standard_normal((K, N - 2, n))) * sigma  # (K, N-2, n) smooth in time
        roll = np.repeat(theta[None], K, axis=0)
        roll[:, 1:-1] = m.clip(theta[1:-1] + eps)
        eps = roll[:, 1:-1] - theta[1:-1]
        cr, vr = terms.evaluate(ev.rollouts(roll, B, spp))
        S = cr[:, :-1] + cr[:, 1:]  # (K, N-2) cost attributed to each interior keyframe
        lo, hi = S.min(axis=0), S.max(axis=0)
        P = np.exp(-cfg.sensitivity * (S - lo) / np.maximum(hi - lo, 1e-12))
        P /= P.sum(axis=0, keepdims=True)
        cand = theta.copy()
        cand[1:-1] = m.clip(theta[1:-1] + Msm @ np.einsum("ki,kin->in", P, eps))
        cc, vc = terms.evaluate(ev.rollouts(cand[None], B, spp))
        pool = np.concatenate([roll, cand[None]])
        J = np.concatenate([cr.sum(axis=1), cc.sum(axis=1)])
        V = np.concatenate([vr, vc])
        accepted = False
        if phase == 1 and np.any(V):
            for k in np.flatnonzero(V)[np.argsort(J[V])]:
                if fine_ok(pool[k]):
                    theta, phase, is_valid, accepted = pool[k].copy(), 2, True, True
                    terms, cost = start_phase2(theta)
                    sigma = sigma0.copy()
                    break
        elif phase == 1:
            k = int(np.argmin(J))
            if J[k] < cost:
                theta, cost, accepted = pool[k].copy(), float(J[k]), True
        else:
            for k in np.argsort(J):
                if J[k] >= cost:
                    break
                if V[k] and fine_ok(pool[k]):
                    theta, cost, accepted = pool[k].copy(), float(J[k]), True
                    break
        if phase == 2:
            if ref_cost is None or cost < ref_cost * (1 - cfg.rel_tol):
                ref_cost, stall = cost, 0
            else:
                stall += 1
        if not accepted:
            sigma = np.maximum(sigma * cfg.noise_decay, 0.05 * sigma0)
        if phase == 1:
            if ref1 is None or cost < ref1 * (1 - cfg.rel_tol):
                ref1, since_restart = cost, 0
            else:
                since_restart += 1
        attempt += phase == 1
        stalled = since_restart >= cfg.restart_after or attempt >= cfg.max_attempt
        if (
            phase == 1
            and stalled
            and not run.sampled
            and 0 <= cfg.fallback_after_restarts <= len(run.restarts)
        ):
            run.sampled = True
            budget = min(cfg.fallback_time_s, cfg.time_budget_s - clock.cpu())
            found = sampled_keyframes(problem, ev, RRTConfig(time_budget_s=budget), budget)
            if found.keyframes is not None:  # phase 2 from the sampled path's keyframes
                theta = found.keyframes
                N = theta.shape[0]
                _, B, _, _ = spline_operators(N, spp)
                _, Bf, _, _ = spline_operators(N, cfg.timing_per_segment)
                L, Msm = _noise_operators(N)
                phase, is_valid, sigma, stall, ref_cost = 2, True, sigma0.copy(), 0, None
                terms, cost = start_phase2(theta)
                stalled = False
        if phase == 1 and stalled:
            q_via = m.clip(
                (problem.q_start + problem.q_goal) / 2 + rng.normal(0.0, cfg.restart_std, n) * span
            )
            theta = initial_keyframes(problem, q_via)
            c, _ = terms.evaluate(ev.rollouts(theta[None], B, spp))
            cost, sigma, since_restart, ref1 = float(c.sum()), sigma0.copy(), 0, None
            attempt = 0
            run.restarts.append(len(run.history))
        run.history.append(cost)
        run.phases.append(phase)
    run.keyframes, run.cost = theta, cost
    if not is_valid:
        return _result(
            problem,
            PlanStatus.NO_VALID_SOLUTION,
            f"no valid trajectory after {run.it1} iterations and "
            f"{len(run.restarts)} restarts ({clock.wall():.3f} s; cost {cost:.3f})",
            clock,
            run,
        )
    traj = time_parametrize(
        theta, m.v_max, m.a_max, m.joint_names, per_segment=cfg.timing_per_segment
    )
    return _finish(problem, ev, checker, traj, run, clock)


def check_trajectory(
    problem: PlanningProblem, trajectory: JointTrajectory, max_step: float | None = None
) -> CheckReport:
    """Dense check of a timed trajectory with the planner's spheres, limits and constraint
    (no joint moves more than ``max_step`` rad between checked configurations)."""
    step = problem.config.check_step if max_step is None else max_step
    ev = Evaluator(problem, 256)
    ts, qs = densify(trajectory, step)
    ok, clear, i, why = path_check(problem, ev, qs)
    if not ok:
        return CheckReport(False, f"{why} at t = {ts[i]:.3f} s", float(ts[i]), clear)
    return CheckReport(True, "", float("nan"), clear)


def _finish(
    problem: PlanningProblem,
    ev: Evaluator,
    checker: TrajectoryChecker | None,
    traj: JointTrajectory,
    run: _Run,
    clock: _Clock,
) -> PlanResult:
    rep = check_trajectory(problem, traj)
    if rep.ok and checker is not None:
        ext = checker.check(traj)
        if not ext.ok:
            rep = CheckReport(
                False, f"independent check: {ext.reason}", ext.t_first_failure, rep.min_clearance
            )
    if not rep.ok:
        return _result(
            problem, PlanStatus.CHECK_FAILED, rep.reason, clock, run, clearance=rep.min_clearance
        )
    return _result(problem, PlanStatus.SUCCESS, "", clock, run, traj, rep.min_clearance)


def warm_up(model: RobotModel) -> None:
    """Compile (or load from numba's cache) every kernel a plan uses, so that timed plans that
    follow measure planning, not JIT: one small plan past a box and one pose goal with a
    constraint, payload and field, in free space next to the arm."""
    rng = np.random.default_rng(0)
    q0 = (model.lower + model.upper) / 2
    q1 = q0 + 0.3 * (model.upper - model.lower) / 2
    T_tip = fk_tip(model, q1)
    field = DistanceField.around(T_tip[:3, 3] + 2.0, T_tip[:3, 3] + 2.5, 0.1, 0.2)
    field.add_points(T_tip[:3, 3][None] + 2.2)
    T_box = T_tip.copy()
    T_box[:3, 3] += 5.0
    box = Primitives(
        np.array([PRIM_BOX]), T_box[None], np.array([[0.05, 0.05, 0.05]]), ("warm_up",)
    )
    axis = T_tip[:3, 2]
    cons = EndEffectorConstraint(
        axis_tip=np.array([0.0, 0.0, 1.0]), axis_world=axis, max_angle=np.pi
    )
    cfg = SMTOConfig(max_iters_phase1=2, max_iters_phase2=2)
    solve(build_problem(model, q0, JointGoal(q1), obstacles=box, config=cfg), rng)
    solve(
        build_problem(
            model,
            q0,
            PoseGoal(T_tip, n_seeds=2),
            rng,
            field=field,
            constraint=cons,
            payload=Payload.point(1.0),
            config=cfg,
        ),
        rng,
    )
