"""A :class:`~kittingbot.execution.interface.RobotInterface` that records every reading and command
passing through it (:class:`~kittingbot.io.mission_recorder.MissionRecorder`) and changes none:
the robot underneath sees the same calls in the same order, so a recorded mission is the mission.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from kittingbot.core.records import (
    GripperState,
    JointState,
    JointTrajectory,
    LaserScan,
    Odometry,
    RGBDFrame,
)
from kittingbot.core.transforms import invert, se2_to_T
from kittingbot.execution.interface import RobotInterface
from kittingbot.io.mission_recorder import (
    TOPIC_ARM_STATES,
    TOPIC_ARM_TRAJECTORY,
    TOPIC_GRIPPER_COMMAND,
    TOPIC_PTU_COMMAND,
    TOPIC_PTU_STATES,
    MissionRecorder,
)

F64 = NDArray[np.float64]


class RecordingRobot:
    """``robot`` with every reading and command written to ``recorder``.

    ``pose_estimate`` (x, y, yaw in the map, the robot's own localization; optional) poses the
    odometry frame in the map and the PTSS on the base. ``laser_period`` s between scans.
    """

    def __init__(
        self,
        robot: RobotInterface,
        recorder: MissionRecorder,
        pose_estimate: Callable[[], F64] | None = None,
        laser_period: float = 0.08,
    ) -> None:
        self.robot = robot
        self.recorder = recorder
        self.pose_estimate = pose_estimate
        self.laser_period = laser_period

    def now(self) -> float:
        """Robot clock in s."""
        return self.robot.now()

    def wait(self, seconds: float) -> None:
        """Let ``seconds`` of robot time pass."""
        self.robot.wait(seconds)

    def rgbd(self, camera: str) -> RGBDFrame:
        """The camera's frame, recorded."""
        frame = self.robot.rgbd(camera)
        T_base_cam = None
        if self.pose_estimate is not None:
            T_base_cam = invert(se2_to_T(*self.pose_estimate())) @ frame.T_world_cam
        self.recorder.camera(frame, T_base_cam)
        return frame

    def laser_scans(self) -> list[LaserScan]:
        """Every scanner's scan, recorded."""
        scans = self.robot.laser_scans()
        self.recorder.scans(scans, self.laser_period)
        return scans

    def arm_state(self) -> JointState:
        """Arm encoders, recorded."""
        js = self.robot.arm_state()
        self.recorder.joints(TOPIC_ARM_STATES, js)
        return js

    def odometry(self) -> Odometry:
        """Wheel odometry, recorded."""
        odom = self.robot.odometry()
        est = None if self.pose_estimate is None else self.pose_estimate()
        self.recorder.odometry(odom, est)
        return odom

    def gripper_state(self) -> GripperState:
        """Gripper reading, recorded."""
        g = self.robot.gripper_state()
        fingers = self.recorder.robot.gripper.finger_joints
        self.recorder.gripper(g, (fingers[0], fingers[1]))
        return g

    def ptu_state(self) -> JointState:
        """Pan-tilt encoders, recorded."""
        js = self.robot.ptu_state()
        self.recorder.joints(TOPIC_PTU_STATES, js)
        return js

    def command_base_velocity(self, twist_base: F64) -> None:
        """Base twist command, recorded."""
        self.recorder.base_command(twist_base)
        self.robot.command_base_velocity(twist_base)

    def follow_arm_trajectory(self, trajectory: JointTrajectory) -> None:
        """Arm trajectory, recorded (also when the controller refuses it)."""
        self.recorder.arm_command(trajectory)
        self.robot.follow_arm_trajectory(trajectory)

    def hold_arm(self, q: F64) -> None:
        """Arm hold target, recorded as a one-point trajectory."""
        self.recorder.point_command(TOPIC_ARM_TRAJECTORY, self.recorder.robot.arm.joint_names, q)
        self.robot.hold_arm(q)

    def arm_trajectory_done(self) -> bool:
        """True when no arm trajectory is still executing."""
        return self.robot.arm_trajectory_done()

    def command_gripper(self, width: float, force: float | None = None) -> None:
        """Finger command, recorded as both fingers' targets (half the width each) and force
        (default the gripper's largest)."""
        g = self.recorder.robot.gripper
        half = np.full(len(g.finger_joints), width / 2.0)
        f = g.max_force_n if force is None else force
        self.recorder.point_command(TOPIC_GRIPPER_COMMAND, g.finger_joints, half, f)
        self.robot.command_gripper(width, force)

    def point_ptu(self, pan: float, tilt: float) -> None:
        """Pan-tilt target, recorded."""
        joints = self.recorder.robot.ptu.joints
        self.recorder.point_command(TOPIC_PTU_COMMAND, joints, np.array([pan, tilt]))
        self.robot.point_ptu(pan, tilt)
