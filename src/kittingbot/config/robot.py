"""Robot descriptions: one folder per robot (``robot.yaml`` and the model it names), read by
everything that needs to know the robot — the twin, the sensors, the planners, navigation and
the skills. ``load_robot("kmr_iiwa")`` or ``load_robot(path)`` returns a frozen
:class:`RobotDescription`; bad input raises a one-line InputError naming file, line and field.

Fields follow the scenario's conventions (SI units, the unit in the field name, angles in
degrees in the file with radian properties for code). Names (bodies, joints, sites, cameras,
actuators) are those of the robot's MJCF model.
"""

from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, PrivateAttr, model_validator
from pydantic.types import Strict

from kittingbot.config.schema.fields import F64, Loc, StrictModel, fail
from kittingbot.config.yaml_io import parse_model, read_text
from kittingbot.core.errors import InputError
from kittingbot.core.records import CameraInfo

Text = Annotated[str, Strict(), Field(min_length=1, max_length=200)]
Positive = Annotated[float, Strict(), Field(gt=0.0)]
NonNegative = Annotated[float, Strict(), Field(ge=0.0)]
Vec3 = tuple[float, float, float]

DEFAULT_ROBOT = "kmr_iiwa"
"""The robot of the paper, the default everywhere."""


class BaseSpec(StrictModel):
    """The mobile base: its planar joints and velocity actuators, size and limits."""

    body: Text
    """Body of the base (the root of the arm's chain sits on it)."""
    joints: tuple[Text, Text, Text]
    """Planar joints: slide along world x, slide along world y, hinge about world z."""
    actuators: tuple[Text, Text, Text]
    """Velocity actuators on ``joints`` (world-frame joint velocities, m/s and rad/s)."""
    footprint_m: tuple[Positive, Positive]
    """Length (along the base's x) and width of the footprint, m."""
    height_m: Positive
    """Height of the base's top above the floor, m."""
    mass_kg: Positive
    """Mass of the whole robot, kg."""
    max_speed_mps: Positive
    """Largest planar speed (norm of the velocity in the base frame), m/s."""
    max_yaw_rate_radps: Positive
    """Largest yaw rate, rad/s."""
    max_accel_mps2: Positive
    """Largest planar acceleration, m/s²."""
    max_yaw_accel_radps2: Positive
    """Largest yaw acceleration, rad/s²."""
    odometry: Text
    """Name of the wheel odometry's drift model
    (``kittingbot.sensors.odometry.ODOMETRY_MODELS``)."""


class JointSpec(StrictModel):
    """One arm joint as its datasheet gives it."""

    name: Text
    """Joint name in the model."""
    actuator: Text
    """Position actuator on the joint (ctrl = joint target in rad)."""
    range_deg: tuple[Annotated[float, Strict()], Annotated[float, Strict()]]
    """Lower and upper limit, degrees."""
    max_speed_degps: Positive
    """Largest speed, degrees per second."""
    max_torque_nm: Positive
    """Largest torque, N·m."""

    @model_validator(mode="after")
    def _ordered(self) -> JointSpec:
        if self.range_deg[0] >= self.range_deg[1]:
            fail([(("range_deg",), "the lower limit must be below the upper one")])
        return self


