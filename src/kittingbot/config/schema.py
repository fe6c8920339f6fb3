"""Typed scenario schema: the supermarket, its containers and parts, the robot, the kit and people.

Conventions of a scenario file:

- SI units; every field name ends with its unit (``_m``, ``_s``, ``_hz``, ``_mps``). Angles are in
  degrees in the file (fields ending ``_deg``) for people; each model exposes the same angle in
  radians as a property without the suffix (``Table.yaw``, ``Robot.arm``), which code uses.
- World frame: z up, floor at z = 0, origin at the room centre; the room interior spans
  ``±size_m / 2``; walls stand outside the interior.
- Table frame: origin at the centre of the top surface, x along the table's length, z up.
  Container frame (the twin's ``container_<name>`` body): centre of the rim's top face, x along the
  container's length, z up.

Every model is frozen and rejects unknown keys; numbers are strict (``"0.5"`` or ``true`` is not a
number) and finite. Cross-field checks (references between sections, geometry) raise a
``ValidationError`` whose ``loc`` names the offending field, so the loader can point at its line.
:func:`schema_reference` renders every field with its type, default and description.
"""

from __future__ import annotations

import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, Literal

import annotated_types
import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator
from pydantic.fields import FieldInfo
from pydantic.types import Strict, StringConstraints
from pydantic_core import InitErrorDetails, PydanticCustomError, PydanticUndefined

from kittingbot.core.transforms import rot_z, se2_to_T

F64 = NDArray[np.float64]
Loc = tuple[str | int, ...]

# ── physical constants the checks rely on (each with its source) ─────────────────────────────────

_KLT_FOOTPRINTS_MM: Mapping[str, tuple[tuple[float, float], tuple[float, float]]] = {
    # nominal size digit → (outer L × W, inner L × W) in mm: VDA KLT table of REFERENCE.md
    "3": ((297.0, 198.0), (243.0, 162.0)),
    "4": ((396.0, 297.0), (346.0, 265.0)),
    "6": ((594.0, 396.0), (544.0, 364.0)),
}
_KLT_HEIGHTS_MM = (147.0, 213.0, 280.0)  # normal, 213 mm, high: REFERENCE.md


@dataclass(frozen=True)
class KltSize:
    """Dimensions of one KLT model in m: ``outer_m`` (length, width, height), ``inner_m`` (L, W)."""

    outer_m: tuple[float, float, float]
    inner_m: tuple[float, float]


KLT_MODELS: Mapping[str, KltSize] = {
    f"RL-KLT {digit}{height:.0f}": KltSize(
        outer_m=(outer[0] / 1000.0, outer[1] / 1000.0, height / 1000.0),
        inner_m=(inner[0] / 1000.0, inner[1] / 1000.0),
    )
    for digit, (outer, inner) in _KLT_FOOTPRINTS_MM.items()
    for height in _KLT_HEIGHTS_MM
}
"""Known KLT models (names follow REFERENCE.md: RL-KLT 3147 = 300 × 200 × 147 mm). The geometry of
``kittingbot.assets.containers`` must use the same names and outer dimensions."""
KLT_NAMES: tuple[str, ...] = tuple(KLT_MODELS)

IIWA_JOINT_LIMITS_DEG: tuple[float, ...] = (170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0)
"""Symmetric joint ranges A1…A7 of the LBR iiwa 14 R820 (datasheet, REFERENCE.md)."""
ARM_HOME_DEG: tuple[float, float, float, float, float, float, float] = (
    0.0,
    0.0,
    0.0,
    -90.0,
    0.0,
    90.0,
    0.0,
)
"""Default arm configuration: the ``home`` keyframe of MuJoCo Menagerie's ``kuka_iiwa_14``
(upper arm up, forearm level, flange pointing down)."""
ROBOT_FOOTPRINT_M: tuple[float, float] = (1.08, 0.63)
"""KMR iiwa base footprint (length, width) in m, as ``kittingbot.assets.robot.BASE_FOOTPRINT``."""
PTU_PAN_LIMIT_DEG = 170.0
PTU_TILT_RANGE_DEG: tuple[float, float] = (-30.0, 90.0)
"""Pan ±170°, tilt −30…+90° (positive looks down), as ``kittingbot.assets.robot.PTU_LIMITS``."""
WORKER_RADIUS_M = 0.25
"""Radius of a walking person's footprint in m (assumption: shoulder width about 0.5 m)."""
WORKER_REACH_M = 1.0
"""Largest horizontal distance in m from a person's standing point to the centre of the container
they reach into (assumption: arm about 0.7 m plus leaning over the table edge)."""

