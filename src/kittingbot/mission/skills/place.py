"""PLACE: carry the part upright above the task's kit compartment (payload, attached spheres,
tool-axis constraint), lower it, release, retreat, and look into the compartment with the wrist
camera: only a part seen there counts as kitted (an empty one: pick again)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from kittingbot.core.transforms import invert, rot_z
from kittingbot.execution.arm_executor import depth_points
from kittingbot.mission.fsm import MissionState, Outcome
from kittingbot.mission.plan import PickTask
from kittingbot.mission.runner import StepResult
from kittingbot.mission.skills.context import SkillContext
from kittingbot.mission.skills.params import FINGER_CLEARANCE_M, LOOK_ABOVE_RIM_M, RIM_CLEARANCE_M
from kittingbot.perception.kit_compartment import CompartmentParams, look_into_compartment
from kittingbot.planning import PoseGoal, fk_tip

F64 = NDArray[np.float64]


def place(ctx: SkillContext, task: PickTask | None, ms: MissionState) -> StepResult:
    """Carry the part upright over the compartment, lower it, release it, retreat."""
    assert task is not None
    mem = ctx.memory(ms)
    motion = ctx.motion
    T_wb = ctx.T_world_base()
    T_world_slot = T_wb @ ctx.T_base_slots[task.kit_slot - 1]
    assert mem.grasp is not None
    z_release = T_world_slot[2, 3] + mem.hang + ctx.p.place_clearance
    # a pipe, longer than the compartment, is carried in over the rims
    sph = ctx.pipe_spheres_tip()
    rim = ctx.robot_description.kit.floor_below_rim_m
    over_rims = T_world_slot[2, 3] + rim + ctx.model.margin + RIM_CLEARANCE_M
    z_above = max(
        z_release + ctx.p.retreat,
        over_rims + float(np.max(sph[:, 2] + sph[:, 3], initial=-np.inf)),
    )
    held = ctx.held_model()
    why = ""
    for half_turns in (0, 1):  # the part's two orientations that fit the compartment
        T_goal = place_pose(ctx, T_world_slot, half_turns, z_above)
        why = motion.move(PoseGoal(T_goal), held=held)
        if why:
            why = f"to the kit: {why}"
            continue
        T_down = fk_tip(ctx.model, motion.q(), T_wb)
        T_down[2, 3] = z_release
        why = motion.move_linear(T_down)
        if not why:
            break
        why = f"lowering: {why}"
    if why:
        return StepResult(Outcome.FAILED, why)
    still_held = ctx.robot.gripper_state().width >= ctx.p.min_held_width  # else it slipped out
    ctx.gripper(ctx.release_width, ctx.p.open_s)
    T_up = T_down.copy()
    # up by ``retreat``, and high enough that the fingers are above all the check counts
    # (a pipe rests on the rims, above the floor the release height assumes)
    look = rim + CompartmentParams().above_rim + LOOK_ABOVE_RIM_M
    T_up[2, 3] = max(T_down[2, 3] + ctx.p.retreat, T_world_slot[2, 3] + look)
    why = motion.move_linear(T_up)
    if why:  # the part is out of the gripper: a planned move up, not a second place
        why = motion.move(PoseGoal(T_up))
    if why:
        return StepResult(Outcome.FAILED, f"retreat: {why}")
    res = check_compartment(ctx, T_world_slot)
    if not still_held and res.outcome is Outcome.OK:
        return StepResult(Outcome.OK, "slipped out before the release, but in the compartment")
    return res


def check_compartment(ctx: SkillContext, T_world_slot: F64) -> StepResult:
    """Look into the compartment with the wrist camera after the release: a part is kitted only
    if it is seen there; an empty compartment means it was lost (pick again)."""
    ctx.robot.wait(0.2)
    pts = depth_points(ctx.robot, ctx.wrist_camera.name)
    kit = ctx.robot_description.kit
    z_tcp = fk_tip(ctx.model, ctx.motion.q(), ctx.T_world_base())[2, 3] - T_world_slot[2, 3]
    view = ctx.charged(
        look_into_compartment, pts, T_world_slot, kit.inner_m, kit.floor_below_rim_m,
        z_tcp - FINGER_CLEARANCE_M,
    )  # fmt: skip
    if not view.in_view:
        return StepResult(Outcome.OK, f"placed, not verified: {view.seen} points in view")
    if not view.occupied:
        return StepResult(
            Outcome.PART_LOST,
            f"released, but the compartment looks empty ({view.content} points in it)",
        )
    return StepResult(Outcome.OK)


def place_pose(ctx: SkillContext, T_world_slot: F64, half_turns: int, z: float) -> F64:
    """TCP pose over the compartment for the held part: its orientation relative to the container
    at the grasp mapped onto the kit box, turned about the vertical so that the part's long
    horizontal axis (its segment's first principal axis) lies along the compartment's long side
    (x; a 165 mm support does not fit across the 162 mm), and by ``half_turns`` × 180° (its two
    ways round); the part's centroid over the compartment's centre, the TCP at height ``z``."""
    mem = ctx.mem
    assert mem.T_world_box is not None and mem.grasp is not None and mem.part is not None
    T_tcp = mem.grasp.T_world_grasp
    T_box_tcp = invert(mem.T_world_box) @ T_tcp
    a = mem.T_world_box[:3, :3].T @ mem.part.axes_world[:, 0]  # in the container frame
    turn = half_turns * np.pi - np.arctan2(a[1], a[0])
    T_slot_frame = T_world_slot.copy()
    T_slot_frame[:3, :3] = T_world_slot[:3, :3] @ rot_z(turn)
    T = T_slot_frame @ T_box_tcp
    to_centroid = T[:3, :3] @ (T_tcp[:3, :3].T @ (mem.part.centroid_world - T_tcp[:3, 3]))
    T[:3, 3] = np.r_[T_world_slot[:2, 3] - to_centroid[:2], z]
    return T
