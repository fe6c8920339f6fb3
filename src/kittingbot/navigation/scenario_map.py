"""The navigation maps of a scenario's layout: what the base's scanners see, and where it may drive.

The laser scanners scan a plane 0.2 m above the floor: they see the room's walls and the table
legs, never the table tops (0.7–0.8 m) nor the containers on them. So the localization map holds
walls and legs only, while the planning map adds each table top as a keep-out zone (the base must
not drive under a top it cannot see). Docking matches scans against the exact features: the
walls' inner faces as segments and the legs as circles.

The leg geometry is the tables' model in :mod:`kittingbot.assets.tables`, which the twin builds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from kittingbot.assets.tables import TABLE_LEG_INSET_M, TABLE_LEG_RADIUS_M
from kittingbot.config.schema import Scenario
from kittingbot.navigation.docking import corner_circles, segments_from_boxes
from kittingbot.navigation.grid import mark_boxes
from kittingbot.navigation.records import FREE, OccupancyGrid
from kittingbot.navigation.synthetic import room_boxes

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class ScenarioMap:
    """The maps and docking features of a scenario layout, world frame.

    grid: walls and legs as the scanners see them (localization map), ``resolution`` m per cell.
    planning_grid: ``grid`` with the table tops marked occupied (keep-out for the costmap).
    wall_segments (4, 2, 2): the room's inner wall faces, m. leg_circles (4t, 3): (x, y, r) of the
    table legs, m. table_centers (t, 2) m, table_sizes (t, 2) m (length, width of the top),
    table_yaws (t,) rad: the tops, in scenario order.
    """

    grid: OccupancyGrid
    planning_grid: OccupancyGrid
    wall_segments: F64
    leg_circles: F64
    table_centers: F64
    table_sizes: F64
    table_yaws: F64


def table_boxes(scenario: Scenario) -> tuple[F64, F64, F64]:
    """Table tops as rectangles: centres (t, 2) m, sizes (t, 2) m, yaws (t,) rad."""
    centers = np.array([t.centre_m for t in scenario.tables], dtype=np.float64).reshape(-1, 2)
    sizes = np.array([t.size_m[:2] for t in scenario.tables], dtype=np.float64).reshape(-1, 2)
    yaws = np.array([t.yaw for t in scenario.tables], dtype=np.float64)
    return centers, sizes, yaws


def build_scenario_map(
    scenario: Scenario, resolution: float = 0.0125, margin: float = 0.1
) -> ScenarioMap:
    """Rasterize the scenario's walls and table legs at ``resolution`` m; the grid covers the
    room, its walls and ``margin`` m beyond; every other cell is free."""
    sx, sy = scenario.room.size_m
    t = scenario.room.wall_thickness_m
    ext = (sx + 2 * (t + margin), sy + 2 * (t + margin))
    w, h = int(np.ceil(ext[0] / resolution - 1e-9)), int(np.ceil(ext[1] / resolution - 1e-9))
    origin = (-0.5 * w * resolution, -0.5 * h * resolution, 0.0)
    empty = OccupancyGrid(np.full((h, w), FREE, dtype=np.int8), resolution, origin)
    wc, ws, wy = room_boxes(sx, sy, t)
    tc, ts, ty = table_boxes(scenario)
    legs = corner_circles(tc, ts, ty, TABLE_LEG_INSET_M, TABLE_LEG_RADIUS_M)
    leg_sq = np.full((len(legs), 2), 2.0 * TABLE_LEG_RADIUS_M)
    grid = mark_boxes(
        empty,
        np.vstack([wc, legs[:, :2]]),
        np.vstack([ws, leg_sq]),
        np.concatenate([wy, np.zeros(len(legs))]),
    )
    planning = mark_boxes(grid, tc, ts, ty)
    walls = segments_from_boxes(np.zeros((1, 2)), np.array([[sx, sy]]), np.zeros(1))
    return ScenarioMap(grid, planning, walls, legs, tc, ts, ty)
