"""The robot interface: what the upper layers may ask of a robot (sim today, hardware tomorrow).

Commands go in, sensor readings come out; nothing here exposes the simulator's ground truth.
Frames: ``T_world_cam`` of a camera frame is the robot's own estimate (its base pose estimate
composed with its kinematics), as on a real robot.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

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

F64 = NDArray[np.float64]


@runtime_checkable
class RobotInterface(Protocol):
    """Commands and sensor readings of a KMR iiwa-like mobile manipulator."""

    def now(self) -> float:
        """Robot clock in s."""
        ...

    def wait(self, seconds: float) -> None:
        """Let ``seconds`` of robot time pass (controllers keep running)."""
        ...

    # sensors
    def rgbd(self, camera: str) -> RGBDFrame:
        """Latest frame of a camera (``"ptss_rgbd"`` or ``"wrist_rgbd"``)."""
        ...

    def laser_scans(self) -> list[LaserScan]:
        """Latest scan of every laser scanner."""
        ...

    def arm_state(self) -> JointState:
        """Arm joint encoders."""
        ...

    def odometry(self) -> Odometry:
        """Base wheel odometry (drifts)."""
        ...

    def gripper_state(self) -> GripperState:
        """Gripper opening and grip force."""
        ...

    # commands
    def command_base_velocity(self, twist_base: F64) -> None:
        """Body-frame base twist (vx, vy m/s, wz rad/s), held until the next command."""
        ...

    def follow_arm_trajectory(self, trajectory: JointTrajectory) -> None:
        """Start executing an arm trajectory now; raises ``SimulationError`` (the controller
        refuses it) if it is not finite, leaves the joint ranges or exceeds the joint speeds."""
        ...

    def hold_arm(self, q: F64) -> None:
        """Servo the arm to a fixed configuration (rad)."""
        ...

    def arm_trajectory_done(self) -> bool:
        """True when no arm trajectory is still executing."""
        ...

    def command_gripper(self, width: float, force: float | None = None) -> None:
        """Move the fingers to an opening ``width`` in m (0 closes) with at most ``force`` N
        (default the gripper's largest)."""
        ...

    def point_ptu(self, pan: float, tilt: float) -> None:
        """Point the pan-tilt unit (rad)."""
        ...

    def ptu_state(self) -> JointState:
        """Pan-tilt joint encoders."""
        ...
