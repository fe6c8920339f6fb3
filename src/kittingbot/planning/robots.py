"""Planning models of a robot from its description (the arm's chain in the MJCF model, the
datasheet speeds, accelerations and torques, the kit compartments)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from kittingbot.config.robot import RobotDescription
from kittingbot.planning.robot_model import JointLimits, RobotModel, load_mjcf, site_pose


def arm_model(robot: RobotDescription, margin: float = 0.01) -> RobotModel:
    """The robot's arm from its MJCF model: root and tip as the description names them (the
    base's planar joints stay outside the chain), the datasheet speeds, accelerations and
    torques, collision spheres inflated by ``margin`` m; the base and what is mounted on it (pole,
    PTU, kit boxes) are the model's static shapes."""
    arm = robot.arm
    limits = {
        name: JointLimits(float(v), float(a), float(t))
        for name, v, a, t in zip(
            arm.joint_names, arm.max_speed, arm.max_accel, arm.max_torque, strict=True
        )
    }
    return load_mjcf(
        robot.model_path,
        arm.root,
        arm.tip,
        fixed_joints=robot.base.joints,
        limits=limits,
        margin=margin,
    )


def kit_slots_in_base(robot: RobotDescription) -> NDArray[np.float64]:
    """Poses (k, 4, 4) of the kit compartments' inner floor centres in the base frame, from the
    robot's MJCF model (the description's ``kit.slots``)."""
    return np.stack([site_pose(robot.model_path, robot.base.body, s) for s in robot.kit.slots])
