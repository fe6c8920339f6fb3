"""VERIFY_GRASP: the fingers stopped on something (an opening above a minimum)."""

from __future__ import annotations

from kittingbot.mission.fsm import MissionState, Outcome
from kittingbot.mission.plan import PickTask
from kittingbot.mission.runner import StepResult
from kittingbot.mission.skills.context import SkillContext


def verify_grasp(ctx: SkillContext, task: PickTask | None, ms: MissionState) -> StepResult:
    """The fingers hold something after the lift."""
    w = ctx.robot.gripper_state().width
    if w < ctx.p.min_held_width:
        ctx.gripper(ctx.open_width(), ctx.p.open_s)
        return StepResult(Outcome.FAILED, f"nothing in the gripper (opening {w * 1e3:.1f} mm)")
    return StepResult(Outcome.OK)