class ArmSpec(StrictModel):
    """The arm: its chain from ``root`` to ``tip``, its joints and named configurations."""

    model: Text
    """Arm model, for people."""
    root: Text
    """Body where the planning chain starts (its own joints stay outside the chain)."""
    tip: Text
    """Site (or body) where the chain ends: the tool centre point."""
    flange: Text
    """Site of the arm's flange."""
    mount_in_base_m: Vec3
    """Position of the arm's mounting frame in the base frame, m (the frame is parallel to it)."""
    bodies: tuple[Text, ...]
    """The arm's link bodies from the mount to the last link."""
    joints: Annotated[tuple[JointSpec, ...], Field(min_length=1, max_length=12)]
    """The chain's joints, root to tip."""
    time_to_max_speed_s: Positive
    """Time each joint takes to reach its largest speed: a_max = v_max / this, s."""
    encoders: Text
    """Name of the joint encoders' model (``kittingbot.sensors.encoders.ENCODER_MODELS``)."""
    poses_deg: dict[Text, tuple[Annotated[float, Strict()], ...]]
    """Named configurations (degrees, one value per joint); ``home`` (start) and ``tuck``
    (driving, inside the footprint) are required."""

    @model_validator(mode="after")
    def _poses(self) -> ArmSpec:
        errors: list[tuple[Loc, str]] = []
        for required in ("home", "tuck"):
            if required not in self.poses_deg:
                errors.append((("poses_deg",), f"the named pose '{required}' is missing"))
        for name, q in self.poses_deg.items():
            if len(q) != len(self.joints):
                errors.append(
                    (("poses_deg", name), f"expected {len(self.joints)} values, got {len(q)}")
                )
                continue
            for i, (v, j) in enumerate(zip(q, self.joints, strict=True)):
                if not j.range_deg[0] <= v <= j.range_deg[1]:
                    errors.append(
                        (
                            ("poses_deg", name, i),
                            f"{v:g}° is outside the range of {j.name} "
                            f"({j.range_deg[0]:g}…{j.range_deg[1]:g}°)",
                        )
                    )
        fail(errors)
        return self

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The joints' names, root to tip."""
        return tuple(j.name for j in self.joints)

    @property
    def actuators(self) -> tuple[str, ...]:
        """The joints' actuators, root to tip."""
        return tuple(j.actuator for j in self.joints)

    @property
    def lower(self) -> F64:
        """Lower limits (n,), rad."""
        return np.radians([j.range_deg[0] for j in self.joints])

    @property
    def upper(self) -> F64:
        """Upper limits (n,), rad."""
        return np.radians([j.range_deg[1] for j in self.joints])

    @property
    def max_speed(self) -> F64:
        """Largest speeds (n,), rad/s."""
        return np.radians([j.max_speed_degps for j in self.joints])

    @property
    def max_accel(self) -> F64:
        """Largest accelerations (n,), rad/s²."""
        return self.max_speed / self.time_to_max_speed_s

    @property
    def max_torque(self) -> F64:
        """Largest torques (n,), N·m."""
        return np.array([j.max_torque_nm for j in self.joints])

    def pose(self, name: str) -> F64:
        """The named configuration (n,), rad."""
        try:
            return np.radians(self.poses_deg[name])
        except KeyError:
            known = ", ".join(self.poses_deg)
            raise InputError(f"the arm has no pose named '{name}' (known: {known})") from None


class GripperSpec(StrictModel):
    """A parallel-jaw gripper."""

    model: Text
    """Gripper model, for people."""
    body: Text
    """Body of the gripper."""
    actuator: Text
    """Actuator of the fingers (ctrl = opening width, m)."""
    finger_joints: tuple[Text, ...]
    """The fingers' joints."""
    stroke_m: Positive
    """Full opening width, m."""
    max_force_n: Positive
    """Largest grip force, N."""
    min_force_n: Positive
    """Smallest grip force, N."""
    max_speed_mps: Positive
    """Largest speed of the opening width, m/s."""
    tcp_from_flange_m: Positive
    """Distance of the TCP from the flange along the approach axis, m."""
    mass_kg: Positive
    """Mass, kg."""


class PtuSpec(StrictModel):
    """The pan-tilt unit carrying the scene camera (actuators share the joints' names)."""

    joints: tuple[Text, Text]
    """Pan (about z) and tilt (about y; positive looks down) joints."""
    range_deg: tuple[tuple[float, float], tuple[float, float]]
    """Lower and upper limit of pan and of tilt, degrees."""
    max_speed_radps: tuple[Positive, Positive]
    """Largest speeds, rad/s."""
    max_torque_nm: tuple[Positive, Positive]
    """Largest torques, N·m."""
    encoders: Text
    """Name of the joint encoders' model (``kittingbot.sensors.encoders.ENCODER_MODELS``)."""

    @property
    def lower(self) -> F64:
        """Lower limits (2,) of pan and tilt, rad."""
        return np.radians([r[0] for r in self.range_deg])

    @property
    def upper(self) -> F64:
        """Upper limits (2,) of pan and tilt, rad."""
        return np.radians([r[1] for r in self.range_deg])


class CameraSpec(StrictModel):
    """A registered RGB-D camera: where it sits, its intrinsics, range and noise model."""

    name: Text
    """Camera name in the model."""
    role: Literal["scene", "wrist"]
    """``scene``: the global view on the pan-tilt unit; ``wrist``: at the gripper."""
    body: Text
    """Body the camera sits on."""
    model: Text
    """Camera model, for people."""
    width: Annotated[int, Strict(), Field(ge=16, le=8192)]
    """Image width, px."""
    height: Annotated[int, Strict(), Field(ge=16, le=8192)]
    """Image height, px."""
    fx: Positive
    """Focal length along x, px."""
    fy: Positive
    """Focal length along y, px."""
    cx: float
    """Principal point x, px (OpenCV convention: pixel centres at integers)."""
    cy: float
    """Principal point y, px."""
    depth_min_m: Positive
    """Nearest measured depth, m."""
    depth_max_m: Positive
    """Farthest measured depth, m."""
    noise: Text
    """Name of the camera's noise model (``kittingbot.sensors.depth_noise.CAMERA_MODELS``)."""

    @property
    def info(self) -> CameraInfo:
        """The intrinsics as a CameraInfo record."""
        return CameraInfo(
            width=self.width, height=self.height, fx=self.fx, fy=self.fy, cx=self.cx, cy=self.cy
        )


