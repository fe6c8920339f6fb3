"""A kinematic stand-in for the robot, for unit tests of the layers above execution.

No physics and no rendering: the base integrates its commanded twist exactly, the arm is wherever
its trajectory says, the gripper closes to ``held_width`` (a part of that width is in the fingers)
or to zero. Cameras return an empty frame (all depth NaN) and the lasers see nothing.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from kittingbot.config.robot import RobotDescription, load_robot
from kittingbot.core.errors import SimulationError
from kittingbot.core.records import (
    GripperState,
    JointState,
    JointTrajectory,
    LaserScan,
    Odometry,
    RGBDFrame,
)
from kittingbot.core.transforms import se2_compose
from kittingbot.sensors.laser import laser_model

F64 = NDArray[np.float64]


class FakeRobot:
    """A :class:`~kittingbot.execution.interface.RobotInterface` without a simulator."""

    def __init__(
        self,
        base_pose: F64 | None = None,
        q_arm: F64 | None = None,
        held_width: float | None = None,
        dt: float = 0.01,
        robot: RobotDescription | None = None,
    ) -> None:
        """``robot``: the description of the robot faked (default the default robot's)."""
        self.description = d = robot or load_robot()
        self._cameras = {c.name: c for c in d.cameras}
        self._laser = laser_model(d.lasers.model)
        self._t = 0.0
        self._dt = dt
        self._pose = np.zeros(3) if base_pose is None else np.asarray(base_pose, float).copy()
        self._twist = np.zeros(3)
        n = len(d.arm.joints)
        self._q = np.zeros(n) if q_arm is None else np.asarray(q_arm, float).copy()
        self._traj: JointTrajectory | None = None
        self._t0 = 0.0
        self._width = d.gripper.stroke_m
        self._width_cmd = d.gripper.stroke_m
        self.held_width = held_width
        self._ptu = np.zeros(2)

    def now(self) -> float:
        """Clock in s."""
        return self._t

    def wait(self, seconds: float) -> None:
        """Let time pass: the base moves with its twist, the arm along its trajectory."""
        if not np.isfinite(seconds) or seconds < 0:
            raise SimulationError(f"cannot wait {seconds} s")
        n = int(np.ceil(seconds / self._dt - 1e-9))
        for _ in range(n):
            self._pose = se2_compose(self._pose, self._twist * self._dt)
            self._t += self._dt
        if self._traj is not None:
            self._q = self._traj.sample(self._t - self._t0)[0]
        if self._width_cmd <= 0.0 and self.held_width is not None:
            self._width = self.held_width
        else:
            self._width = self._width_cmd

    def rgbd(self, camera: str) -> RGBDFrame:
        """An empty frame (no returns) with the camera's intrinsics."""
        info = self._cameras[camera].info
        color = np.zeros((info.height, info.width, 3), np.uint8)
        depth = np.full((info.height, info.width), np.nan, np.float32)
        return RGBDFrame(color, depth, info, np.eye(4), self._t, camera)

    def laser_scans(self) -> list[LaserScan]:
        """Scans without returns."""
        p = self._laser
        return [
            LaserScan(
                np.full(p.n_beams, np.nan, np.float32),
                p.angle_min,
                p.resolution_rad,
                p.range_min_m,
                p.range_max_m,
                np.eye(4),
                self._t,
                s,
            )
            for s in self.description.lasers.sites
        ]

    def arm_state(self) -> JointState:
        """Exact arm positions."""
        names = self.description.arm.joint_names
        return JointState(names, self._q.copy(), np.zeros_like(self._q), self._t)

    def odometry(self) -> Odometry:
        """Exact base pose (no drift)."""
        return Odometry(self._pose.copy(), self._twist.copy(), self._t)

    def gripper_state(self) -> GripperState:
        """Opening, and the full grip force while something is held."""
        holding = self._width_cmd <= 0.0 and self.held_width is not None
        return GripperState(
            self._width,
            self.description.gripper.max_force_n if holding else 0.0,
            self._width_cmd <= 0.0,
            self._t,
        )

    def ptu_state(self) -> JointState:
        """Exact pan-tilt angles."""
        return JointState(self.description.ptu.joints, self._ptu.copy(), np.zeros(2), self._t)

    def command_base_velocity(self, twist_base: F64) -> None:
        """Body-frame twist, applied exactly."""
        twist = np.asarray(twist_base, float).reshape(3)
        if not np.all(np.isfinite(twist)):
            raise SimulationError(f"base velocity command is not finite: {twist}")
        self._twist = twist

    def follow_arm_trajectory(self, trajectory: JointTrajectory) -> None:
        """Start a trajectory now; refuses what the twin's controller refuses (NaN, leaving the
        joint ranges, exceeding the joint speeds)."""
        if not np.all(np.isfinite(trajectory.positions)):
            raise SimulationError("arm trajectory is not finite")
        q, arm = trajectory.positions, self.description.arm
        if np.any(q < arm.lower - 1e-6) or np.any(q > arm.upper + 1e-6):
            raise SimulationError("arm trajectory leaves the joint ranges")
        if np.any(np.abs(trajectory.velocities) > arm.max_speed * 1.001 + 1e-9):
            raise SimulationError("arm trajectory exceeds the joint speed limits")
        self._traj, self._t0 = trajectory, self._t

    def hold_arm(self, q: F64) -> None:
        """Jump to ``q``."""
        self._traj, self._q = None, np.asarray(q, float).copy()

    def arm_trajectory_done(self) -> bool:
        """True once the trajectory's duration has elapsed."""
        return self._traj is None or self._t - self._t0 >= self._traj.duration

    def command_gripper(self, width: float, force: float | None = None) -> None:
        """Open to ``width`` m (0 closes)."""
        self._width_cmd = float(np.clip(width, 0.0, self.description.gripper.stroke_m))

    def point_ptu(self, pan: float, tilt: float) -> None:
        """Pan-tilt angles, reached at once."""
        self._ptu = np.array([pan, tilt], float)
