"""Synthetic planar worlds for tests and examples: rectangles rasterized into an occupancy grid,
and laser scans ray-cast against their exact edges (not against the grid), with range noise.

Scanner mounting of the KMR base (assumption, after KUKA's brochure: two scanners on opposite
corners, 270° each): front-left and rear-right corners, facing outwards at ±45°/∓135°.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from kittingbot.core.records import LaserScan
from kittingbot.core.transforms import se2_to_T
from kittingbot.navigation.docking import raycast_circles, raycast_segments
from kittingbot.navigation.grid import mark_boxes
from kittingbot.navigation.records import FREE, Footprint, OccupancyGrid

F64 = NDArray[np.float64]


def room_boxes(
    size_x: float, size_y: float, thickness: float = 0.1, center: tuple[float, float] = (0.0, 0.0)
) -> tuple[F64, F64, F64]:
    """Four wall boxes (centres (4, 2), sizes (4, 2), yaws (4,)) whose inner faces bound an
    ``size_x`` × ``size_y`` m room about ``center``."""
    cx, cy = center
    hx, hy, t = 0.5 * size_x, 0.5 * size_y, thickness
    centers = np.array(
        [[cx + hx + t / 2, cy], [cx - hx - t / 2, cy], [cx, cy + hy + t / 2], [cx, cy - hy - t / 2]]
    )
    sizes = np.array(
        [[t, size_y + 2 * t], [t, size_y + 2 * t], [size_x + 2 * t, t], [size_x + 2 * t, t]]
    )
    return centers, sizes, np.zeros(4)


def grid_from_boxes(
    centers_xy: F64,
    sizes_xy: F64,
    yaws: F64,
    size_m: tuple[float, float],
    resolution: float,
    origin_xy: tuple[float, float],
) -> OccupancyGrid:
    """Grid with every cell that overlaps a rectangle occupied and the rest free."""
    w = round(size_m[0] / resolution)
    h = round(size_m[1] / resolution)
    free = OccupancyGrid(
        np.full((h, w), FREE, dtype=np.int8), resolution, (origin_xy[0], origin_xy[1], 0.0)
    )
    return mark_boxes(free, centers_xy, sizes_xy, yaws)


def corner_laser_mounts(fp: Footprint, inset: float = 0.05) -> tuple[F64, F64]:
    """``T_base_laser`` (4, 4) of scanners at the front-left and rear-right corners of the
    footprint, ``inset`` m inside them, 0.2 m above the floor."""
    x, y = 0.5 * fp.length - inset, 0.5 * fp.width - inset
    return (se2_to_T(x, y, np.pi / 4, 0.2), se2_to_T(-x, -y, -3 * np.pi / 4, 0.2))


def synth_scan(
    segments_world: F64,
    pose_world_base: F64,
    T_base_laser: F64,
    rng: np.random.Generator,
    noise_std: float = 0.01,
    n_beams: int = 541,
    fov: float = float(np.deg2rad(270.0)),
    range_min: float = 0.05,
    range_max: float = 20.0,
    stamp: float = 0.0,
    name: str = "",
    circles_world: F64 | None = None,
) -> LaserScan:
    """A scan of the segments (m, 2, 2) and circles (k, 3) from a base at ``pose_world_base``
    (x, y, yaw), Gaussian range noise of ``noise_std`` m."""
    pose = np.asarray(pose_world_base, dtype=np.float64)
    T_world_base = se2_to_T(pose[0], pose[1], pose[2])
    T_world_laser = T_world_base @ T_base_laser
    yaw = float(np.arctan2(T_world_laser[1, 0], T_world_laser[0, 0]))
    inc = fov / (n_beams - 1)
    angles = -0.5 * fov + inc * np.arange(n_beams, dtype=np.float64)
    r = raycast_segments(T_world_laser[:2, 3], yaw + angles, segments_world, range_max)
    if circles_world is not None and len(circles_world):
        rc = raycast_circles(T_world_laser[:2, 3], yaw + angles, circles_world, range_max)
        r = np.fmin(r, rc)
    r = r + noise_std * rng.standard_normal(n_beams)
    r[(r < range_min) | (r > range_max)] = np.nan
    return LaserScan(
        r.astype(np.float32), -0.5 * fov, inc, range_min, range_max, T_base_laser, stamp, name
    )
