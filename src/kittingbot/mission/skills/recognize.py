"""RECOGNIZE: the PTSS looks at the gripper (the part turned about the tool axis between views),
the recognizer names the variant from the views' averaged probabilities, median feature distance
and outline (size check); a support must be the task's variant, any other part must come out
"unknown". A wrong or unrecognizable part is put back (RETURN_PART) and its place is skipped by
later grasps; a view blocked by someone in front of the part is waited out, and when every view
stays blocked the step fails and is retried."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from kittingbot.core.records import RGBDFrame
from kittingbot.execution.arm_executor import look_at
from kittingbot.mission.fsm import MissionState, Outcome
from kittingbot.mission.plan import PickTask
from kittingbot.mission.runner import StepResult
from kittingbot.mission.skills.context import SkillContext
from kittingbot.perception.variants.crop import Crop, tcp_pixel, window_depth
from kittingbot.perception.variants.infer import UNKNOWN, VariantPrediction
from kittingbot.planning import JointGoal, PoseGoal, fk_tip

F64 = NDArray[np.float64]

OCCLUDER_M = 0.3
"""m: depth this much nearer to the PTSS than the TCP is something in front of the held part
(the gripper and the part lie within about 0.15 m of the TCP's depth)."""


def occluded_share(frame: RGBDFrame, crop: Crop) -> float:
    """Share of the recognizer's crop window (:func:`window_depth`) whose depth lies more than
    :data:`OCCLUDER_M` in front of the TCP; 0 for a crop that could not be cut."""
    window = window_depth(frame, crop)
    if window is None:
        return 0.0
    return float(np.mean(np.nan_to_num(window, nan=np.inf) < crop.z_tcp - OCCLUDER_M))


def without_occluders(frame: RGBDFrame, z_tcp: float) -> RGBDFrame:
    """``frame`` with its depth more than :data:`OCCLUDER_M` in front of the TCP's depth
    ``z_tcp`` (m) made holes: what stands between the PTSS and the held part (a worker beside
    the robot) is not the part, and holes read as far, like the space around a part in the
    training renders."""
    if not np.isfinite(z_tcp) or z_tcp <= 0.0:
        return frame
    depth = frame.depth.copy()
    depth[depth < z_tcp - OCCLUDER_M] = np.nan
    return replace(frame, depth=depth)


def _summary(pred: VariantPrediction) -> str:
    """One view's answer for the journal: label, class and "none" probabilities, reason."""
    probs = [*zip(pred.classes, pred.probabilities, strict=True), ("none", pred.reject_probability)]
    p = ", ".join(f"{c} {v:.2f}" for c, v in probs)
    return f"{pred.label} ({'; '.join(filter(None, [p, pred.reason]))})"


def recognize(ctx: SkillContext, task: PickTask | None, ms: MissionState) -> StepResult:
    """Show the held part to the PTSS (beside the arm, broad side towards the camera, then turned
    by ``show_turns_deg``); the views' averaged class probabilities must name the task's variant
    (a part that is not a support — the pipe — must come out unknown)."""
    assert task is not None
    mem = ctx.memory(ms)
    motion, held = ctx.motion, ctx.held_model()
    why = motion.move(PoseGoal(show_pose(ctx)), held=held)
    if why:
        return StepResult(Outcome.FAILED, f"to the show pose: {why}")
    T_wb = ctx.T_world_base()
    q_show = motion.q()
    look_at(ctx.robot, fk_tip(ctx.model, q_show, T_wb)[:3, 3], T_wb)
    expected = task.part_kind if task.part_kind in ctx.recognizer.classes else UNKNOWN
    probs: list[F64] = []
    dists: list[float] = []
    shapes: list[NDArray[np.float32]] = []
    said: list[str] = []
    occluded = 0
    for turn in ctx.p.show_turns_deg:
        q = turned(ctx, q_show, np.radians(turn))
        why = motion.move(JointGoal(q), held=held) if turn else ""
        if why:
            said.append(f"{turn:+.0f}°: {why}")
            continue
        T_world_tcp = fk_tip(ctx.model, motion.q(), T_wb)
        pred, blocked = unoccluded_view(ctx, T_world_tcp, expected != UNKNOWN)
        if blocked > ctx.p.max_occluded and pred.label == UNKNOWN:
            said.append(f"{turn:+.0f}°: occluded ({blocked:.0%} of the window in front)")
            occluded += 1
            continue
        said.append(f"{turn:+.0f}°: {_summary(pred)}")
        if pred.crop.ok:
            probs.append(pred.probabilities)
            dists.append(pred.feature_distance)
        if pred.part_shape is not None and pred.part_shape.ok:
            shapes.append(pred.part_shape.vector())
        fused = (
            ctx.recognizer.label_of(
                np.mean(probs, axis=0),
                float(np.median(dists)),
                np.median(shapes, axis=0) if shapes else None,
            )
            if probs
            else UNKNOWN
        )
        if fused == expected:
            return StepResult(Outcome.OK)
    views = "; ".join(said)
    if occluded == len(said):
        return StepResult(Outcome.FAILED, f"views {views}")
    if mem.grasp is not None:
        mem.rejected.append(mem.grasp.T_world_grasp[:3, 3].copy())
    return StepResult(Outcome.WRONG_VARIANT, f"views {views}: not {expected}")


def unoccluded_view(
    ctx: SkillContext, T_world_tcp: F64, support: bool
) -> tuple[VariantPrediction, float]:
    """The recognizer's answer for the latest PTSS frame without what lies in front of the part
    (:func:`without_occluders`) and the share of its crop window that did; taken again each
    second while that share is above ``max_occluded`` and the answer is unknown (the part itself
    may be hidden), for up to ``occlusion_wait_s``. Only for a ``support`` (under 0.2 m long:
    nothing of it lies :data:`OCCLUDER_M` in front of the TCP); a pipe hanging towards the camera
    would count as its own occluder, so for other parts the frame is taken as it is (share 0)."""
    robot = ctx.robot
    if not support:
        frame = robot.rgbd(ctx.scene_camera.name)
        return ctx.charged(ctx.recognizer.recognize, frame, T_world_tcp), 0.0
    waited = 0.0
    while True:
        frame = robot.rgbd(ctx.scene_camera.name)
        clear = without_occluders(frame, tcp_pixel(frame, T_world_tcp)[1])
        pred = ctx.charged(ctx.recognizer.recognize, clear, T_world_tcp)
        blocked = occluded_share(frame, pred.crop)
        if (
            blocked <= ctx.p.max_occluded
            or pred.label != UNKNOWN
            or waited >= ctx.p.occlusion_wait_s
        ):
            return pred, blocked
        robot.wait(1.0)
        waited += 1.0


def turned(ctx: SkillContext, q: F64, turn: float) -> F64:
    """``q`` with joint 7 turned by ``turn`` rad, the other way round if that leaves the joint's
    range (clipped into it if both do)."""
    lo, hi = ctx.model.lower[6], ctx.model.upper[6]
    out = q.copy()
    out[6] = q[6] + turn if lo <= q[6] + turn <= hi else np.clip(q[6] - turn, lo, hi)
    return out


def show_pose(ctx: SkillContext) -> F64:
    """TCP pose (4, 4, world) where the PTSS sees the held part clear of the arm: at
    ``show_tcp_base`` in the base frame, pointing down, the fingers' closing axis (the part's
    broad side) facing the camera."""
    T_wb = ctx.T_world_base()
    p = (T_wb @ np.r_[ctx.p.show_tcp_base, 1.0])[:3]
    eye = ctx.robot.rgbd(ctx.scene_camera.name).T_world_cam[:3, 3]
    y = np.r_[(eye - p)[:2], 0.0]
    y /= np.linalg.norm(y)
    z = np.array([0.0, 0.0, -1.0])
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = np.cross(y, z), y, z, p
    return T
