"""RETURN_PART: put a wrong or unrecognizable part back where it was taken from."""

from __future__ import annotations

from kittingbot.mission.fsm import MissionState, Outcome
from kittingbot.mission.plan import PickTask
from kittingbot.mission.runner import StepResult
from kittingbot.mission.skills.context import SkillContext
from kittingbot.planning import PoseGoal


def return_part(ctx: SkillContext, task: PickTask | None, ms: MissionState) -> StepResult:
    """Put the held part back where it was taken from."""
    mem = ctx.memory(ms)
    if mem.grasp is None:
        return StepResult(Outcome.OK)
    g = mem.grasp
    motion = ctx.motion
    why = motion.move(PoseGoal(g.T_world_lift), held=ctx.held_model())
    if why:
        return StepResult(Outcome.FAILED, f"back over the box: {why}")
    T_release = g.T_world_grasp.copy()
    T_release[2, 3] += ctx.p.place_clearance
    why = motion.move_linear(T_release)
    if why:
        return StepResult(Outcome.FAILED, f"lowering: {why}")
    ctx.gripper(ctx.open_width(), ctx.p.open_s)
    why = motion.move_linear(g.T_world_lift)
    return StepResult(Outcome.FAILED, f"retreat: {why}") if why else StepResult(Outcome.OK)
