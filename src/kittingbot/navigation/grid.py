"""Occupancy-grid mapping with log-odds from laser scans at known poses, and grid ray casting.

Each beam traverses the cells between the scanner and its end point exactly (Amanatides–Woo
grid walk): the cells it passes get ``l_free``, the end cell gets ``l_occ``, and the log-odds are
clamped to ``[l_min, l_max]`` after every update (so the map can still change).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np
from numpy.typing import NDArray

from kittingbot.core.records import LaserScan
from kittingbot.navigation.records import OCCUPIED, UNKNOWN, OccupancyGrid

F64 = NDArray[np.float64]


def logit(p: float) -> float:
    """Log-odds ln(p / (1 − p)) of a probability."""
    return float(np.log(p / (1.0 - p)))


@dataclass(frozen=True)
class LogOddsParams:
    """Inverse sensor model of the laser: hit/miss probabilities and log-odds clamps.

    ``no_return_free_range`` in m: beams without a return clear the cells up to this range
    (0 leaves them out, the safe choice when absorbing surfaces exist).
    """

    p_hit: float = 0.7
    p_miss: float = 0.4
    l_min: float = -2.0
    l_max: float = 3.5
    no_return_free_range: float = 0.0

    @property
    def l_occ(self) -> float:
        """Log-odds increment of the end cell of a beam."""
        return logit(self.p_hit)

    @property
    def l_free(self) -> float:
        """Log-odds increment (negative) of the cells a beam passes through."""
        return logit(self.p_miss)


@nb.njit(cache=True)
def _walk_len(x0: float, y0: float, x1: float, y1: float) -> int:
    return abs(int(np.floor(x1)) - int(np.floor(x0))) + abs(int(np.floor(y1)) - int(np.floor(y0)))


@nb.njit(cache=True)
def _dda_start(
    x: float, y: float, dx: float, dy: float
) -> tuple[int, int, int, int, float, float, float, float]:
    """Grid traversal (Amanatides–Woo) of the ray from (x, y) along (dx, dy), cell units: the
    start cell, the steps, the ray parameter per cell along x and y and to the first x and y
    cell borders."""
    ix, iy = int(np.floor(x)), int(np.floor(y))
    stepx = 1 if dx > 0 else -1
    stepy = 1 if dy > 0 else -1
    tdx = abs(1.0 / dx) if dx != 0.0 else np.inf
    tdy = abs(1.0 / dy) if dy != 0.0 else np.inf
    tmx = ((ix + 1 - x) if dx > 0 else (x - ix)) * tdx if dx != 0.0 else np.inf
    tmy = ((iy + 1 - y) if dy > 0 else (y - iy)) * tdy if dy != 0.0 else np.inf
    return ix, iy, stepx, stepy, tdx, tdy, tmx, tmy


@nb.njit(cache=True)
def _integrate_beams(
    logodds: F64,
    touched: NDArray[np.bool_],
    sx: float,
    sy: float,
    ex: F64,
    ey: F64,
    hit: NDArray[np.bool_],
    l_free: float,
    l_occ: float,
    l_min: float,
    l_max: float,
) -> None:
    """Update ``logodds`` (h, w) in place. Coordinates in cell units (x = column, y = row)."""
    h, w = logodds.shape
    for k in range(ex.shape[0]):
        ix, iy, stepx, stepy, tdx, tdy, tmx, tmy = _dda_start(sx, sy, ex[k] - sx, ey[k] - sy)
        jx, jy = int(np.floor(ex[k])), int(np.floor(ey[k]))
        n = _walk_len(sx, sy, ex[k], ey[k])
        for _ in range(n):
            if 0 <= ix < w and 0 <= iy < h:
                v = logodds[iy, ix] + l_free
                logodds[iy, ix] = min(max(v, l_min), l_max)
                touched[iy, ix] = True
            if tmx < tmy:
                tmx += tdx
                ix += stepx
            else:
                tmy += tdy
                iy += stepy
            if ix == jx and iy == jy:
                break
        if 0 <= jx < w and 0 <= jy < h:
            v = logodds[jy, jx] + (l_occ if hit[k] else l_free)
            logodds[jy, jx] = min(max(v, l_min), l_max)
            touched[jy, jx] = True


class LogOddsMapper:
    """Builds an occupancy grid from laser scans taken at known base poses (world frame).

    The grid covers ``size_m`` = (width along x, height along y) from ``origin_xy`` (m) at
    ``resolution`` m per cell; log-odds start at 0 (p = 0.5, reported as unknown until touched).
    """

    def __init__(
        self,
        size_m: tuple[float, float],
        resolution: float,
        origin_xy: tuple[float, float] = (0.0, 0.0),
        params: LogOddsParams | None = None,
    ) -> None:
        w = int(np.ceil(size_m[0] / resolution - 1e-9))
        h = int(np.ceil(size_m[1] / resolution - 1e-9))
        self.resolution = float(resolution)
        self.origin_xy = (float(origin_xy[0]), float(origin_xy[1]))
        self.params = params or LogOddsParams()
        self.logodds = np.zeros((h, w), dtype=np.float64)
        self.touched = np.zeros((h, w), dtype=np.bool_)

    def update(self, scan: LaserScan, pose_world_base: F64) -> None:
        """Integrate one scan taken with the base at ``pose_world_base`` (x, y, yaw)."""
        pose = np.asarray(pose_world_base, dtype=np.float64)
        if pose.shape != (3,):
            raise ValueError(f"pose_world_base must be (3,), got {pose.shape}")
        c, s = np.cos(pose[2]), np.sin(pose[2])
        R = np.array([[c, -s], [s, c]])
        T = scan.T_base_laser
        sensor_xy = pose[:2] + R @ T[:2, 3]
        yaw_laser = pose[2] + np.arctan2(T[1, 0], T[0, 0])
        r = scan.ranges.astype(np.float64)
        ok = np.isfinite(r) & (r >= scan.range_min) & (r <= scan.range_max)
        hit = ok.copy()
        if self.params.no_return_free_range > 0:
            miss = ~np.isfinite(r)
            r = np.where(miss, self.params.no_return_free_range, r)
            ok |= miss
        a = yaw_laser + scan.angles[ok]
        ends = sensor_xy + r[ok, None] * np.stack([np.cos(a), np.sin(a)], axis=1)
        o = np.array(self.origin_xy)
        sc = (sensor_xy - o) / self.resolution
        ec = (ends - o) / self.resolution
        p = self.params
        _integrate_beams(
            self.logodds,
            self.touched,
            float(sc[0]),
            float(sc[1]),
            np.ascontiguousarray(ec[:, 0]),
            np.ascontiguousarray(ec[:, 1]),
            np.ascontiguousarray(hit[ok]),
            p.l_free,
            p.l_occ,
            p.l_min,
            p.l_max,
        )

    def probability(self) -> F64:
        """(h, w) occupancy probability 1 − 1/(1 + e^l)."""
        return 1.0 - 1.0 / (1.0 + np.exp(self.logodds))

    def to_grid(self) -> OccupancyGrid:
        """The map as an :class:`OccupancyGrid` (untouched cells unknown)."""
        data = np.rint(100.0 * self.probability()).astype(np.int8)
        data[~self.touched] = UNKNOWN
        return OccupancyGrid(data, self.resolution, (self.origin_xy[0], self.origin_xy[1], 0.0))


@nb.njit(cache=True)
def _raycast(occ: NDArray[np.bool_], sx: float, sy: float, angles: F64, max_cells: float) -> F64:
    """Distance in cells from (sx, sy) (cell units) to the first occupied cell along each angle."""
    h, w = occ.shape
    out = np.full(angles.shape[0], np.nan)
    for k in range(angles.shape[0]):
        ix, iy, stepx, stepy, tdx, tdy, tmx, tmy = _dda_start(
            sx, sy, np.cos(angles[k]), np.sin(angles[k])
        )
        t = 0.0
        while t <= max_cells:
            if not (0 <= ix < w and 0 <= iy < h):
                break
            if occ[iy, ix]:
                out[k] = t
                break
            if tmx < tmy:
                t = tmx
                tmx += tdx
                ix += stepx
            else:
                t = tmy
                tmy += tdy
                iy += stepy
    return out


def raycast(
    occupied: NDArray[np.bool_],
    resolution: float,
    origin_xy: tuple[float, float],
    sensor_xy_world: F64,
    angles_world: F64,
    range_max: float,
) -> F64:
    """Ranges (n,) in m from a sensor at ``sensor_xy_world`` (2,) along world-frame beam angles.

    A beam stops where it enters the first cell with ``occupied[iy, ix]``; NaN when it leaves the
    grid or exceeds ``range_max`` m first. A sensor inside an occupied cell returns 0.
    """
    s = (np.asarray(sensor_xy_world, dtype=np.float64) - np.array(origin_xy)) / resolution
    r = _raycast(
        np.ascontiguousarray(occupied, dtype=np.bool_),
        float(s[0]),
        float(s[1]),
        np.ascontiguousarray(angles_world, dtype=np.float64),
        range_max / resolution,
    )
    r *= resolution
    r[r > range_max] = np.nan
    return r


def downsample(grid: OccupancyGrid, factor: int) -> OccupancyGrid:
    """A grid ``factor`` times coarser: each coarse cell takes the highest known occupancy of its
    fine cells (obstacles never shrink), unknown if all of them are unknown. Edges that do not
    fill a coarse cell are padded with unknown."""
    if factor < 1:
        raise ValueError(f"factor must be ≥ 1, got {factor}")
    if factor == 1:
        return grid
    h, w = grid.shape
    H, W = -(-h // factor), -(-w // factor)
    pad = np.full((H * factor, W * factor), UNKNOWN, dtype=np.int8)
    pad[:h, :w] = grid.data
    blocks = pad.reshape(H, factor, W, factor).swapaxes(1, 2).reshape(H, W, factor * factor)
    data = blocks.max(axis=2).astype(np.int8)  # unknown (-1) only wins when all are unknown
    return OccupancyGrid(data, grid.resolution * factor, grid.origin)


def mark_boxes(
    grid: OccupancyGrid, centers_xy: F64, sizes_xy: F64, yaws: F64, value: int = OCCUPIED
) -> OccupancyGrid:
    """A copy of ``grid`` with every cell that overlaps one of the rectangles (centres (m, 2),
    full sizes (m, 2) along their own axes, yaws (m,), world frame) set to ``value``.

    Use it for keep-out zones the scanners cannot see, e.g. table tops above the scan plane
    (the laser only sees the legs, but the base must not drive under the top).
    """
    h, w = grid.shape
    res = grid.resolution
    px = grid.origin[0] + (np.arange(w)[None, :] + 0.5) * res
    py = grid.origin[1] + (np.arange(h)[:, None] + 0.5) * res
    data = grid.data.copy()
    for c, sz, yaw in zip(
        np.atleast_2d(centers_xy), np.atleast_2d(sizes_xy), np.atleast_1d(yaws), strict=True
    ):
        cs, sn = np.cos(yaw), np.sin(yaw)
        lx = cs * (px - c[0]) + sn * (py - c[1])
        ly = -sn * (px - c[0]) + cs * (py - c[1])
        grow = 0.5 * res * (abs(cs) + abs(sn))  # a cell square overlapping the box
        data[(np.abs(lx) < 0.5 * sz[0] + grow) & (np.abs(ly) < 0.5 * sz[1] + grow)] = value
    return OccupancyGrid(data, res, grid.origin)