class LaserSpec(StrictModel):
    """The planar laser scanners (all of one model)."""

    model: Text
    """Name of the scanner model (``kittingbot.sensors.laser.LASER_MODELS``: geometry, range,
    noise)."""
    sites: Annotated[tuple[Text, ...], Field(min_length=1)]
    """Sites of the scanners (scan plane: the site's xy plane, centred on its x axis)."""


class KitSpec(StrictModel):
    """The kit compartments the robot carries: boxes of one size on the base."""

    boxes: Annotated[tuple[Text, ...], Field(min_length=1)]
    """Bodies of the kit boxes, one compartment each."""
    slots: Annotated[tuple[Text, ...], Field(min_length=1)]
    """Sites at each box's inner floor centre, in the order of ``boxes``."""
    outer_m: tuple[Positive, Positive, Positive]
    """Outer length, width and height of a box, m."""
    inner_m: tuple[Positive, Positive]
    """Inner length and width at the rim, m."""
    floor_below_rim_m: Positive
    """Depth of the inner floor below the rim, m."""

    @model_validator(mode="after")
    def _one_slot_per_box(self) -> KitSpec:
        if len(self.slots) != len(self.boxes):
            fail([(("slots",), f"expected {len(self.boxes)} slots, one per box")])
        return self


class RobotDescription(StrictModel):
    """A robot: its model file and everything the software needs to know of it."""

    name: Annotated[str, Strict(), Field(pattern=r"^[a-z][a-z0-9_]*$", max_length=32)]
    """Short name of the robot."""
    description: Annotated[str, Strict()] = ""
    """One sentence for people."""
    model: Text
    """The MJCF model, relative to the description's folder."""
    base: BaseSpec
    """The mobile base."""
    arm: ArmSpec
    """The arm."""
    gripper: GripperSpec
    """The gripper."""
    ptu: PtuSpec
    """The pan-tilt unit of the scene camera."""
    cameras: Annotated[tuple[CameraSpec, ...], Field(min_length=2)]
    """The RGB-D cameras: one ``scene`` and one ``wrist`` camera."""
    lasers: LaserSpec
    """The laser scanners."""
    kit: KitSpec
    """The kit compartments."""
    _folder: Path = PrivateAttr(default=Path())

    @model_validator(mode="after")
    def _one_camera_per_role(self) -> RobotDescription:
        roles = [c.role for c in self.cameras]
        fail(
            [
                (("cameras",), f"expected exactly one '{role}' camera, got {roles.count(role)}")
                for role in ("scene", "wrist")
                if roles.count(role) != 1
            ]
        )
        return self

    @property
    def folder(self) -> Path:
        """Folder of the description (its model is found there)."""
        return self._folder

    @property
    def model_path(self) -> Path:
        """Path of the MJCF model."""
        return self._folder / self.model

    def camera(self, role: Literal["scene", "wrist"]) -> CameraSpec:
        """The camera with ``role``."""
        return next(c for c in self.cameras if c.role == role)

    @property
    def scene_camera(self) -> CameraSpec:
        """The global-view camera on the pan-tilt unit (the paper's PTSS)."""
        return self.camera("scene")

    @property
    def wrist_camera(self) -> CameraSpec:
        """The camera at the gripper."""
        return self.camera("wrist")


_BUILTIN_PACKAGE = "kittingbot"
_BUILTIN_DIR = "robots"
DESCRIPTION_FILE = "robot.yaml"


def builtin_robots() -> list[str]:
    """Names of the robot descriptions shipped with the package, sorted."""
    folder = resources.files(_BUILTIN_PACKAGE) / _BUILTIN_DIR
    return sorted(
        e.name for e in folder.iterdir() if e.is_dir() and (e / DESCRIPTION_FILE).is_file()
    )


@functools.cache
def _load(folder: Path) -> RobotDescription:
    path = folder / DESCRIPTION_FILE
    robot = parse_model(
        RobotDescription, read_text(path, "robot description"), str(path), "a robot"
    )
    robot._folder = folder
    if not robot.model_path.is_file():
        raise InputError(f"{path}, field 'model': no model file {robot.model_path}")
    return robot


def load_robot(name_or_path: str | Path = DEFAULT_ROBOT) -> RobotDescription:
    """A built-in robot by name (:func:`builtin_robots`) or a description by path (its folder or
    its ``robot.yaml``); loaded once per process."""
    text = str(name_or_path)
    if isinstance(name_or_path, Path) or "/" in text or text.endswith((".yaml", ".yml")):
        path = Path(name_or_path)
        return _load((path.parent if path.suffix in (".yaml", ".yml") else path).resolve())
    if text not in builtin_robots():
        known = ", ".join(builtin_robots())
        raise InputError(f"unknown robot '{text}' (built-in: {known}; or give a path)")
    return _load(Path(str(resources.files(_BUILTIN_PACKAGE) / _BUILTIN_DIR / text)))
