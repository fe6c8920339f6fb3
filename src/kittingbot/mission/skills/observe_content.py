"""OBSERVE_CONTENT: move the wrist camera to the observation pose above the box, segment the
content and rank the grasps (the wrist frame joins the known scene)."""

from __future__ import annotations

import numpy as np

from kittingbot.assets.containers import klt, slotted_insert
from kittingbot.mission.fsm import MissionState, Outcome
from kittingbot.mission.plan import PickTask
from kittingbot.mission.runner import StepResult
from kittingbot.mission.skills.context import SkillContext
from kittingbot.mission.skills.events import content_segmented
from kittingbot.perception.grasps import plan_grasps
from kittingbot.perception.observation import observation_pose
from kittingbot.perception.segmentation import SegmentKind, segment_content
from kittingbot.planning import PoseGoal


def observe_content(ctx: SkillContext, task: PickTask | None, ms: MissionState) -> StepResult:
    """Wrist camera above the box; segment the content and rank the grasps."""
    assert task is not None
    mem = ctx.memory(ms)
    assert mem.T_world_box is not None
    c = ctx.scenario.container(task.container)
    model = klt(c.model)
    cam = ctx.wrist_camera
    obs = observation_pose(mem.T_world_box, model, cam.info, cam.depth_max_m)
    why = ctx.motion.move(PoseGoal(obs.T_world_tcp))
    if why:
        return StepResult(Outcome.FAILED, f"to the observation pose: {why}")
    ctx.robot.wait(0.2)
    frame = ctx.robot.rgbd(cam.name)
    kind = SegmentKind.PIPE if task.part_kind == "pipe" else SegmentKind.SUPPORT
    insert = None if c.insert is None else slotted_insert(c.insert.slots, c.insert.pitch_m)
    seg = ctx.charged(segment_content, frame, mem.T_world_box, model, kind, insert)
    res = ctx.charged(plan_grasps, seg, ctx.grasping)
    grasps = tuple(
        g
        for g in res.grasps
        if all(np.linalg.norm(g.T_world_grasp[:3, 3] - r) > ctx.p.skip_radius for r in mem.rejected)
    )
    ctx.events.emit(content_segmented(ctx.robot.now(), seg, grasps))
    if not grasps:
        why = res.detail or "every graspable part was rejected before"
        return StepResult(Outcome.NOTHING_LEFT, f"{task.container}: {why}")
    mem.grasps = grasps
    mem.parts = tuple(seg.segments[g.segment] for g in grasps)
    ctx.motion.sense_scene((ctx.scene_camera.name, cam.name))
    return StepResult(Outcome.OK)
