"""What the robot knows of its surroundings from the scenario's layout, as points for the arm
planner's scene."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from kittingbot.config.schema import Scenario
from kittingbot.navigation import ScenarioMap

F64 = NDArray[np.float64]

LAYOUT_SPACING_M = 0.02
"""m: spacing of the points sampled on the known layout's surfaces."""


def _grid(lo: F64, hi: F64, step: float) -> F64:
    """Points (k, 2) on a regular grid over the rectangle [lo, hi] (2,)."""
    u = np.arange(lo[0], hi[0] + 1e-9, step)
    v = np.arange(lo[1], hi[1] + 1e-9, step)
    U, V = np.meshgrid(u, v)
    return np.c_[U.ravel(), V.ravel()]


def layout_points(scenario: Scenario, smap: ScenarioMap, step: float = LAYOUT_SPACING_M) -> F64:
    """Points (k, 3) m, world, on the surfaces the robot knows from the layout: the room's inner
    wall faces up to the wall height, the table tops and the table legs (columns up to the
    tops). Containers, parts and people are not in it: they are sensed."""
    h_wall = scenario.room.wall_height_m
    pts = []
    for a, b in smap.wall_segments:
        n = max(int(np.linalg.norm(b - a) / step), 1)
        xy = a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)
        for z in np.arange(0.0, h_wall + 1e-9, step):
            pts.append(np.c_[xy, np.full(len(xy), z)])
    for t, c, size, yaw in zip(
        scenario.tables, smap.table_centers, smap.table_sizes, smap.table_yaws, strict=True
    ):
        uv = _grid(-size / 2, size / 2, step)
        R = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
        pts.append(np.c_[uv @ R.T + c, np.full(len(uv), t.size_m[2])])
    legs_per_table = len(smap.leg_circles) // max(len(scenario.tables), 1)
    for k, (x, y, r) in enumerate(smap.leg_circles):
        h_top = scenario.tables[k // legs_per_table].size_m[2]
        ang = np.linspace(0.0, 2 * np.pi, max(int(2 * np.pi * r / step), 6), endpoint=False)
        ring = np.c_[x + r * np.cos(ang), y + r * np.sin(ang)]
        for z in np.arange(0.0, h_top + 1e-9, step):
            pts.append(np.c_[ring, np.full(len(ring), z)])
    return np.concatenate(pts) if pts else np.zeros((0, 3))
