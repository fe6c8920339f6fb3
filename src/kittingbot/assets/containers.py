"""VDA KLT small load carriers and slotted inserts as parametrized box models (pure python).

Container frame (docs/twin.md): origin at the centre of the rim's top face, x along the length,
y along the width, z up; the container occupies z ∈ [-height, 0]. Perception fits the same
parametrized model to sensor data, so everything here is geometry only (no simulator).

Sources: outer and inner length/width and the heights 147/213/280 mm are the VDA 4500 KLT values
of REFERENCE.md. Assumptions (not in REFERENCE.md): the floor is 10 mm thick and the walls are
solid boxes as thick as (outer − inner)/2, so the rim seen from above is as wide as the real one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from kittingbot.core.errors import InputError
from kittingbot.core.transforms import T_from_Rt, rot_z

F64 = NDArray[np.float64]

KLT_BLUE: tuple[float, float, float, float] = (0.05, 0.33, 0.62, 1.0)
"""RGBA of the common blue KLT (close to RAL 5012 light blue, darkened by the ribbed surface)."""
KLT_GREY: tuple[float, float, float, float] = (0.55, 0.57, 0.58, 1.0)
"""RGBA of the grey KLT (close to RAL 7035 light grey, shaded) and of the slotted inserts."""
INSERT_GREY: tuple[float, float, float, float] = (0.30, 0.31, 0.32, 1.0)
"""RGBA of slotted inserts (dark grey plastic)."""

FLOOR_THICKNESS = 0.010
"""Assumed KLT floor thickness (m); REFERENCE.md gives no inner height."""


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in a named frame (the owner's frame, stated where it is returned).

    ``center`` (3,) and ``half_size`` (3,) in m.
    """

    name: str
    center: tuple[float, float, float]
    half_size: tuple[float, float, float]

    @property
    def lower(self) -> F64:
        """Lower corner (3,) in m."""
        return np.asarray(self.center) - np.asarray(self.half_size)

    @property
    def upper(self) -> F64:
        """Upper corner (3,) in m."""
        return np.asarray(self.center) + np.asarray(self.half_size)

    @property
    def volume(self) -> float:
        """Volume in m³."""
        return float(8.0 * np.prod(self.half_size))


def _box_from_bounds(name: str, lo: F64 | list[float], hi: F64 | list[float]) -> Box:
    lo_a, hi_a = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    c, h = (lo_a + hi_a) / 2.0, (hi_a - lo_a) / 2.0
    return Box(
        name, (float(c[0]), float(c[1]), float(c[2])), (float(h[0]), float(h[1]), float(h[2]))
    )


@dataclass(frozen=True)
class ContainerModel:
    """An open box container (KLT) in the container frame (centre of the rim's top face, z up).

    Lengths in m: ``outer_length``/``inner_length`` along x, ``outer_width``/``inner_width`` along
    y, ``height`` (outer, floor underside to rim top), ``floor_thickness``. ``rgba`` is the plastic
    colour.
    """

    name: str
    outer_length: float
    outer_width: float
    inner_length: float
    inner_width: float
    height: float
    floor_thickness: float = FLOOR_THICKNESS
    rgba: tuple[float, float, float, float] = KLT_BLUE

    def __post_init__(self) -> None:
        if not (
            0 < self.inner_length < self.outer_length and 0 < self.inner_width < self.outer_width
        ):
            raise InputError(
                f"container {self.name!r}: inner size must be positive and below outer"
            )
        if not 0 < self.floor_thickness < self.height:
            raise InputError(f"container {self.name!r}: floor thickness must be in (0, height)")

    @property
    def wall_thickness_x(self) -> float:
        """Thickness (m) of the two end walls normal to x: (outer − inner length) / 2."""
        return (self.outer_length - self.inner_length) / 2.0

    @property
    def wall_thickness_y(self) -> float:
        """Thickness (m) of the two side walls normal to y: (outer − inner width) / 2."""
        return (self.outer_width - self.inner_width) / 2.0

    @property
    def floor_z(self) -> float:
        """Height (m) of the inner floor's top face in the container frame (negative)."""
        return -self.height + self.floor_thickness

    @property
    def inner_height(self) -> float:
        """Inner depth (m) from the floor's top face to the rim."""
        return self.height - self.floor_thickness

    def inner_box(self) -> Box:
        """The free inner volume (container frame)."""
        Li, Wi = self.inner_length / 2, self.inner_width / 2
        return _box_from_bounds("inner", [-Li, -Wi, self.floor_z], [Li, Wi, 0.0])

    def boxes(self) -> tuple[Box, ...]:
        """Non-overlapping boxes of the floor and four walls (container frame).

        End walls span the full outer width; side walls sit between them.
        """
        Lo, Wo, Li, Wi, H = (
            self.outer_length / 2,
            self.outer_width / 2,
            self.inner_length / 2,
            self.inner_width / 2,
            self.height,
        )
        return (
            _box_from_bounds("floor", [-Li, -Wi, -H], [Li, Wi, self.floor_z]),
            _box_from_bounds("wall_xneg", [-Lo, -Wo, -H], [-Li, Wo, 0.0]),
            _box_from_bounds("wall_xpos", [Li, -Wo, -H], [Lo, Wo, 0.0]),
            _box_from_bounds("wall_yneg", [-Li, -Wo, -H], [Li, -Wi, 0.0]),
            _box_from_bounds("wall_ypos", [-Li, Wi, -H], [Li, Wo, 0.0]),
        )

    def contains(self, p_box: F64, margin: float = 0.0) -> NDArray[np.bool_]:
        """Which points (n, 3) (container frame, m) lie in the inner volume grown by ``margin``."""
        p = np.atleast_2d(p_box)
        box = self.inner_box()
        return np.all((p >= box.lower - margin) & (p <= box.upper + margin), axis=1)