_EPS = 1e-9

# ── field types ───────────────────────────────────────────────────────────────────────────────────

PartKind = Literal["es1", "es2", "pipe"]
"""Part kinds of the paper: Engine Support 1 and 2 (slotted containers) and the Engine Pipe."""
Name = Annotated[
    str, Strict(), StringConstraints(pattern=r"^[a-z][a-z0-9_]*$", min_length=1, max_length=32)
]
Metres = Annotated[float, Strict()]
Degrees = Annotated[float, Strict(), Field(ge=-360.0, le=360.0)]
Vec2 = tuple[Metres, Metres]


def _fail(errors: list[tuple[Loc, str]]) -> None:
    """Raise a ValidationError with each (loc, reason); loc is relative to the validated model."""
    if errors:
        raise ValidationError.from_exception_data(
            "Scenario",
            [
                InitErrorDetails(
                    type=PydanticCustomError("scenario", "{reason}", {"reason": reason}),
                    loc=loc,
                    input=None,
                )
                for loc, reason in errors
            ],
        )


class _Model(BaseModel):
    model_config = ConfigDict(
        extra="forbid", frozen=True, allow_inf_nan=False, use_attribute_docstrings=True
    )


# ── planar geometry of the checks ─────────────────────────────────────────────────────────────────


@dataclass(frozen=True)
class _Rect:
    """An oriented rectangle in the world plane: centre (2,) m, yaw rad, half extents (2,) m."""

    centre: F64
    yaw: float
    half: F64

    @property
    def R(self) -> F64:
        return rot_z(self.yaw)[:2, :2]

    def corners(self) -> F64:
        signs = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
        return self.centre + (signs * self.half) @ self.R.T

    def inflated(self, margin: float) -> _Rect:
        return _Rect(self.centre, self.yaw, self.half + margin)

    def overhang(self, points: F64, margin: float = 0.0) -> float:
        """Largest distance in m by which ``points`` (n, 2) leave the rectangle shrunk by margin."""
        local = (np.atleast_2d(points) - self.centre) @ self.R
        return float(max(0.0, np.max(np.abs(local) - (self.half - margin))))

    def overlaps(self, other: _Rect) -> bool:
        """Whether the interiors intersect (separating-axis test; touching is no overlap)."""
        a, b = self.corners(), other.corners()
        for axis in np.vstack([self.R.T, other.R.T]):
            pa, pb = a @ axis, b @ axis
            if pa.max() <= pb.min() + _EPS or pb.max() <= pa.min() + _EPS:
                return False
        return True

    def hit_by_segment(self, p: F64, q: F64) -> bool:
        """Whether the segment p → q (each (2,) m) enters the interior (Liang–Barsky clipping)."""
        lp, lq = (np.stack([p, q]) - self.centre) @ self.R
        d = lq - lp
        t0, t1 = 0.0, 1.0
        for k in range(2):
            for num, den in ((lp[k] + self.half[k], -d[k]), (self.half[k] - lp[k], d[k])):
                if abs(den) < _EPS:
                    if num <= _EPS:
                        return False
                    continue
                t = num / den
                if den < 0:
                    t0 = max(t0, t)
                else:
                    t1 = min(t1, t)
        return t1 - t0 > _EPS


def _fmt_m(x: float) -> str:
    return f"{x:.2f} m"


# ── sections ──────────────────────────────────────────────────────────────────────────────────────


