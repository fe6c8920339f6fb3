"""PICK: open, move to the pre-grasp (planned), descend straight, close, lift straight; the n-th
attempt of a task takes the n-th ranked grasp."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from kittingbot.assets.parts import SUPPORTS
from kittingbot.execution.arm_motion import ArmMotion
from kittingbot.mission.fsm import MissionState, Outcome
from kittingbot.mission.plan import PickTask
from kittingbot.mission.runner import StepResult
from kittingbot.mission.skills.context import SkillContext
from kittingbot.perception.grasps import Grasp
from kittingbot.perception.segmentation import PartSegment
from kittingbot.planning import PoseGoal

F64 = NDArray[np.float64]


def hang(g: Grasp, part: PartSegment, kind: str) -> float:
    """How far (m) the part reaches below the grasp: to its lowest point seen, or for a support
    to its CAD plate's bottom below its top seen (a support stands in a slot that hides its
    lower part; lowered by what shows, it would be pushed into the compartment's floor and out
    of the fingers)."""
    z = part.points_world[:, 2]
    seen = float(g.T_world_grasp[2, 3] - z.min())
    if kind not in SUPPORTS:
        return seen
    return max(seen, SUPPORTS[kind].plate_height - float(z.max() - g.T_world_grasp[2, 3]))


def straight_moves(motion: ArmMotion, g: Grasp) -> Callable[[F64], str]:
    """The pre-grasp test of a pick: from a pre-grasp configuration the straight approach to
    ``g``'s grasp and the lift from there can be tracked ("" or why not; the lift far out on a
    high shelf stretches the elbow, and one IK branch runs joint 1 into its limit)."""

    def test(q_pre: F64) -> str:
        Q, why = motion.line(q_pre, g.T_world_grasp)
        if why:
            return f"approach from there: {why}"
        why = motion.line(Q[-1], g.T_world_lift)[1]
        return f"lift from there: {why}" if why else ""

    return test


def pick(ctx: SkillContext, task: PickTask | None, ms: MissionState) -> StepResult:
    """Pre-grasp (planned, to an arm configuration from which the straight approach and lift can
    be tracked), straight down, close, straight up — with the next-ranked grasp; a lift with no
    straight-line IK all the same lets go and backs out to the pre-grasp."""
    mem = ctx.memory(ms)
    if not mem.grasps:
        return StepResult(Outcome.FAILED, "no grasp to try")
    motion = ctx.motion
    k = min(ms.used("grasp"), len(mem.grasps) - 1)
    g = mem.grasp = mem.grasps[k]
    part = mem.part = mem.parts[k]
    mem.hang = hang(g, part, task.part_kind if task is not None else "")
    ctx.gripper(g.opening, ctx.p.open_s)
    for raise_m in ctx.p.pregrasp_raises:  # higher on the same approach line
        T_pre = g.T_world_pregrasp.copy()
        T_pre[:3, 3] -= raise_m * g.T_world_grasp[:3, 2]
        why = motion.move(PoseGoal(T_pre, accept=straight_moves(motion, g)))
        if not why.startswith("goal:"):
            break
    if why:
        return StepResult(Outcome.FAILED, f"to the pre-grasp: {why}")
    why = motion.move_linear(g.T_world_grasp)
    if why:
        return StepResult(Outcome.FAILED, f"approach: {why}")
    ctx.gripper(0.0, ctx.p.close_s)
    why = motion.move_linear(g.T_world_lift)
    if why:  # let go and back out the way it came, or the arm stays down in the box
        ctx.gripper(g.opening, ctx.p.open_s)
        back = motion.move_linear(T_pre)
        back = f"; back to the pre-grasp: {back}" if back else ", backed out"
        return StepResult(Outcome.FAILED, f"lift: {why}{back}")
    return StepResult(Outcome.OK)
