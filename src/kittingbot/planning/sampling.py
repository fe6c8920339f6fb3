"""A valid path by OMPL RRTConnect with shortcutting, as keyframes of a valid cubic spline.

OMPL (``ompl`` from PyPI) plans on the planner's collision model; the result is the RRTConnect
baseline's path and SMTO's fallback when its phase 1 stalls.

States are valid when the collision spheres clear the field, the primitives and each other
(by the validity margin SMTO asks of interior points), the joints are inside their limits and
the path constraint (if any) holds. Motions are checked as straight joint-space segments at
``check_step`` rad in one batched call. The solution is shortcut by OMPL's path simplifier and
resampled at equal joint-space arc length; if the spline through the resampled points leaves
the valid set, the resampling is refined before giving up.

OMPL draws its samples from its own process-wide generator, which its Python bindings cannot
reseed per call: these paths are not reproducible from a seed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from kittingbot.planning.evaluation import Evaluator, path_check
from kittingbot.planning.records import PlanningProblem
from kittingbot.planning.trajectory import spline_operators

F64 = NDArray[np.float64]

ou.setLogLevel(ou.LOG_NONE)


@dataclass(frozen=True)
class RRTConfig:
    """Settings of the RRTConnect baseline: ``time_budget_s`` for RRTConnect, then
    ``simplify_budget_s`` for shortcutting; ``range`` the tree extension step in rad (0: OMPL's
    default, 20 % of the space's extent); ``resample_step`` rad the arc-length spacing of the
    spline knots, halved up to ``max_refinements`` times while the spline is invalid."""

    time_budget_s: float = 1.0
    simplify_budget_s: float = 0.2
    range: float = 0.0
    resample_step: float = 0.15
    max_refinements: int = 3

    def __post_init__(self) -> None:
        if self.time_budget_s <= 0 or self.simplify_budget_s < 0 or self.resample_step <= 0:
            raise ValueError("RRTConfig needs time_budget_s > 0, simplify ≥ 0, resample_step > 0")


class _Validity:
    """State and motion validity on the problem's collision model (batched)."""

    def __init__(self, problem: PlanningProblem, ev: Evaluator) -> None:
        self.p, self.ev = problem, ev
        self.step = problem.config.check_step
        self.n = problem.model.dof

    def states_ok(self, q: F64) -> bool:
        """All configurations (M, n) valid with the interior margin (checked between the start
        and the goal, so that the margin is lowered to what they have, as in SMTO)."""
        ends = np.stack([self.p.q_start, self.p.q_goal])
        return path_check(self.p, self.ev, np.concatenate([ends[:1], q, ends[1:]]), True)[0]

    def segment_ok(self, a: F64, b: F64) -> bool:
        """The straight segment a → b valid at ``check_step`` rad."""
        k = max(1, int(np.ceil(np.abs(b - a).max() / self.step)))
        s = np.linspace(0.0, 1.0, k + 1)[:, None]
        return self.states_ok(a + (b - a) * s)


def _to_array(state: ob.State, n: int) -> F64:
    return np.array([state[i] for i in range(n)])


def _resample(path: F64, step: float) -> F64:
    """Points (K, n) on the polyline ``path`` (W, n) at equal arc length (max-norm, ≤ step)."""
    seg = np.abs(np.diff(path, axis=0)).max(axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    k = max(2, int(np.ceil(cum[-1] / step)) + 1)
    s = np.linspace(0.0, cum[-1], k)
    return np.stack([np.interp(s, cum, path[:, j]) for j in range(path.shape[1])], axis=1)


@dataclass(frozen=True)
class SampledPath:
    """Outcome of :func:`sampled_keyframes`: ``keyframes`` (K, n) of a valid spline or None,
    ``reason`` when None, ``length`` rad the shortcut path's joint-space length,
    ``refinements`` of the resampling."""

    keyframes: F64 | None
    reason: str
    length: float = float("nan")
    refinements: int = 0


def sampled_keyframes(
    problem: PlanningProblem, ev: Evaluator, config: RRTConfig, time_s: float
) -> SampledPath:
    """Spline keyframes from start to goal through an RRTConnect path found within ``time_s`` of
    CPU time (then shortcut for ``config.simplify_budget_s``), valid on the problem's dense
    check."""
    m, pc = problem.model, problem.config
    n = m.dof
    val = _Validity(problem, ev)
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for j in range(n):
        bounds.setLow(j, float(m.lower[j]))
        bounds.setHigh(j, float(m.upper[j]))
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: val.states_ok(_to_array(s, n)[None]))

    class _Motion(ob.MotionValidator):
        def checkMotion(self, s1: ob.State, s2: ob.State) -> bool:
            return val.segment_ok(_to_array(s1, n), _to_array(s2, n))

    motion = _Motion(si)  # referenced here: OMPL does not own the Python object
    si.setMotionValidator(motion)
    si.setup()
    start, goal = space.allocState(), space.allocState()
    for j in range(n):
        start[j], goal[j] = float(problem.q_start[j]), float(problem.q_goal[j])
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(start, goal)
    planner = og.RRTConnect(si)
    if config.range > 0:
        planner.setRange(config.range)
    planner.setProblemDefinition(pdef)
    planner.setup()
    c0 = time.process_time()
    status = planner.solve(
        ob.PlannerTerminationCondition(lambda: time.process_time() - c0 > time_s)
    )
    if not pdef.hasExactSolution():
        return SampledPath(None, f"RRTConnect found no path in {time_s:.3f} s ({status})")
    path = pdef.getSolutionPath()
    if config.simplify_budget_s > 0:
        og.PathSimplifier(si).simplify(path, config.simplify_budget_s)
    way = np.stack([_to_array(path.getState(k), n) for k in range(path.getStateCount())])
    length = float(np.linalg.norm(np.diff(way, axis=0), axis=1).sum())
    step = config.resample_step
    for k in range(config.max_refinements + 1):
        theta = _resample(way, step)
        theta[0], theta[-1] = problem.q_start, problem.q_goal
        _, Bf, _, _ = spline_operators(theta.shape[0], pc.timing_per_segment)
        if path_check(problem, ev, Bf @ theta, with_margin=True)[0]:
            return SampledPath(theta, "", length, k)
        step /= 2
    return SampledPath(
        None,
        f"the spline through the shortcut path stays invalid after {config.max_refinements} "
        "refinements of its knots",
        length,
        config.max_refinements,
    )
