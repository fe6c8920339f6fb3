"""LOCATE_CONTAINER: point the PTSS at the container's nominal place (the scenario's layout),
detect it (edges → lines → tuples → ICP) and keep the detection closest to that place; the PTSS
frame becomes the arm planner's known scene."""

from __future__ import annotations

import numpy as np

from kittingbot.assets.containers import klt
from kittingbot.execution.arm_executor import look_at
from kittingbot.mission.fsm import MissionState, Outcome
from kittingbot.mission.plan import PickTask
from kittingbot.mission.runner import StepResult
from kittingbot.mission.skills.context import SkillContext
from kittingbot.mission.skills.events import containers_detected
from kittingbot.perception.containers import detect_containers


def locate_container(ctx: SkillContext, task: PickTask | None, ms: MissionState) -> StepResult:
    """Detect the task's container with the PTSS near its nominal place."""
    assert task is not None
    mem = ctx.memory(ms)
    c = ctx.scenario.container(task.container)
    model = klt(c.model)
    nominal = ctx.scenario.T_world_container(task.container)[:3, 3]
    rim = nominal + np.array([0.0, 0.0, model.height])
    look_at(ctx.robot, rim, ctx.T_world_base())
    frame = ctx.robot.rgbd(ctx.scene_camera.name)
    res = ctx.charged(detect_containers, frame, [model], ctx.detector, ctx.rng)
    ctx.events.emit(containers_detected(ctx.robot.now(), res, model))
    near = [
        d
        for d in res.detections
        if np.linalg.norm(d.T_world_box[:2, 3] - rim[:2]) <= ctx.p.detect_max_offset_m
    ]
    if not near:
        why = res.no_detection.message if res.no_detection else "only other boxes were seen"
        return StepResult(Outcome.FAILED, f"{task.container} not found: {why}")
    mem.T_world_box = near[0].T_world_box
    ctx.motion.sense_scene((ctx.scene_camera.name,))
    return StepResult(Outcome.OK)