class Room(_Model):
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

    def _rect(self) -> _Rect:
        return _Rect(np.zeros(2), 0.0, np.asarray(self.size_m) / 2.0)


class Table(_Model):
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

    def _rect(self) -> _Rect:
        return _Rect(np.asarray(self.centre_m), self.yaw, np.asarray(self.size_m[:2]) / 2.0)


@dataclass(frozen=True)
class PlacementNoise:
    """One draw of a container's placement noise in the table frame: dx, dy in m, dyaw in rad."""

    dx_m: float
    dy_m: float
    dyaw: float


class Jitter(_Model):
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


class PartLot(_Model):
    """The parts in a container: one kind, ``count`` pieces."""

    kind: PartKind
    """Part kind: es1, es2 (engine supports) or pipe (engine pipe)."""
    count: Annotated[int, Strict(), Field(ge=0, le=50)]
    """Number of parts in the container at the start."""


class Insert(_Model):
    """A slotted insert holding engine supports upright; the slots lie across the container's width
    at ``pitch_m`` along its length, centred (``kittingbot.assets.containers.SlotInsert``)."""

    slots: Annotated[int, Strict(), Field(ge=1, le=30)]
    """Number of slots."""
    pitch_m: Annotated[float, Strict(), Field(gt=0.0, le=0.3)]
    """Distance between neighbouring slots, m."""


class Container(_Model):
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
            if span > inner_length + _EPS:
                errors.append(
                    (
                        ("insert", "pitch_m"),
                        f"{self.insert.slots} slots at {self.insert.pitch_m} m "
                        f"need {_fmt_m(span)}, longer than the {_fmt_m(inner_length)} inside a "
                        f"{self.model}",
                    )
                )
        _fail(errors)
        return self

    @property
    def yaw(self) -> float:
        """Yaw in the table frame, rad."""
        return math.radians(self.yaw_deg)

    @property
    def size(self) -> KltSize:
        """Outer and inner dimensions of the KLT model, m."""
        return KLT_MODELS[self.model]


class BasePose(_Model):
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


class Ptu(_Model):
    """Initial pan-tilt unit joint angles (the ``ptu_pan``/``ptu_tilt`` joints)."""

    pan_deg: Annotated[float, Strict(), Field(ge=-PTU_PAN_LIMIT_DEG, le=PTU_PAN_LIMIT_DEG)] = 0.0
    """Pan angle about the pole (z up), degrees; 0 looks along the base's x."""
    tilt_deg: Annotated[
        float, Strict(), Field(ge=PTU_TILT_RANGE_DEG[0], le=PTU_TILT_RANGE_DEG[1])
    ] = 0.0
    """Tilt angle, degrees; 0 looks level, positive looks down."""


class Robot(_Model):
    """Initial state of the KMR iiwa."""

    start: BasePose = BasePose()
    """Start pose of the base; default the room centre, facing +x."""
    arm_deg: tuple[Metres, Metres, Metres, Metres, Metres, Metres, Metres] = ARM_HOME_DEG
    """Joint angles A1…A7 in degrees within ±(170, 120, 170, 120, 170, 120, 175)."""
    ptu: Ptu = Ptu()
    """Initial pan and tilt; default (0, 0)."""

    @model_validator(mode="after")
    def _arm_in_limits(self) -> Robot:
        _fail(
            [
                (("arm_deg", i), f"joint A{i + 1} at {q:g}° is outside its range ±{lim:g}°")
                for i, (q, lim) in enumerate(zip(self.arm_deg, IIWA_JOINT_LIMITS_DEG, strict=True))
                if abs(q) > lim
            ]
        )
        return self

    @property
    def arm(self) -> F64:
        """Joint angles A1…A7 in rad, shape (7,)."""
        return np.radians(np.asarray(self.arm_deg))

    @property
    def ptu_rad(self) -> tuple[float, float]:
        """(pan, tilt) in rad."""
        return math.radians(self.ptu.pan_deg), math.radians(self.ptu.tilt_deg)


