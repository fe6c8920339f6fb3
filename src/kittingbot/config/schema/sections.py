"""The sections of a scenario file: room, tables, containers and their parts, robot, kit, people,
sensors and physics."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from pydantic import Field, field_validator, model_validator
from pydantic.types import Strict

from kittingbot.config.robot import DEFAULT_ROBOT, RobotDescription, load_robot
from kittingbot.config.schema.constants import KLT_MODELS, KLT_NAMES, KltSize
from kittingbot.config.schema.fields import (
    EPS,
    F64,
    Degrees,
    Loc,
    Metres,
    Name,
    PartKind,
    StrictModel,
    Vec2,
    fail,
)
from kittingbot.config.schema.geometry import PlanarRect, fmt_m
from kittingbot.core.errors import InputError
from kittingbot.core.transforms import se2_to_T


class Room(StrictModel):
    """The supermarket room: a walled rectangle centred on the world origin."""

    size_m: tuple[
        Annotated[float, Strict(), Field(ge=2.0, le=100.0)],
        Annotated[float, Strict(), Field(ge=2.0, le=100.0)],
    ]
    """Interior extent (x, y) in m; the interior spans ±size_m / 2 about the origin."""
    wall_height_m: Annotated[float, Strict(), Field(gt=0.0, le=10.0)] = 2.0
    """Height of the walls in m."""
    wall_thickness_m: Annotated[float, Strict(), Field(gt=0.0, le=1.0)] = 0.1
    """Thickness of the walls in m (they stand outside the interior)."""

    def rect(self) -> PlanarRect:
        """The footprint in the world plane."""
        return PlanarRect(np.zeros(2), 0.0, np.asarray(self.size_m) / 2.0)


class Table(StrictModel):
    """A table the containers stand on."""

    name: Name
    """Unique name (lower-case letters, digits, '_')."""
    centre_m: Vec2
    """Centre (x, y) of the table in the world frame, m."""
    yaw_deg: Degrees = 0.0
    """Angle of the table's length axis from world x, counter-clockwise, degrees."""
    size_m: tuple[
        Annotated[float, Strict(), Field(ge=0.2, le=5.0)],
        Annotated[float, Strict(), Field(ge=0.2, le=5.0)],
        Annotated[float, Strict(), Field(ge=0.3, le=1.5)],
    ]
    """Length (along the table's x), width and height of the top surface above the floor, m."""

    @property
    def yaw(self) -> float:
        """Yaw in rad."""
        return math.radians(self.yaw_deg)

    @property
    def T_world_table(self) -> F64:
        """Pose (4, 4) of the table frame (top surface centre, x along the length) in world."""
        return se2_to_T(self.centre_m[0], self.centre_m[1], self.yaw, self.size_m[2])

    def rect(self) -> PlanarRect:
        """The footprint in the world plane."""
        return PlanarRect(np.asarray(self.centre_m), self.yaw, np.asarray(self.size_m[:2]) / 2.0)


@dataclass(frozen=True)
class PlacementNoise:
    """One draw of a container's placement noise in the table frame: dx, dy in m, dyaw in rad."""

    dx_m: float
    dy_m: float
    dyaw: float


class Jitter(StrictModel):
    """Per-seed random placement of a container about its nominal pose (people place boxes by hand).

    Offsets are uniform in [-position_m, position_m] along each table axis, the yaw uniform in
    [-yaw_deg, yaw_deg]; the fit checks hold for every draw.
    """

    position_m: Annotated[float, Strict(), Field(ge=0.0, le=0.2)] = 0.0
    """Bound of the offset noise along each table axis, m."""
    yaw_deg: Annotated[float, Strict(), Field(ge=0.0, le=30.0)] = 0.0
    """Bound of the yaw noise, degrees."""

    def sample(self, rng: np.random.Generator) -> PlacementNoise:
        """One draw of the placement noise (consumes three uniform numbers of ``rng``)."""
        dx, dy, dyaw = rng.uniform(-1.0, 1.0, size=3)
        return PlacementNoise(
            dx_m=float(dx * self.position_m),
            dy_m=float(dy * self.position_m),
            dyaw=float(dyaw * math.radians(self.yaw_deg)),
        )

    def bound_m(self, half_extents_m: tuple[float, float]) -> float:
        """Largest displacement in m of any point of a footprint with these half extents.

        The offset moves a point by at most √2·position_m, the rotation by at most 2·r·sin(yaw/2)
        with r the footprint's half diagonal.
        """
        r = math.hypot(*half_extents_m)
        return math.sqrt(2.0) * self.position_m + 2.0 * r * math.sin(math.radians(self.yaw_deg) / 2)


