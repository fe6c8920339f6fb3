"""The KMR iiwa twin's robot description: the MJCF path, its names and its datasheet figures.

Pure Python (no MuJoCo import): planning, navigation and sensors read their limits from here, and
the integration tests check that ``kmr_iiwa.xml`` agrees with these numbers. Sources are listed in
``SOURCES.md`` next to this file; tags like [S2] refer to it. SI units: m, s, rad, N, N·m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from kittingbot.core.records import CameraInfo

ROBOT_XML: Path = Path(__file__).parents[2] / "robots" / "kmr_iiwa" / "kmr_iiwa.xml"
"""The standalone MJCF of the robot (``<mujoco model="kmr_iiwa">``), names as in docs/twin.md."""

BASE_BODY = "base"
BASE_JOINTS: tuple[str, ...] = ("base_x", "base_y", "base_yaw")
"""Planar DoF of the base: slides along world x, y (m), hinge about world z (rad)."""
BASE_ACTUATORS: tuple[str, ...] = ("base_vx", "base_vy", "base_wz")
"""Velocity actuators on ``BASE_JOINTS`` (world-frame joint velocities, m/s and rad/s)."""

ARM_BODIES: tuple[str, ...] = tuple(f"iiwa_link_{i}" for i in range(8))
ARM_JOINTS: tuple[str, ...] = tuple(f"iiwa_joint_{i}" for i in range(1, 8))
ARM_ACTUATORS: tuple[str, ...] = tuple(f"iiwa_act_{i}" for i in range(1, 8))
"""Position actuators on ``ARM_JOINTS`` (ctrl = joint target in rad, gravity compensated)."""

PTU_JOINTS: tuple[str, ...] = ("ptu_pan", "ptu_tilt")
"""Pan (about z) and tilt (about y; positive turns the view down) joints; the actuators share the
names (position servos, ctrl in rad)."""

FLANGE_SITE = "flange"
TCP_SITE = "tcp"
GRIPPER_BODY = "gripper"
GRIPPER_ACTUATOR = "gripper"
FINGER_JOINTS: tuple[str, ...] = ("finger_left", "finger_right")
LASER_SITES: tuple[str, ...] = ("laser_front_left", "laser_rear_right")
KIT_BOXES: tuple[str, ...] = ("kit_box_1", "kit_box_2", "kit_box_3")
KIT_SLOTS: tuple[str, ...] = ("kit_slot_1", "kit_slot_2", "kit_slot_3")

# --------------------------------------------------------------------------- LBR iiwa 14 R820
IIWA14_DATASHEET: tuple[tuple[str, float, float, float], ...] = (
    # joint, range ± (deg), max speed (deg/s), max torque (N·m) — KUKA LBR iiwa 14 R820 [S2]
    ("A1", 170.0, 85.0, 320.0),
    ("A2", 120.0, 85.0, 320.0),
    ("A3", 170.0, 100.0, 176.0),
    ("A4", 120.0, 75.0, 176.0),
    ("A5", 170.0, 130.0, 110.0),
    ("A6", 120.0, 135.0, 40.0),
    ("A7", 175.0, 135.0, 40.0),
)
"""The datasheet table as published (degrees), one row per axis A1…A7."""

IIWA14_BASE_TO_A2 = 0.360
IIWA14_A2_TO_A4 = 0.420
IIWA14_A4_TO_A6 = 0.400
IIWA14_A6_TO_FLANGE = 0.126
"""Kinematics of the iiwa 14 R820 in m [S2]: spherical shoulder (A1-A3) and wrist (A5-A7)."""

ARM_AXES: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.0, 1.0),
    (0.0, 1.0, 0.0),
    (0.0, 0.0, 1.0),
    (0.0, -1.0, 0.0),
    (0.0, 0.0, 1.0),
    (0.0, 1.0, 0.0),
    (0.0, 0.0, 1.0),
)
"""Joint axes in the (parallel at q = 0) link frames, equal to the mounting frame at q = 0."""

ARM_MOUNT_IN_BASE: tuple[float, float, float] = (0.28, 0.0, 0.70)
"""Position (m) of the arm's mounting face (``iiwa_link_0`` frame) in the ``base`` frame; the
mounting frame is parallel to ``base`` (on the centre line toward the front: assumption)."""


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits, one entry per name: lower/upper (rad), max speed (rad/s), torque (N·m).

    MuJoCo has no velocity limit: the sim controller and the planners enforce ``max_speed``.
    """

    names: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    max_speed: tuple[float, ...]
    max_torque: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(self.names)
        for field_name in ("lower", "upper", "max_speed", "max_torque"):
            if len(getattr(self, field_name)) != n:
                raise ValueError(f"JointLimits.{field_name} has not {n} entries")


