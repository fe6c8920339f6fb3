"""Vanilla STOMP (Kalakrishnan et al. 2011) on the planner's collision model: the baseline SMTO is
compared with.

One phase, no acceptance test: each iteration samples K smooth noisy trajectories around the
mean (noise ~ N(0, R⁻¹), R the finite-difference acceleration metric), scores each keyframe by
its state cost (obstacle proximity from the collision spheres, plus the problem's path
constraint if it has one) and a smoothness term, and moves the mean by the probability-weighted
noise projected by M (rows of R⁻¹). Joint limits are kept by clipping. It stops after
``iters_after_valid`` iterations past the first valid trajectory (MoveIt's default: 0) or at the
iteration or time budget. Defaults follow MoveIt 2's STOMP (40 timesteps, 15 rollouts, up to
1000 iterations). The mean is timed and checked exactly as SMTO's (same spline, same time
parametrization, same dense and independent checks).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from kittingbot.planning.costs import ConstraintCost, ObstacleCost
from kittingbot.planning.costs.base import saturate
from kittingbot.planning.evaluation import Evaluator, path_check
from kittingbot.planning.records import PlanningProblem, PlanResult, PlanStatus, TrajectoryChecker
from kittingbot.planning.smto import (
    _Clock,
    _endpoint_failure,
    _finish,
    _noise_operators,
    _result,
    _Run,
)
from kittingbot.planning.trajectory import spline_operators, time_parametrize

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class STOMPConfig:
    """Settings of vanilla STOMP.

    ``n_timesteps`` keyframes N (start and goal included), ``n_rollouts`` K, ``max_iterations``,
    ``iters_after_valid`` iterations run after the first valid mean, ``noise_std`` rad the
    per-joint noise σ (scaled by the joint's range over 2π, capped at 1, as SMTO's),
    ``sensitivity`` h of the exponentiated weighting, ``smoothness_weight`` of the acceleration
    term against the state cost, ``samples_per_segment`` spline points scored per transition,
    ``time_budget_s`` the budget in CPU time of this process. Safety distance, validity margins
    and timing grid come from the problem's :class:`SMTOConfig` (the shared collision model).
    """

    n_timesteps: int = 40
    n_rollouts: int = 15
    max_iterations: int = 1000
    iters_after_valid: int = 0
    noise_std: float = 0.25
    sensitivity: float = 10.0
    smoothness_weight: float = 0.1
    samples_per_segment: int = 1
    time_budget_s: float = 1.0

    def __post_init__(self) -> None:
        if self.n_timesteps < 4 or self.n_rollouts < 2 or self.samples_per_segment < 1:
            raise ValueError(
                "STOMPConfig needs n_timesteps ≥ 4, n_rollouts ≥ 2 and samples_per_segment ≥ 1"
            )
        if self.time_budget_s <= 0 or self.noise_std <= 0 or self.max_iterations < 1:
            raise ValueError(
                "STOMPConfig needs time_budget_s > 0, noise_std > 0 and max_iterations ≥ 1"
            )


def _smoothness(theta: F64, scale: F64) -> F64:
    """Per-interior-keyframe smoothness cost (K, N − 2) in [0, 1): squared second differences
    of keyframes (K, N, n), each joint scaled by ``scale`` (n,) rad."""
    acc = (theta[:, :-2] - 2 * theta[:, 1:-1] + theta[:, 2:]) / scale
    return saturate((acc**2).sum(axis=2), 1.0)


def solve_stomp(
    problem: PlanningProblem,
    rng: np.random.Generator,
    checker: TrajectoryChecker | None = None,
    config: STOMPConfig | None = None,
) -> PlanResult:
    """Plan ``problem`` (built by :func:`~kittingbot.planning.smto.build_problem`) with vanilla
    STOMP; a :class:`PlanResult` like SMTO's (``iterations`` = (iterations, 0), costs are the
    STOMP cost), every failure typed."""
    cfg = config if config is not None else STOMPConfig()
    clock = _Clock()
    m, pc = problem.model, problem.config
    run = _Run(np.stack([problem.q_start, problem.q_goal]))
    if problem.goal_status is not PlanStatus.SUCCESS:
        return _result(problem, problem.goal_status, problem.goal_reason, clock, run)
    N, K, n, spp = cfg.n_timesteps, cfg.n_rollouts, m.dof, cfg.samples_per_segment
    ev = Evaluator(problem, (K + 1) * ((N - 1) * spp + 1))
    if (bad := _endpoint_failure(problem, ev, clock, run)) is not None:
        return bad
    theta = np.linspace(problem.q_start, problem.q_goal, N)
    if np.max(np.abs(problem.q_goal - problem.q_start)) < 1e-9:
        run.keyframes, run.cost = theta[:1], 0.0
        traj = time_parametrize(theta[:1], m.v_max, m.a_max, m.joint_names)
        return _finish(problem, ev, checker, traj, run, clock)
    _, B, _, _ = spline_operators(N, spp)
    _, Bf, _, _ = spline_operators(N, pc.timing_per_segment)
    L, Msm = _noise_operators(N)
    span = np.minimum(1.0, (m.upper - m.lower) / (2 * np.pi))
    sigma = cfg.noise_std * span
    terms: list[ObstacleCost | ConstraintCost] = [ObstacleCost(1.0, pc.safety_distance)]
    if problem.constraint is not None:
        terms.append(ConstraintCost(1.0, problem.constraint))

    def score(th: F64) -> tuple[F64, bool]:
        """Per-interior-keyframe cost (K, N − 2) and whether the first rollout is valid on the
        coarse spline points (collision and constraint)."""
        batch = ev.rollouts(th, B, spp)
        c = np.sum([t(batch) for t in terms], axis=0)
        S = c[:, :-1] + c[:, 1:] + cfg.smoothness_weight * _smoothness(th, sigma)
        feas = [t.feasible(batch) for t in terms]
        return S, all(f is None or bool(f[0]) for f in feas)

    valid_since = -1
    theta_valid: F64 | None = None  # the last mean that passed the validity check
    while True:  # score the mean, stop or update it
        S_mean, coarse_ok = score(theta[None])
        run.history.append(float(S_mean.sum()))
        run.phases.append(1)
        if coarse_ok and path_check(problem, ev, Bf @ theta, with_margin=True)[0]:
            valid_since = run.it1 if valid_since < 0 else valid_since
            theta_valid = theta
            if run.it1 - valid_since >= cfg.iters_after_valid:
                break
        if clock.cpu() >= cfg.time_budget_s or run.it1 >= cfg.max_iterations:
            break
        run.it1 += 1
        eps = (L @ rng.standard_normal((K, N - 2, n))) * sigma
        roll = np.repeat(theta[None], K, axis=0)
        roll[:, 1:-1] = m.clip(theta[1:-1] + eps)
        eps = roll[:, 1:-1] - theta[1:-1]
        S, _ = score(roll)
        lo, hi = S.min(axis=0), S.max(axis=0)
        P = np.exp(-cfg.sensitivity * (S - lo) / np.maximum(hi - lo, 1e-12))
        P /= P.sum(axis=0, keepdims=True)
        theta = theta.copy()
        theta[1:-1] = m.clip(theta[1:-1] + Msm @ np.einsum("ki,kin->in", P, eps))
    run.keyframes = theta if theta_valid is None else theta_valid
    run.cost = run.history[-1] if run.history else float("nan")
    if theta_valid is None:
        return _result(
            problem,
            PlanStatus.NO_VALID_SOLUTION,
            f"STOMP found no valid trajectory in {run.it1} iterations ({clock.wall():.3f} s)",
            clock,
            run,
        )
    traj = time_parametrize(
        theta_valid, m.v_max, m.a_max, m.joint_names, per_segment=pc.timing_per_segment
    )
    return _finish(problem, ev, checker, traj, run, clock)