class PartLot(StrictModel):
    """The parts in a container: one kind, ``count`` pieces."""

    kind: PartKind
    """Part kind: es1, es2 (engine supports) or pipe (engine pipe)."""
    count: Annotated[int, Strict(), Field(ge=0, le=50)]
    """Number of parts in the container at the start."""


class Insert(StrictModel):
    """A slotted insert holding engine supports upright; the slots lie across the container's width
    at ``pitch_m`` along its length, centred (``kittingbot.assets.containers.SlotInsert``)."""

    slots: Annotated[int, Strict(), Field(ge=1, le=30)]
    """Number of slots."""
    pitch_m: Annotated[float, Strict(), Field(gt=0.0, le=0.3)]
    """Distance between neighbouring slots, m."""


class Container(StrictModel):
    """A KLT container with parts, standing on a table."""

    name: Name
    """Unique name; the twin's body is ``container_<name>``."""
    model: Annotated[str, Strict()]
    """KLT model, one of KLT_NAMES (e.g. 'RL-KLT 6147')."""
    table: Name
    """Name of the table it stands on."""
    offset_m: Vec2 = (0.0, 0.0)
    """Centre (x, y) of the container in the table frame, m."""
    yaw_deg: Degrees = 0.0
    """Angle of the container's length axis from the table's x axis, degrees."""
    part: PartLot
    """The parts it holds."""
    insert: Insert | None = None
    """Slotted insert: required for engine supports, refused for pipes (they lie loose)."""
    jitter: Jitter = Jitter()
    """Random placement noise per seed; default none."""

    @field_validator("model")
    @classmethod
    def _known_model(cls, value: str) -> str:
        if value not in KLT_MODELS:
            raise ValueError(f"unknown KLT model '{value}' (known: {', '.join(KLT_NAMES)})")
        return value

    @model_validator(mode="after")
    def _insert_fits(self) -> Container:
        errors: list[tuple[Loc, str]] = []
        if self.insert is None and self.part.kind != "pipe":
            errors.append(
                (
                    ("insert",),
                    "engine supports stand in a slotted insert: add insert: {slots, pitch_m}",
                )
            )
        if self.insert is not None:
            inner_length = KLT_MODELS[self.model].inner_m[0]
            if self.part.kind == "pipe":
                errors.append((("insert",), "pipes lie loose in their container: no insert"))
            elif self.part.count > self.insert.slots:
                errors.append(
                    (
                        ("part", "count"),
                        f"{self.part.count} parts need more than the "
                        f"{self.insert.slots} slots of the insert",
                    )
                )
            span = self.insert.slots * self.insert.pitch_m  # each slot with its share of blocks
            if span > inner_length + EPS:
                errors.append(
                    (
                        ("insert", "pitch_m"),
                        f"{self.insert.slots} slots at {self.insert.pitch_m} m "
                        f"need {fmt_m(span)}, longer than the {fmt_m(inner_length)} inside a "
                        f"{self.model}",
                    )
                )
        fail(errors)
        return self

    @property
    def yaw(self) -> float:
        """Yaw in the table frame, rad."""
        return math.radians(self.yaw_deg)

    @property
    def size(self) -> KltSize:
        """Outer and inner dimensions of the KLT model, m."""
        return KLT_MODELS[self.model]


class BasePose(StrictModel):
    """A planar pose of the robot base in the world frame."""

    x_m: Metres = 0.0
    """x of the footprint centre, m."""
    y_m: Metres = 0.0
    """y of the footprint centre, m."""
    yaw_deg: Degrees = 0.0
    """Heading of the base's x (forward) axis from world x, degrees."""

    @property
    def yaw(self) -> float:
        """Heading in rad."""
        return math.radians(self.yaw_deg)

    @property
    def pose(self) -> F64:
        """(x, y, yaw) in m, m, rad, shape (3,)."""
        return np.array([self.x_m, self.y_m, self.yaw])