_KLT_FOOTPRINTS_MM = {  # nominal code: (outer L, outer W, inner L, inner W), REFERENCE.md
    "3": (297, 198, 243, 162),
    "4": (396, 297, 346, 265),
    "6": (594, 396, 544, 364),
}
_KLT_HEIGHTS_MM = (147, 213, 280)


def _build_klts() -> dict[str, ContainerModel]:
    out: dict[str, ContainerModel] = {}
    for code, (lo, wo, li, wi) in _KLT_FOOTPRINTS_MM.items():
        for h in _KLT_HEIGHTS_MM:
            name = f"RL-KLT {code}{h}"
            out[name] = ContainerModel(name, lo / 1e3, wo / 1e3, li / 1e3, wi / 1e3, h / 1e3)
    return out


KLT_MODELS: dict[str, ContainerModel] = _build_klts()
"""Built-in KLT sizes by type name ("RL-KLT 3147" = 300 × 200 × 147 mm nominal), blue."""


def klt(name: str) -> ContainerModel:
    """The built-in KLT called ``name`` (e.g. "RL-KLT 4147"); InputError names the known ones."""
    try:
        return KLT_MODELS[name]
    except KeyError:
        known = ", ".join(KLT_MODELS)
        raise InputError(f"unknown container type {name!r}; known types: {known}") from None


@dataclass(frozen=True)
class SlotInsert:
    """A slotted block insert standing on the container floor; slots run along the container y.

    ``slot_count`` slots of ``slot_width`` (m, along x) at ``pitch`` (m, along x), centred in the
    container; the blocks between the slots (and between the outer slots and the end walls) are
    ``height`` tall (m) and leave ``clearance`` (m) to the walls. Parts stand on the container
    floor inside a slot, held roughly vertical by the blocks.
    """

    slot_count: int
    pitch: float
    slot_width: float
    height: float
    clearance: float = 0.001
    rgba: tuple[float, float, float, float] = INSERT_GREY

    def __post_init__(self) -> None:
        if self.slot_count < 1 or not 0 < self.slot_width < self.pitch or self.height <= 0:
            raise InputError(
                "slot insert: need slot_count ≥ 1, 0 < slot_width < pitch and height > 0"
            )

    def slot_x(self) -> F64:
        """Slot centre x coordinates (slot_count,) in the container frame, m."""
        k = np.arange(self.slot_count, dtype=np.float64)
        return (k - (self.slot_count - 1) / 2.0) * self.pitch

    def check_fits(self, container: ContainerModel) -> None:
        """Raise InputError if the insert does not fit inside ``container``."""
        span = (self.slot_count - 1) * self.pitch + self.slot_width
        if span > container.inner_length - 2 * self.clearance:
            raise InputError(
                f"slot insert of {self.slot_count} slots at {self.pitch} m pitch does not fit the "
                f"{container.inner_length} m inner length of {container.name!r}"
            )
        if self.height >= container.inner_height:
            raise InputError(f"slot insert is taller than the inner depth of {container.name!r}")

    def boxes(self, container: ContainerModel) -> tuple[Box, ...]:
        """Insert blocks (container frame): the material between and beside the slots."""
        self.check_fits(container)
        xs = self.slot_x()
        w = self.slot_width / 2
        edges = [-container.inner_length / 2 + self.clearance]
        for x in xs:
            edges += [float(x - w), float(x + w)]
        edges.append(container.inner_length / 2 - self.clearance)
        y = container.inner_width / 2 - self.clearance
        z0, z1 = container.floor_z, container.floor_z + self.height
        out = []
        for k in range(0, len(edges), 2):
            if edges[k + 1] - edges[k] > 1e-6:
                out.append(
                    _box_from_bounds(f"insert_{k // 2}", [edges[k], -y, z0], [edges[k + 1], y, z1])
                )
        return tuple(out)

    def T_box_slots(self, container: ContainerModel) -> F64:
        """Slot frames (slot_count, 4, 4) in the container frame.

        Each frame sits at the slot centre on the floor's top face; x along the slot (container
        +y), y across the slot (container −x), z up. A support whose part frame coincides with it
        stands upright in the slot.
        """
        self.check_fits(container)
        R = rot_z(np.pi / 2)
        return np.stack(
            [T_from_Rt(R, np.array([x, 0.0, container.floor_z])) for x in self.slot_x()]
        )


SUPPORT_INSERT = SlotInsert(slot_count=4, pitch=0.080, slot_width=0.014, height=0.045)
"""Insert for Engine Supports in an RL-KLT 4147: 4 slots 14 mm wide (plate 7 mm) at 80 mm pitch
(wider than the 55 mm ES2 flange plus the plate), 45 mm tall (below the lowest rib or boss,
55 mm)."""


def slotted_insert(slots: int, pitch: float) -> SlotInsert:
    """A scenario's insert: ``slots`` slots at ``pitch`` m, with the slot width and block height
    of :data:`SUPPORT_INSERT`."""
    return SlotInsert(
        slot_count=slots,
        pitch=pitch,
        slot_width=SUPPORT_INSERT.slot_width,
        height=SUPPORT_INSERT.height,
    )