def _arm_limits() -> JointLimits:
    rows = IIWA14_DATASHEET
    return JointLimits(
        names=ARM_JOINTS,
        lower=tuple(-math.radians(r[1]) for r in rows),
        upper=tuple(math.radians(r[1]) for r in rows),
        max_speed=tuple(math.radians(r[2]) for r in rows),
        max_torque=tuple(r[3] for r in rows),
    )


ARM_LIMITS: JointLimits = _arm_limits()
"""Datasheet limits of ``ARM_JOINTS`` in SI units [S2]."""

PTU_LIMITS = JointLimits(
    names=PTU_JOINTS,
    lower=(-math.radians(170.0), -math.radians(30.0)),
    upper=(math.radians(170.0), math.radians(90.0)),
    max_speed=(1.0, 1.0),
    max_torque=(6.0, 6.0),
)
"""Pan-tilt unit: ±170° pan, −30…+90° tilt (positive = view down), 1 rad/s, 6 N·m (assumptions,
PTU-D46-class unit [S8])."""


# --------------------------------------------------------------------------------- gripper
@dataclass(frozen=True)
class GripperSpec:
    """A parallel-jaw gripper: stroke (m, full opening width), grip force range (N), max opening
    speed (m/s of width), and the TCP's distance from the flange along the approach axis (m)."""

    model: str
    stroke: float
    max_force: float
    min_force: float
    max_speed: float
    tcp_from_flange: float
    mass: float


GRIPPER = GripperSpec(
    model="Schunk WSG 50-110 (after)",
    stroke=0.110,
    max_force=80.0,
    min_force=5.0,
    max_speed=0.42,
    tcp_from_flange=0.154,
    mass=1.2,
)
"""WSG 50-110: 110 mm stroke, 5–80 N, 420 mm/s, 1.2 kg [S4]; TCP 154 mm past the flange (model)."""


# --------------------------------------------------------------------------------- cameras
@dataclass(frozen=True)
class RGBDCameraSpec:
    """A registered RGB-D camera of the twin: MJCF camera name, the body it sits on, intrinsics of
    the registered 640×480 stream, and the depth range (m) in which it returns measurements."""

    name: str
    body: str
    model: str
    info: CameraInfo
    depth_min: float
    depth_max: float


PTSS_CAMERA = RGBDCameraSpec(
    name="ptss_rgbd",
    body="ptu_tilt_link",
    model="Intel RealSense D435 (depth aligned to colour)",
    info=CameraInfo(
        width=640,
        height=480,
        fx=612.405334472656,
        fy=610.648681640625,
        cx=314.25146484375,
        cy=237.777557373047,
    ),
    depth_min=0.3,
    depth_max=3.0,
)
"""PTSS camera: colour intrinsics of a D435 at 640×480 printed by ``rs-enumerate-devices`` [S6a];
ideal depth range 0.3–3 m [S6c]."""

WRIST_CAMERA = RGBDCameraSpec(
    name="wrist_rgbd",
    body="gripper",
    model="Intel RealSense D405",
    info=CameraInfo(width=640, height=480, fx=426.564, fy=426.564, cx=319.5, cy=239.5),
    depth_min=0.07,
    depth_max=0.5,
)
"""Wrist camera: D405 rectified focal length 426.564 px of the 848×480 stream [S6b], cropped to
640×480 with a centred principal point (assumption); ideal range 7–50 cm [S6d]."""


def mujoco_principal_pixel(info: CameraInfo) -> tuple[float, float]:
    """MJCF ``principalpixel`` (px) that renders the principal point at (``cx``, ``cy``).

    Measured on MuJoCo 4.0.1's renderer: with pixel centres at integer coordinates (OpenCV), the
    optical axis lands at ((w − 1)/2 − ppx, (h − 1)/2 − ppy).
    """
    return ((info.width - 1) / 2.0 - info.cx, (info.height - 1) / 2.0 - info.cy)


