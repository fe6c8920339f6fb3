"""DELIVER: tuck the arm and drive the kit back to the start pose (the line side where the kit
is delivered)."""

from __future__ import annotations

from kittingbot.mission.fsm import MissionState, Outcome
from kittingbot.mission.plan import PickTask
from kittingbot.mission.runner import StepResult
from kittingbot.mission.skills.context import SkillContext


def deliver(ctx: SkillContext, task: PickTask | None, ms: MissionState) -> StepResult:
    """Tuck the arm and drive the kit back to the start pose."""
    why = ctx.tuck()
    if why:
        return StepResult(Outcome.FAILED, f"tucking the arm: {why}")
    why = ctx.drive(ctx.start_pose, dock=False)
    return StepResult(Outcome.FAILED, why) if why else StepResult(Outcome.OK)