class Compartment(_Model):
    """One kit compartment on the robot and the part kind it must receive."""

    slot: Annotated[int, Strict(), Field(ge=1, le=3)]
    """Compartment number 1…3 (the twin's ``kit_slot_<slot>``)."""
    part: PartKind
    """Part kind that goes into it."""


class Kit(_Model):
    """The kit to collect: which part goes into which compartment."""

    compartments: Annotated[tuple[Compartment, ...], Field(min_length=1, max_length=3)]
    """One to three compartments with unique slots."""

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
        _fail(errors)
        return self


class Reach(_Model):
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


class Worker(_Model):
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
            elif self.reach.at_s + _EPS < arrival_s:
                errors.append(
                    (
                        ("reach", "at_s"),
                        f"the reach at {self.reach.at_s:g} s starts before the "
                        f"person arrives at the last waypoint ({arrival_s:.1f} s)",
                    )
                )
        _fail(errors)
        return self


class Sensors(_Model):
    """Sensor simulation settings."""

    noise: Annotated[bool, Strict()] = True
    """Corrupt sensor data like real hardware (depth noise, dropouts, scan noise)."""
    ptss_rate_hz: Annotated[float, Strict(), Field(gt=0.0, le=60.0)] = 10.0
    """Frame rate of the pan-tilt RGB-D sensor, Hz."""
    wrist_rate_hz: Annotated[float, Strict(), Field(gt=0.0, le=60.0)] = 10.0
    """Frame rate of the wrist RGB-D camera, Hz."""
    laser_rate_hz: Annotated[float, Strict(), Field(gt=0.0, le=100.0)] = 12.5
    """Scan rate of each laser scanner, Hz (SICK S300 class: 80 ms per scan)."""


