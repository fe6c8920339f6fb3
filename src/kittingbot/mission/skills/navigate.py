"""NAVIGATE: tuck the arm over the base (planned and monitored), localize at rest, drive to the
container's picking pose and dock at the table (laser localization against the map)."""

from __future__ import annotations

from kittingbot.mission.fsm import MissionState, Outcome
from kittingbot.mission.plan import PickTask
from kittingbot.mission.runner import StepResult
from kittingbot.mission.skills.context import SkillContext
from kittingbot.navigation import picking_pose


def navigate(ctx: SkillContext, task: PickTask | None, ms: MissionState) -> StepResult:
    """Tuck the arm and drive to the picking pose of the task's container."""
    assert task is not None
    ctx.memory(ms)
    why = ctx.tuck()
    if why:
        return StepResult(Outcome.FAILED, f"tucking the arm: {why}")
    goal = picking_pose(ctx.scenario, task.container)
    why = ctx.drive(goal.pose_world, dock=True, approach=goal.approach_base)
    ctx.motion.forget_scene()
    return StepResult(Outcome.FAILED, why) if why else StepResult(Outcome.OK)