# ----------------------------------------------------------------------------------- lasers
@dataclass(frozen=True)
class LaserSpec:
    """A planar scanner: field of view centred on the site's x axis (rad), beam spacing (rad),
    range limits (m), range noise σ (m, Gaussian) and scan period (s)."""

    model: str
    fov: float
    angular_resolution: float
    range_min: float
    range_max: float
    range_sigma: float
    scan_period: float

    @property
    def angle_min(self) -> float:
        """Angle (rad) of the first beam about the site's z axis."""
        return -self.fov / 2.0

    @property
    def n_beams(self) -> int:
        """Beams per scan (both ends included)."""
        return round(self.fov / self.angular_resolution) + 1


LASER = LaserSpec(
    model="SICK S300 Expert (after)",
    fov=math.radians(270.0),
    angular_resolution=math.radians(0.5),
    range_min=0.05,
    range_max=30.0,
    range_sigma=0.02,
    scan_period=0.08,
)
"""S300: 270°, 0.5°, 80 ms scan, 30 m distance-measuring range [S5]; range_min and σ = 20 mm are
assumptions (not taken from a datasheet)."""


# ------------------------------------------------------------------------------------- base
@dataclass(frozen=True)
class BaseLimits:
    """Limits of the omnidirectional base in its own frame: speed (m/s, per axis and of the planar
    velocity's norm), yaw rate (rad/s), accelerations (m/s², rad/s²)."""

    max_speed: float
    max_yaw_rate: float
    max_accel: float
    max_yaw_accel: float


BASE_LIMITS = BaseLimits(max_speed=0.8, max_yaw_rate=0.5, max_accel=0.5, max_yaw_accel=0.5)
"""Assumptions (no public KMR iiwa speed datasheet found): under 1 m/s as REFERENCE.md suggests."""

BASE_FOOTPRINT: tuple[float, float] = (1.08, 0.63)
"""Length × width (m) of the base footprint, base top at ``BASE_HEIGHT`` [S1]."""
BASE_HEIGHT = 0.70
ROBOT_MASS = 390.0
"""Total mass (kg) of the model: approximate public KMR iiwa figure [S1]."""

KLT_OUTER: tuple[float, float, float] = (0.297, 0.198, 0.147)
KLT_INNER: tuple[float, float] = (0.243, 0.162)
"""VDA KLT 3147 kit boxes (m): outer length, width, height; inner length, width at the rim [S9]."""
KLT_FLOOR_BELOW_RIM = 0.135
"""Depth (m) of each ``kit_slot_i`` site (inner floor centre) below its box's rim (12 mm floor:
assumption)."""

__all__ = [
    "ARM_ACTUATORS",
    "ARM_AXES",
    "ARM_BODIES",
    "ARM_JOINTS",
    "ARM_LIMITS",
    "ARM_MOUNT_IN_BASE",
    "BASE_ACTUATORS",
    "BASE_BODY",
    "BASE_FOOTPRINT",
    "BASE_HEIGHT",
    "BASE_JOINTS",
    "BASE_LIMITS",
    "FINGER_JOINTS",
    "FLANGE_SITE",
    "GRIPPER",
    "GRIPPER_ACTUATOR",
    "GRIPPER_BODY",
    "IIWA14_A2_TO_A4",
    "IIWA14_A4_TO_A6",
    "IIWA14_A6_TO_FLANGE",
    "IIWA14_BASE_TO_A2",
    "IIWA14_DATASHEET",
    "KIT_BOXES",
    "KIT_SLOTS",
    "KLT_FLOOR_BELOW_RIM",
    "KLT_INNER",
    "KLT_OUTER",
    "LASER",
    "LASER_SITES",
    "PTSS_CAMERA",
    "PTU_JOINTS",
    "PTU_LIMITS",
    "ROBOT_MASS",
    "ROBOT_XML",
    "TCP_SITE",
    "WRIST_CAMERA",
    "BaseLimits",
    "GripperSpec",
    "JointLimits",
    "LaserSpec",
    "RGBDCameraSpec",
    "mujoco_principal_pixel",
]
