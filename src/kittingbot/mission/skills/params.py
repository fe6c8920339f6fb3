"""How the mission's skills act: their settings, and the fixed clearances they keep."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from kittingbot.execution.arm_motion import ArmMotionParams


@dataclass(frozen=True)
class SkillParams:
    """How the skills act (SI units, angles in rad unless the name says deg)."""

    tuck_pose: str = "tuck"
    """The robot description's named arm pose while driving (over the base, inside the
    footprint)."""
    nav_time_limit_s: float = 120.0
    """Robot time one drive may take, s."""
    detect_max_offset_m: float = 0.15
    """A detection farther than this (m) from the container's nominal place is another box."""
    grip_force: float = 40.0
    """Grip force, N."""
    close_s: float = 0.8
    """Robot time for the fingers to close, s."""
    open_s: float = 0.5
    """Robot time for the fingers to open, s."""
    min_held_width: float = 0.004
    """An opening (m) below this after closing means the fingers met nothing."""
    place_clearance: float = 0.02
    """The held part's lowest point above the kit floor at release, m."""
    retreat: float = 0.12
    """Straight move up after the release, m."""
    release_width: float | None = None
    """Opening (m) at the kit, default the gripper's full stroke — wide: a part opened on only as
    far as its grasp stays wedged between the fingers."""
    payload_kg: float = 0.6
    """The held part's mass for the planner's torques, kg."""
    held_sphere_tip: tuple[float, float, float, float] = (0.0, 0.0, 0.03, 0.05)
    """The sphere (x, y, z, r m, tip frame) that models any held part between the fingers."""
    held_spacing: float = 0.03
    """Largest spacing (m) of the spheres along a held pipe's fitted cylinders."""
    held_pad: float = 0.015
    """Margin (m) the held pipe's spheres are grown by (its ends sag once lifted)."""
    pregrasp_raises: tuple[float, ...] = (0.0, 0.05)
    """Heights (m) up the approach line at which a pre-grasp is tried: one the arm's coarser
    scene model finds in collision is tried higher (the grasp planner checked the line)."""
    skip_radius: float = 0.04
    """Grasps this close (m) to a part that was put back are not tried again."""
    show_tcp_base: tuple[float, float, float] = (0.55, 0.30, 1.20)
    """Where (m, base frame) the held part is shown to the PTSS."""
    show_turns_deg: tuple[float, ...] = (0.0, 45.0, -45.0)
    """The views of the shown part, each turned about the tool axis (joint 7) by this much from
    the show pose, taken until the views' averaged class probabilities name the task's variant
    (a second look from the same pose would only resample the noise), degrees."""
    max_occluded: float = 0.1
    """A view of a support with more than this share of the crop window in front of the part
    (someone between the PTSS and the gripper) is taken again each second while it reads
    unknown."""
    occlusion_wait_s: float = 10.0
    """Longest wait (s) for such a view to clear."""
    motion: ArmMotionParams = field(default_factory=ArmMotionParams)
    """How the arm moves: planner, monitor (whose clock every skill's compute is charged on),
    straight-line speed, upright limit, escape steps, the known scene's field."""

    def replayable(self) -> SkillParams:
        """These settings for a run that its seed alone decides (a failure replays): compute is
        not charged to the robot and the arm planners stop on iteration budgets
        (:meth:`ArmMotionParams.replayable`)."""
        return replace(self, motion=self.motion.replayable())


FINGER_CLEARANCE_M = 0.03
"""m below the TCP: the wrist camera's points above are the gripper's own fingers."""
RIM_CLEARANCE_M = 0.01
"""m: a held pipe's model (its inflated spheres) above the kit box's rims when carried in."""
LOOK_ABOVE_RIM_M = FINGER_CLEARANCE_M + 0.01
"""m above what the compartment check counts (its ``above_rim`` over the rim): the fingers'
lowest height for the look after the release."""
