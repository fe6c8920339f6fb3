"""Planning models of the robots the project ships (built from their MJCF and datasheets)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from kittingbot.assets.robot import (
    ARM_LIMITS,
    BASE_BODY,
    BASE_JOINTS,
    KIT_SLOTS,
    ROBOT_XML,
    TCP_SITE,
)
from kittingbot.planning.robot_model import JointLimits, RobotModel, load_mjcf, site_pose

IIWA_TIME_TO_MAX_SPEED = 0.5
"""Assumption (no datasheet figure): each iiwa joint reaches its maximum speed in 0.5 s, so
a_max = v_max / 0.5 s (1.5–4.7 rad/s²)."""


def kmr_iiwa_arm(margin: float = 0.01) -> RobotModel:
    """The KMR iiwa's arm from ``kmr_iiwa.xml``: root ``base`` (its planar joints stay outside
    the chain), tip ``tcp``, datasheet speeds and torques, collision spheres inflated by
    ``margin`` m; base, pole, PTU and kit boxes are the model's static shapes."""
    limits = {
        name: JointLimits(v, v / IIWA_TIME_TO_MAX_SPEED, t)
        for name, v, t in zip(
            ARM_LIMITS.names, ARM_LIMITS.max_speed, ARM_LIMITS.max_torque, strict=True
        )
    }
    return load_mjcf(
        ROBOT_XML, BASE_BODY, TCP_SITE, fixed_joints=BASE_JOINTS, limits=limits, margin=margin
    )


def kit_slots_in_base() -> NDArray[np.float64]:
    """Poses (3, 4, 4) of the kit compartments' inner floor centres (``kit_slot_1..3``) in the
    base frame, from the robot's description."""
    return np.stack([site_pose(ROBOT_XML, BASE_BODY, s) for s in KIT_SLOTS])