class Ptu(StrictModel):
    """Initial pan-tilt unit joint angles (within the robot description's ranges)."""

    pan_deg: Degrees = 0.0
    """Pan angle about the pole (z up), degrees; 0 looks along the base's x."""
    tilt_deg: Degrees = 0.0
    """Tilt angle, degrees; 0 looks level, positive looks down."""


class Robot(StrictModel):
    """The robot (a built-in description by name, or a description's folder or ``robot.yaml``
    by path) and its initial state."""

    name: Annotated[str, Strict(), Field(min_length=1, max_length=500)] = DEFAULT_ROBOT
    """The robot description: a built-in robot (``kmr_iiwa``) or a path to one."""
    start: BasePose = BasePose()
    """Start pose of the base; default the room centre, facing +x."""
    arm_deg: tuple[Metres, ...] | None = None
    """Joint angles of the arm in degrees, within the description's ranges; default its ``home``
    pose."""
    ptu: Ptu = Ptu()
    """Initial pan and tilt; default (0, 0)."""

    @model_validator(mode="after")
    def _within_the_description(self) -> Robot:
        try:
            robot = self.description
        except InputError as e:
            fail([(("name",), str(e))])
        joints = robot.arm.joints
        errors: list[tuple[Loc, str]] = []
        if self.arm_deg is not None and len(self.arm_deg) != len(joints):
            errors.append((("arm_deg",), f"expected {len(joints)} values, got {len(self.arm_deg)}"))
        elif self.arm_deg is not None:
            errors += [
                (
                    ("arm_deg", i),
                    f"joint {j.name} at {q:g}° is outside its range "
                    f"{j.range_deg[0]:g}…{j.range_deg[1]:g}°",
                )
                for i, (q, j) in enumerate(zip(self.arm_deg, joints, strict=True))
                if not j.range_deg[0] <= q <= j.range_deg[1]
            ]
        for field, value, (lo, hi) in zip(
            ("pan_deg", "tilt_deg"),
            (self.ptu.pan_deg, self.ptu.tilt_deg),
            robot.ptu.range_deg,
            strict=True,
        ):
            if not lo <= value <= hi:
                errors.append((("ptu", field), f"{value:g}° is outside the range {lo:g}…{hi:g}°"))
        fail(errors)
        return self

    @property
    def description(self) -> RobotDescription:
        """The robot's description (loaded once per process)."""
        return load_robot(self.name)

    @property
    def arm(self) -> F64:
        """Joint angles of the arm in rad, shape (n,)."""
        if self.arm_deg is None:
            return self.description.arm.pose("home")
        return np.radians(np.asarray(self.arm_deg))

    @property
    def ptu_rad(self) -> tuple[float, float]:
        """(pan, tilt) in rad."""
        return math.radians(self.ptu.pan_deg), math.radians(self.ptu.tilt_deg)


class Compartment(StrictModel):
    """One kit compartment on the robot and the part kind it must receive."""

    slot: Annotated[int, Strict(), Field(ge=1, le=64)]
    """Compartment number, 1 up to the robot's number of kit boxes (the robot description's
    ``kit.slots``, in order)."""
    part: PartKind
    """Part kind that goes into it."""


class Kit(StrictModel):
    """The kit to collect: which part goes into which compartment."""

    compartments: Annotated[tuple[Compartment, ...], Field(min_length=1, max_length=64)]
    """Compartments with unique slots, at most the robot's number of kit boxes."""

    @model_validator(mode="after")
    def _unique_slots(self) -> Kit:
        first: dict[int, int] = {}
        errors: list[tuple[Loc, str]] = []
        for i, c in enumerate(self.compartments):
            if c.slot in first:
                errors.append(
                    (
                        ("compartments", i, "slot"),
                        f"slot {c.slot} is already used by compartments[{first[c.slot]}]",
                    )
                )
            first.setdefault(c.slot, i)
        fail(errors)
        return self


class Reach(StrictModel):
    """A person reaching into a container from the last waypoint of their path."""

    container: Name
    """Name of the container reached into."""
    at_s: Annotated[float, Strict(), Field(ge=0.0)]
    """Simulated time at which the reach starts, s (the person must have arrived)."""
    duration_s: Annotated[float, Strict(), Field(gt=0.0, le=600.0)]
    """How long the hand stays in the container, s."""
    then_leave: Annotated[bool, Strict()] = False
    """After the reach, walk the path back to its first waypoint and stay there (default: stay
    at the container)."""


