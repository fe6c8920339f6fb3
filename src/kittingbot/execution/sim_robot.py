"""The RobotInterface on the twin: commands go to the sim's controllers, readings come from its
sensor models. The clock only advances through :meth:`SimRobot.wait` — callers charge their own
compute time to it (the robot waits while it thinks)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from kittingbot.core.errors import SimulationError
from kittingbot.core.records import (
    GripperState,
    JointState,
    JointTrajectory,
    LaserScan,
    Odometry,
    RGBDFrame,
)
from kittingbot.core.transforms import invert, se2_to_T
from kittingbot.sim.simulation import Simulation

F64 = NDArray[np.float64]


class SimRobot:
    """A :class:`~kittingbot.execution.interface.RobotInterface` backed by a :class:`Simulation`.

    Camera frames carry the robot's own estimate of ``T_world_cam``: its base pose estimate
    (``base_pose_estimate``, default the wheel odometry; a localizer can be plugged in) composed
    with the camera's pose on the base from the kinematics — never the base's true pose.
    """

    def __init__(
        self, sim: Simulation, base_pose_estimate: Callable[[], F64] | None = None
    ) -> None:
        self.sim = sim
        self.base_pose_estimate = base_pose_estimate or (lambda: self.sim.odometry().pose)

    def now(self) -> float:
        """Sim clock in s."""
        return self.sim.time

    def wait(self, seconds: float) -> None:
        """Advance the twin by ``seconds``."""
        self.sim.step(seconds)

    def rgbd(self, camera: str) -> RGBDFrame:
        """Current frame of ``camera`` (through its noise model), posed by the robot's estimate."""
        frame = self.sim.rgbd(camera)
        T_base_cam = invert(self.sim.T_world_base()) @ frame.T_world_cam  # = forward kinematics
        T_world_cam = se2_to_T(*self.base_pose_estimate()) @ T_base_cam
        return replace(frame, T_world_cam=T_world_cam)

    def laser_scans(self) -> list[LaserScan]:
        """Current scan of each laser scanner."""
        return self.sim.laser_scans()

    def arm_state(self) -> JointState:
        """Arm encoders."""
        return self.sim.arm_state()

    def odometry(self) -> Odometry:
        """Wheel odometry."""
        return self.sim.odometry()

    def gripper_state(self) -> GripperState:
        """Gripper opening and force."""
        return self.sim.gripper_state()

    def ptu_state(self) -> JointState:
        """Pan-tilt encoders."""
        return self.sim.ptu_state()

    def command_base_velocity(self, twist_base: F64) -> None:
        """Body-frame base twist (vx, vy, wz)."""
        self.sim.base.set_command(twist_base)

    def follow_arm_trajectory(self, trajectory: JointTrajectory) -> None:
        """Execute an arm trajectory from now."""
        self.sim.arm.follow(trajectory, self.sim.time)

    def hold_arm(self, q: F64) -> None:
        """Servo the arm to ``q`` (rad)."""
        self.sim.arm.hold(q)

    def arm_trajectory_done(self) -> bool:
        """True when the arm has finished its trajectory."""
        return self.sim.arm.done(self.sim.time)

    def command_gripper(self, width: float, force: float | None = None) -> None:
        """Fingers to ``width`` m (0 closes) with at most ``force`` N of grip force (default the
        gripper's largest)."""
        g = self.sim.robot.gripper
        force = g.max_force_n if force is None else force
        if not g.min_force_n <= force <= g.max_force_n:
            raise SimulationError(
                f"grip force {force} N is outside {g.min_force_n}–{g.max_force_n} N"
            )
        self.sim.set_grip_force(force)
        self.sim.gripper.set_target(np.array([width]))

    def point_ptu(self, pan: float, tilt: float) -> None:
        """Pan-tilt targets in rad."""
        self.sim.ptu.set_target(np.array([pan, tilt]))
