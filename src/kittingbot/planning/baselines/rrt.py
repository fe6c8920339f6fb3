"""OMPL RRTConnect on the planner's collision model, with shortcutting and SMTO's time
parametrization: the sampling-based baseline (the path search is
:func:`~kittingbot.planning.sampling.sampled_keyframes`; its knots are timed through the same
natural cubic spline and TOPP as SMTO's and checked by the same dense and independent checks).

OMPL draws its samples from its own process-wide generator, which its Python bindings cannot
reseed per call: RRTConnect plans are not reproducible from ``rng`` (which is unused).
"""

from __future__ import annotations

import numpy as np

from kittingbot.planning.evaluation import Evaluator
from kittingbot.planning.records import PlanningProblem, PlanResult, PlanStatus, TrajectoryChecker
from kittingbot.planning.sampling import RRTConfig, sampled_keyframes
from kittingbot.planning.smto import _Clock, _endpoint_failure, _finish, _result, _Run
from kittingbot.planning.trajectory import time_parametrize


def solve_rrtconnect(
    problem: PlanningProblem,
    rng: np.random.Generator,
    checker: TrajectoryChecker | None = None,
    config: RRTConfig | None = None,
) -> PlanResult:
    """Plan ``problem`` with OMPL RRTConnect + shortcutting; a :class:`PlanResult` like SMTO's
    (``keyframes`` the spline knots, ``cost`` the joint-space path length in rad, ``iterations``
    (refinements of the resampling, 0)); every failure typed."""
    del rng  # OMPL samples from its own generator (see the module docstring)
    cfg = config if config is not None else RRTConfig()
    clock = _Clock()
    m, pc = problem.model, problem.config
    run = _Run(np.stack([problem.q_start, problem.q_goal]))
    if problem.goal_status is not PlanStatus.SUCCESS:
        return _result(problem, problem.goal_status, problem.goal_reason, clock, run)
    ev = Evaluator(problem, 512)
    if (bad := _endpoint_failure(problem, ev, clock, run)) is not None:
        return bad
    if np.max(np.abs(problem.q_goal - problem.q_start)) < 1e-9:
        run.cost = 0.0
        traj = time_parametrize(problem.q_start[None], m.v_max, m.a_max, m.joint_names)
        return _finish(problem, ev, checker, traj, run, clock)
    found = sampled_keyframes(problem, ev, cfg, cfg.time_budget_s - clock.cpu())
    run.cost, run.it1 = found.length, found.refinements
    if found.keyframes is None:
        status = PlanStatus.NO_VALID_SOLUTION if np.isnan(found.length) else PlanStatus.CHECK_FAILED
        return _result(problem, status, found.reason, clock, run)
    run.keyframes = found.keyframes
    traj = time_parametrize(
        found.keyframes, m.v_max, m.a_max, m.joint_names, per_segment=pc.timing_per_segment
    )
    return _finish(problem, ev, checker, traj, run, clock)
