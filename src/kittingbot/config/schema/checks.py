"""Cross-field checks of a scenario: names, tables in the room, containers on their tables, the
robot's start, people's paths and reaches, the kit's stock, sensor rates.

Each check returns ``(loc, reason)`` pairs with ``loc`` relative to the scenario, for
:func:`~kittingbot.config.schema.fields.fail`.
"""

from __future__ import annotations

import numpy as np

from kittingbot.config.schema.constants import WORKER_RADIUS_M, WORKER_REACH_M
from kittingbot.config.schema.fields import EPS, Loc
from kittingbot.config.schema.geometry import PlanarRect, fmt_m
from kittingbot.config.schema.sections import (
    Container,
    Kit,
    Robot,
    Room,
    Sensors,
    SimSettings,
    Table,
    Worker,
)

Errors = list[tuple[Loc, str]]


def _table(tables: tuple[Table, ...], name: str) -> Table:
    return next(t for t in tables if t.name == name)


def container_rect(table: Table, c: Container, margin: float = 0.0) -> PlanarRect:
    """Footprint of container ``c`` on ``table`` in the world plane, grown by ``margin`` m."""
    centre = np.asarray(table.centre_m) + table.rect().R @ np.asarray(c.offset_m)
    half = np.asarray(c.size.outer_m[:2]) / 2.0
    return PlanarRect(centre, table.yaw + c.yaw, half + margin)


def sensor_rates(sensors: Sensors, sim: SimSettings) -> Errors:
    """Each sensor rate no faster than the physics."""
    errors: Errors = []
    rate_limit_hz = 1.0 / sim.timestep_s
    for field in ("ptss_rate_hz", "wrist_rate_hz", "laser_rate_hz"):
        rate = getattr(sensors, field)
        if rate > rate_limit_hz + EPS:
            errors.append(
                (
                    ("sensors", field),
                    f"{rate:g} Hz is faster than the physics "
                    f"({rate_limit_hz:g} Hz at a {sim.timestep_s:g} s timestep)",
                )
            )
    return errors


def tables(room: Room, tables: tuple[Table, ...]) -> Errors:
    """Each table inside the room, no two overlapping."""
    errors: Errors = []
    room_rect = room.rect()
    rects = [t.rect() for t in tables]
    for i, (t, r) in enumerate(zip(tables, rects, strict=True)):
        out = room_rect.overhang(r.corners())
        if out > EPS:
            errors.append(
                (
                    ("tables", i, "centre_m"),
                    f"table '{t.name}' reaches {fmt_m(out)} beyond the room's walls",
                )
            )
        for j in range(i):
            if r.overlaps(rects[j]):
                errors.append(
                    (
                        ("tables", i, "centre_m"),
                        f"table '{t.name}' overlaps table '{tables[j].name}'",
                    )
                )
    return errors


def containers(tables: tuple[Table, ...], containers: tuple[Container, ...]) -> Errors:
    """Each container on a known table, on its top and clear of its neighbours for every
    placement-jitter draw."""
    errors: Errors = []
    known = [t.name for t in tables]
    placed: list[tuple[Container, PlanarRect]] = []
    for i, c in enumerate(containers):
        if c.table not in known:
            errors.append(
                (
                    ("containers", i, "table"),
                    f"unknown table '{c.table}' (known: {', '.join(known)})",
                )
            )
            continue
        half = (c.size.outer_m[0] / 2.0, c.size.outer_m[1] / 2.0)
        table = _table(tables, c.table)
        swept = container_rect(table, c, c.jitter.bound_m(half))
        out = table.rect().overhang(swept.corners())
        if out > EPS:
            jitter = " with its placement jitter" if c.jitter.bound_m(half) > 0 else ""
            errors.append(
                (
                    ("containers", i, "offset_m"),
                    f"container '{c.name}' ({c.model}) hangs {fmt_m(out)} over the edge of "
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


def robot_start(room: Room, tables: tuple[Table, ...], robot: Robot) -> Errors:
    """The robot's start footprint inside the room and off the tables."""
    errors: Errors = []
    s = robot.start
    footprint = np.asarray(robot.description.base.footprint_m)
    base = PlanarRect(np.array([s.x_m, s.y_m]), s.yaw, footprint / 2.0)
    out = room.rect().overhang(base.corners())
    if out > EPS:
        errors.append(
            (
                ("robot", "start"),
                f"the robot's footprint at the start pose reaches "
                f"{fmt_m(out)} beyond the room's walls",
            )
        )
    errors += [
        (("robot", "start"), f"the robot's start footprint overlaps table '{t.name}'")
        for t in tables
        if base.overlaps(t.rect())
    ]
    return errors


def workers(
    room: Room,
    tables: tuple[Table, ...],
    containers: tuple[Container, ...],
    workers: tuple[Worker, ...],
) -> Errors:
    """People's waypoints inside the room, their paths clear of the tables, a reach into a known
    container within a person's reach of the last waypoint."""
    errors: Errors = []
    room_rect = room.rect()
    inflated = [(t.name, t.rect().inflated(WORKER_RADIUS_M)) for t in tables]
    known = [c.name for c in containers]
    for i, w in enumerate(workers):
        p = np.asarray(w.path_m)
        for k, point in enumerate(p):
            if room_rect.overhang(point, WORKER_RADIUS_M) > EPS:
                errors.append(
                    (
                        ("workers", i, "path_m", k),
                        f"waypoint {k} of worker '{w.name}' is "
                        f"closer than {WORKER_RADIUS_M} m to the room's walls or outside them",
                    )
                )
        n = len(p)
        segments = [(k, k + 1) for k in range(n - 1)]
        for name, r in inflated:
            hits = [b for a, b in segments if r.hit_by_segment(p[a], p[b])]
            if n == 1 and r.overhang(p[0]) <= EPS:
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
        if w.reach.container not in known:
            errors.append(
                (
                    ("workers", i, "reach", "container"),
                    f"unknown container '{w.reach.container}' (known: {', '.join(known)})",
                )
            )
            continue
        c = next(c for c in containers if c.name == w.reach.container)
        if c.table not in {t.name for t in tables}:
            continue
        distance = float(np.linalg.norm(container_rect(_table(tables, c.table), c).centre - p[-1]))
        if distance > WORKER_REACH_M + EPS:
            errors.append(
                (
                    ("workers", i, "path_m", n - 1),
                    f"the last waypoint of worker '{w.name}' is "
                    f"{fmt_m(distance)} from container '{c.name}', farther than the "
                    f"{WORKER_REACH_M} m a person can reach",
                )
            )
    return errors


def kit_slots(kit: Kit, robot: Robot) -> Errors:
    """Each compartment's slot one of the robot's kit boxes."""
    n = len(robot.description.kit.slots)
    return [
        (
            ("kit", "compartments", i, "slot"),
            f"slot {c.slot} does not exist: the robot '{robot.name}' carries {n} kit boxes",
        )
        for i, c in enumerate(kit.compartments)
        if c.slot > n
    ]


def kit_stock(containers: tuple[Container, ...], kit: Kit) -> Errors:
    """Enough parts of each kind in the containers for the kit."""
    errors: Errors = []
    stock: dict[str, int] = {}
    for c in containers:
        stock[c.part.kind] = stock.get(c.part.kind, 0) + c.part.count
    needed: dict[str, int] = {}
    for i, comp in enumerate(kit.compartments):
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


def unique_names(section: str, names: list[str], what: str) -> Errors:
    """Each name used once in its section."""
    first: dict[str, int] = {}
    errors: Errors = []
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