class Worker(StrictModel):
    """A simulated person walking a polyline at constant speed, optionally reaching into a box.

    The person waits ``start_delay_s`` at the first waypoint, then walks; with ``loop`` they walk
    back and forth along the path forever (as ``kittingbot.sim.workers`` does), otherwise they stop
    at the last waypoint.
    """

    name: Name
    """Unique name."""
    path_m: Annotated[tuple[Vec2, ...], Field(min_length=1, max_length=100)]
    """Waypoints (x, y) in the world frame, m."""
    speed_mps: Annotated[float, Strict(), Field(ge=0.3, le=1.8)] = 1.0
    """Walking speed, m/s."""
    loop: Annotated[bool, Strict()] = False
    """Walk back and forth along the path forever instead of stopping at the last waypoint."""
    start_delay_s: Annotated[float, Strict(), Field(ge=0.0)] = 0.0
    """Time before the person starts walking, s."""
    reach: Reach | None = None
    """Reach into a container once arrived at the last waypoint; default none."""

    @property
    def path_length_m(self) -> float:
        """Length of one pass from the first to the last waypoint, m."""
        return float(np.sum(np.linalg.norm(np.diff(np.asarray(self.path_m), axis=0), axis=1)))

    @model_validator(mode="after")
    def _consistent(self) -> Worker:
        errors: list[tuple[Loc, str]] = []
        if self.loop and len(self.path_m) < 2:
            errors.append((("path_m",), "a looping path needs at least 2 waypoints"))
        if self.reach is not None:
            arrival_s = self.start_delay_s + self.path_length_m / self.speed_mps
            if self.loop:
                errors.append((("loop",), "a person who reaches into a container must not loop"))
            elif self.reach.at_s + EPS < arrival_s:
                errors.append(
                    (
                        ("reach", "at_s"),
                        f"the reach at {self.reach.at_s:g} s starts before the "
                        f"person arrives at the last waypoint ({arrival_s:.1f} s)",
                    )
                )
        fail(errors)
        return self


class Sensors(StrictModel):
    """Sensor simulation settings."""

    noise: Annotated[bool, Strict()] = True
    """Corrupt sensor data like real hardware (depth noise, dropouts, scan noise)."""
    ptss_rate_hz: Annotated[float, Strict(), Field(gt=0.0, le=60.0)] = 10.0
    """Frame rate of the pan-tilt RGB-D sensor, Hz."""
    wrist_rate_hz: Annotated[float, Strict(), Field(gt=0.0, le=60.0)] = 10.0
    """Frame rate of the wrist RGB-D camera, Hz."""
    laser_rate_hz: Annotated[float, Strict(), Field(gt=0.0, le=100.0)] = 12.5
    """Scan rate of each laser scanner, Hz (SICK S300 class: 80 ms per scan)."""


class SimSettings(StrictModel):
    """Physics stepping."""

    timestep_s: Annotated[float, Strict(), Field(ge=1e-4, le=0.02)] = 0.002
    """Physics timestep, s."""
    control_rate_hz: Annotated[float, Strict(), Field(gt=0.0, le=1000.0)] = 100.0
    """Rate of the low-level controllers, Hz; the period must be a whole number of timesteps."""
    realtime: Annotated[bool, Strict()] = False
    """Pace the simulation to the wall clock (for watching); off: as fast as possible."""

    @model_validator(mode="after")
    def _whole_steps(self) -> SimSettings:
        steps = 1.0 / (self.timestep_s * self.control_rate_hz)
        if round(steps) < 1 or abs(steps - round(steps)) > 1e-6 * steps:
            fail(
                [
                    (
                        ("control_rate_hz",),
                        f"the control period {1.0 / self.control_rate_hz:g} s is "
                        f"not a whole number of {self.timestep_s:g} s timesteps",
                    )
                ]
            )
        return self

    @property
    def steps_per_control(self) -> int:
        """Physics steps per control period."""
        return round(1.0 / (self.timestep_s * self.control_rate_hz))