class SimSettings(_Model):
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
            _fail(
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


class Scenario(_Model):
    """A complete scenario: the supermarket, the robot, the kit to collect and the people around.

    Checked on top of each field's type and range: unique names; tables inside the room and apart;
    each container on a known table, its footprint (KLT outer size, grown by its worst-case jitter)
    on the table top and clear of its neighbours; the robot's footprint at the start inside the
    room and off the tables; workers' waypoints inside the room and their paths clear of the tables
    (by WORKER_RADIUS_M); a reach into a known container within WORKER_REACH_M of the last
    waypoint; enough parts in stock for the kit; sensor rates no faster than the physics.
    """

    name: Name
    """Short name of the scenario."""
    description: Annotated[str, Strict()] = ""
    """One or two sentences for people."""
    seed: Annotated[int, Strict(), Field(ge=0)] = 0
    """Default seed of the scenario's randomness (placement jitter, sensor noise)."""
    room: Room
    """The room."""
    tables: Annotated[tuple[Table, ...], Field(min_length=1)]
    """Tables, each fully inside the room, not overlapping."""
    containers: Annotated[tuple[Container, ...], Field(min_length=1)]
    """Containers, each fully on its table for every jitter draw, not overlapping."""
    robot: Robot = Robot()
    """Initial robot state; default at the room centre in the home configuration."""
    kit: Kit
    """The kit to collect."""
    workers: tuple[Worker, ...] = ()
    """Simulated people; default none."""
    sensors: Sensors = Sensors()
    """Sensor settings; default noisy sensors at 10 Hz cameras and 12.5 Hz lasers."""
    sim: SimSettings = SimSettings()
    """Physics settings; default 2 ms timestep, 100 Hz control, not real time."""

    def table(self, name: str) -> Table:
        """The table called ``name`` (KeyError if none)."""
        for t in self.tables:
            if t.name == name:
                return t
        raise KeyError(name)

    def container(self, name: str) -> Container:
        """The container called ``name`` (KeyError if none)."""
        for c in self.containers:
            if c.name == name:
                return c
        raise KeyError(name)

    def T_world_container(self, name: str, noise: PlacementNoise | None = None) -> F64:
        """Pose (4, 4) of the container frame (rim top centre) in world, nominal or with noise."""
        c = self.container(name)
        n = noise or PlacementNoise(0.0, 0.0, 0.0)
        T_table_container = se2_to_T(
            c.offset_m[0] + n.dx_m, c.offset_m[1] + n.dy_m, c.yaw + n.dyaw, c.size.outer_m[2]
        )
        return self.table(c.table).T_world_table @ T_table_container

    def _container_rect(self, c: Container, margin: float = 0.0) -> _Rect:
        t = self.table(c.table)
        centre = np.asarray(t.centre_m) + t._rect().R @ np.asarray(c.offset_m)
        half = np.asarray(c.size.outer_m[:2]) / 2.0
        return _Rect(centre, t.yaw + c.yaw, half + margin)

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        errors: list[tuple[Loc, str]] = []
        errors += _unique_names("tables", [t.name for t in self.tables], "table")
        errors += _unique_names("containers", [c.name for c in self.containers], "container")
        errors += _unique_names("workers", [w.name for w in self.workers], "worker")
        errors += self._check_tables()
        errors += self._check_containers()
        errors += self._check_robot()
        errors += self._check_workers()
        errors += self._check_kit()
        rate_limit_hz = 1.0 / self.sim.timestep_s
        for field in ("ptss_rate_hz", "wrist_rate_hz", "laser_rate_hz"):
            rate = getattr(self.sensors, field)
            if rate > rate_limit_hz + _EPS:
                errors.append(
                    (
                        ("sensors", field),
                        f"{rate:g} Hz is faster than the physics "
                        f"({rate_limit_hz:g} Hz at a {self.sim.timestep_s:g} s timestep)",
                    )
                )
        _fail(errors)
        return self

    def _check_tables(self) -> list[tuple[Loc, str]]:
        errors: list[tuple[Loc, str]] = []
        room = self.room._rect()
        rects = [t._rect() for t in self.tables]
        for i, (t, r) in enumerate(zip(self.tables, rects, strict=True)):
            out = room.overhang(r.corners())
            if out > _EPS:
                errors.append(
                    (
                        ("tables", i, "centre_m"),
                        f"table '{t.name}' reaches {_fmt_m(out)} beyond the room's walls",
                    )
                )
            for j in range(i):
                if r.overlaps(rects[j]):
                    errors.append(
                        (
                            ("tables", i, "centre_m"),
                            f"table '{t.name}' overlaps table '{self.tables[j].name}'",
                        )
                    )
        return errors

    def _check_containers(self) -> list[tuple[Loc, str]]:
        errors: list[tuple[Loc, str]] = []
        known = [t.name for t in self.tables]
        placed: list[tuple[Container, _Rect]] = []
        for i, c in enumerate(self.containers):
            if c.table not in known:
                errors.append(
                    (
                        ("containers", i, "table"),
                        f"unknown table '{c.table}' (known: {', '.join(known)})",
                    )
                )
                continue
            half = (c.size.outer_m[0] / 2.0, c.size.outer_m[1] / 2.0)
            swept = self._container_rect(c, c.jitter.bound_m(half))
            out = self.table(c.table)._rect().overhang(swept.corners())
            if out > _EPS:
                jitter = " with its placement jitter" if c.jitter.bound_m(half) > 0 else ""
                errors.append(
                    (
                        ("containers", i, "offset_m"),
                        f"container '{c.name}' ({c.model}) hangs {_fmt_m(out)} over the edge of "
                        f"table '{c.table}'{jitter}",
                    )
                )
            for other, other_swept in placed:
                if other.table == c.table and swept.overlaps(other_swept):
                    errors.append(
                        (
                            ("containers", i, "offset_m"),
                            f"container '{c.name}' can overlap container '{other.name}' on table "
                            f"'{c.table}' (placement jitter included)",
                        )
                    )
            placed.append((c, swept))
        return errors

    def _check_robot(self) -> list[tuple[Loc, str]]:
        errors: list[tuple[Loc, str]] = []
        s = self.robot.start
        base = _Rect(np.array([s.x_m, s.y_m]), s.yaw, np.asarray(ROBOT_FOOTPRINT_M) / 2.0)
        out = self.room._rect().overhang(base.corners())
        if out > _EPS:
            errors.append(
                (
                    ("robot", "start"),
                    f"the robot's footprint at the start pose reaches "
                    f"{_fmt_m(out)} beyond the room's walls",
                )
            )
        errors += [
            (("robot", "start"), f"the robot's start footprint overlaps table '{t.name}'")
            for t in self.tables
            if base.overlaps(t._rect())
        ]
        return errors

    def _check_workers(self) -> list[tuple[Loc, str]]:
        errors: list[tuple[Loc, str]] = []
        room = self.room._rect()
        tables = [(t.name, t._rect().inflated(WORKER_RADIUS_M)) for t in self.tables]
        containers = [c.name for c in self.containers]
        for i, w in enumerate(self.workers):
            p = np.asarray(w.path_m)
            for k, point in enumerate(p):
                if room.overhang(point, WORKER_RADIUS_M) > _EPS:
                    errors.append(
                        (
                            ("workers", i, "path_m", k),
                            f"waypoint {k} of worker '{w.name}' is "
                            f"closer than {WORKER_RADIUS_M} m to the room's walls or outside them",
                        )
                    )
            n = len(p)
            segments = [(k, k + 1) for k in range(n - 1)]
            for name, r in tables:
                hits = [b for a, b in segments if r.hit_by_segment(p[a], p[b])]
                if n == 1 and r.overhang(p[0]) <= _EPS:
                    hits = [0]
                if hits:
                    errors.append(
                        (
                            ("workers", i, "path_m", hits[0]),
                            f"the path of worker '{w.name}' comes "
                            f"closer than {WORKER_RADIUS_M} m to table '{name}' at waypoint "
                            f"{hits[0]} or on the way there",
                        )
                    )
            if w.reach is None:
                continue
            if w.reach.container not in containers:
                errors.append(
                    (
                        ("workers", i, "reach", "container"),
                        f"unknown container '{w.reach.container}' (known: {', '.join(containers)})",
                    )
                )
                continue
            c = self.container(w.reach.container)
            if c.table not in {t.name for t in self.tables}:
                continue
            distance = float(np.linalg.norm(self._container_rect(c).centre - p[-1]))
            if distance > WORKER_REACH_M + _EPS:
                errors.append(
                    (
                        ("workers", i, "path_m", n - 1),
                        f"the last waypoint of worker '{w.name}' is "
                        f"{_fmt_m(distance)} from container '{c.name}', farther than the "
                        f"{WORKER_REACH_M} m a person can reach",
                    )
                )
        return errors

    def _check_kit(self) -> list[tuple[Loc, str]]:
        errors: list[tuple[Loc, str]] = []
        stock: dict[str, int] = {}
        for c in self.containers:
            stock[c.part.kind] = stock.get(c.part.kind, 0) + c.part.count
        needed: dict[str, int] = {}
        for i, comp in enumerate(self.kit.compartments):
            needed[comp.part] = needed.get(comp.part, 0) + 1
            if needed[comp.part] > stock.get(comp.part, 0):
                errors.append(
                    (
                        ("kit", "compartments", i, "part"),
                        f"the containers hold only "
                        f"{stock.get(comp.part, 0)} '{comp.part}' parts, the kit needs "
                        f"{needed[comp.part]}",
                    )
                )
        return errors


def _unique_names(section: str, names: list[str], what: str) -> list[tuple[Loc, str]]:
    first: dict[str, int] = {}
    errors: list[tuple[Loc, str]] = []
    for i, name in enumerate(names):
        if name in first:
            errors.append(
                (
                    (section, i, "name"),
                    f"{what} name '{name}' is already used by {section}[{first[name]}]",
                )
            )
        first.setdefault(name, i)
    return errors


# ── documentation ─────────────────────────────────────────────────────────────────────────────────


def _type_name(annotation: object) -> str:
    """A short human name of a field type (``number``, ``[number, number]``, ``Table list``)."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is Annotated:
        return _type_name(args[0])
    if origin in (types.UnionType, typing.Union):
        return " or ".join("null" if a is type(None) else _type_name(a) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"list of {_type_name(args[0])}"
        return "[" + ", ".join(_type_name(a) for a in args) + "]"
    if origin is Literal:
        return "one of " + ", ".join(str(a) for a in args)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation.__name__
    return {float: "number", int: "integer", bool: "bool", str: "text"}.get(
        annotation if isinstance(annotation, type) else object, str(annotation)
    )


def _yaml_text(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, tuple):
        return "[" + ", ".join(_yaml_text(v) for v in value) + "]"
    return repr(value)


def _default_text(info: FieldInfo) -> str:
    if info.default is PydanticUndefined:
        return "required"
    if info.default is None:
        return "none"
    if isinstance(info.default, BaseModel):
        return "see " + type(info.default).__name__
    return _yaml_text(info.default)


def _range_text(metadata: list[object]) -> str:
    """Bounds of a number (``0.3 … 1.8``, ``> 0``) or a list length from pydantic metadata."""
    flat: list[object] = []
    for m in metadata:
        flat += list(m.metadata) if isinstance(m, FieldInfo) else [m]
    low = high = ""
    unit = ""
    for m in flat:
        if isinstance(m, annotated_types.Ge):
            low = f"{m.ge:g}"
        elif isinstance(m, annotated_types.Gt):
            low = f"> {m.gt:g}"
        elif isinstance(m, annotated_types.Le):
            high = f"{m.le:g}"
        elif isinstance(m, annotated_types.Lt):
            high = f"< {m.lt:g}"
        elif isinstance(m, annotated_types.MinLen):
            low, unit = f"{m.min_length}", " items"
        elif isinstance(m, annotated_types.MaxLen):
            high, unit = f"{m.max_length}", " items"
    if low and high:
        text = f"{low}, ≤ {high}" if low.startswith(">") else f"{low} … {high}"
    elif low:
        text = low if low.startswith(">") else f"≥ {low}"
    else:
        text = f"≤ {high}" if high else ""
    return text + unit if text else ""


def _field_range(info: FieldInfo) -> str:
    """Bounds of a field and of its list items (one text if all items share it)."""
    own = _range_text(list(info.metadata))
    args = typing.get_args(info.annotation) if typing.get_origin(info.annotation) is tuple else ()
    items = [_range_text(list(typing.get_args(a)[1:])) for a in args if a is not Ellipsis]
    if len(set(items)) == 1:
        items = [f"each {items[0]}"] if items[0] else []
    return "; ".join(t for t in (own, *items) if t)


def _models(root: type[BaseModel]) -> list[type[BaseModel]]:
    """``root`` and every model reachable through its fields, depth first, each once."""
    seen: list[type[BaseModel]] = []

    def visit(annotation: object) -> None:
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            if annotation not in seen:
                seen.append(annotation)
                for info in annotation.model_fields.values():
                    visit(info.annotation)
            return
        for arg in typing.get_args(annotation):
            visit(arg)

    visit(root)
    return seen


def schema_reference() -> str:
    """Markdown reference of the scenario schema: a table per section (type, default, range) and
    the known KLT models."""
    lines = ["# Scenario file reference", ""]
    for model in _models(Scenario):
        summary = " ".join((model.__doc__ or "").strip().split("\n\n")[0].split())
        lines += [f"## {model.__name__}", "", summary, ""]
        lines += ["| field | type | default | range | meaning |", "|---|---|---|---|---|"]
        for name, info in model.model_fields.items():
            lines.append(
                f"| `{name}` | {_type_name(info.annotation)} | {_default_text(info)} | "
                f"{_field_range(info)} | {info.description or ''} |"
            )
        lines.append("")
    lines += [
        "## KLT models",
        "",
        "| model | outer L × W × H (m) | inner L × W (m) |",
        "|---|---|---|",
    ]
    for name, size in KLT_MODELS.items():
        outer = " × ".join(f"{v:g}" for v in size.outer_m)
        lines.append(f"| {name} | {outer} | {' × '.join(f'{v:g}' for v in size.inner_m)} |")
    return "\n".join(lines) + "\n"
