"""Inflated costmap and SE(2) footprint checks for the rectangular holonomic base.

Costs follow Nav2's inflation layer: 254 lethal (an obstacle cell), 253 inscribed (the base's
centre here always puts the footprint into an obstacle), ``252·exp(−k·(d − r_inscribed))`` out to
the inflation radius, 0 beyond; unknown cells count as obstacles unless told otherwise.
``clearance`` is a lower bound of the distance from a cell centre to any obstacle cell (its
square, not its centre), so ``clearance > circumscribed radius`` proves a pose free at any yaw.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba as nb
import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import distance_transform_edt

from kittingbot.navigation.records import Footprint, OccupancyGrid

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]
U8 = NDArray[np.uint8]

LETHAL = 254
INSCRIBED = 253
MAX_NON_OBSTACLE = 252


@dataclass(frozen=True)
class CostmapParams:
    """Inflation parameters: obstacle threshold in percent, inflation radius in m (≥ the
    circumscribed radius is sensible), cost scaling factor k in 1/m, and ``n_yaw`` yaw bins over
    a half turn for the per-cell footprint table."""

    occupied_threshold: int = 65
    unknown_is_obstacle: bool = True
    inflation_radius: float = 1.0
    cost_scaling: float = 5.0
    n_yaw: int = 36


@dataclass(frozen=True)
class Costmap:
    """A 2-D costmap over the grid of an :class:`OccupancyGrid` (same ``[iy, ix]`` indexing).

    lethal: (h, w) bool obstacle cells; boundary: those with a free 4-neighbour. clearance: (h, w)
    float64 in m (lower bound, 0 on obstacles). cost: (h, w) uint8 Nav2 costs. yaw_free:
    (h, w, n_yaw) bool, True where the footprint centred on the cell centre with yaw ``j·π/n_yaw``
    (and, by symmetry, that plus π) is free (the planner prunes cells without any free yaw).
    resolution in m, origin_xy (2,) world of the grid corner, footprint of the base, and the
    parameters it was built with.
    """

    lethal: NDArray[np.bool_]
    boundary: NDArray[np.bool_]
    clearance: F64
    cost: U8
    yaw_free: NDArray[np.bool_]
    resolution: float
    origin_xy: tuple[float, float]
    footprint: Footprint
    params: CostmapParams = field(default_factory=CostmapParams)

    @property
    def shape(self) -> tuple[int, int]:
        """(h, w) in cells."""
        return (int(self.lethal.shape[0]), int(self.lethal.shape[1]))

    @property
    def any_yaw_free(self) -> NDArray[np.bool_]:
        """(h, w) True where some yaw fits the footprint (cached)."""
        cached: NDArray[np.bool_] | None = self.__dict__.get("_any_yaw_free")
        if cached is None:
            cached = np.asarray(self.yaw_free.any(axis=2), dtype=np.bool_)
            object.__setattr__(self, "_any_yaw_free", cached)
        return cached

    @property
    def n_yaw(self) -> int:
        """Number of yaw bins over a half turn in ``yaw_free``."""
        return int(self.yaw_free.shape[2])

    def to_cell(self, xy_world: F64) -> NDArray[np.int64]:
        """(n, 2) cell indices (ix, iy) of world points (n, 2)."""
        return np.floor(
            (np.atleast_2d(xy_world) - np.array(self.origin_xy)) / self.resolution
        ).astype(np.int64)

    def to_world(self, ixy: NDArray[np.int64]) -> F64:
        """(n, 2) world centres of cells (n, 2) given as (ix, iy)."""
        return np.array(self.origin_xy) + (np.atleast_2d(ixy) + 0.5) * self.resolution

    def contains(self, xy_world: F64) -> NDArray[np.bool_]:
        """(n,) whether world points (n, 2) lie on the grid."""
        c = self.to_cell(xy_world)
        h, w = self.shape
        return (c[:, 0] >= 0) & (c[:, 0] < w) & (c[:, 1] >= 0) & (c[:, 1] < h)


def _inflate(
    lethal: NDArray[np.bool_], resolution: float, footprint: Footprint, params: CostmapParams
) -> tuple[F64, U8]:
    if lethal.any():
        d_cells = distance_transform_edt(~lethal)
        clearance = np.maximum(np.asarray(d_cells) * resolution - resolution * np.sqrt(0.5), 0.0)
    else:
        clearance = np.full(lethal.shape, np.inf)
    clearance[lethal] = 0.0
    r_in = footprint.inscribed_radius
    cost = np.zeros(lethal.shape, dtype=np.uint8)
    band = (clearance > r_in) & (clearance <= params.inflation_radius)
    cost[band] = np.floor(
        MAX_NON_OBSTACLE * np.exp(-params.cost_scaling * (clearance[band] - r_in))
    ).astype(np.uint8)
    cost[clearance <= r_in] = INSCRIBED
    cost[lethal] = LETHAL
    return clearance, cost


@nb.njit(cache=True)
def _yaw_table(
    boundary: NDArray[np.bool_],
    xy: F64,
    ox: float,
    oy: float,
    res: float,
    ex: float,
    ey: float,
    n_yaw: int,
) -> NDArray[np.bool_]:
    """(m, n_yaw) True where no boundary obstacle cell centre lies in the rectangle of half
    extents (ex, ey) centred on ``xy[k]`` (world, m) with yaw j·π/n_yaw."""
    h, w = boundary.shape
    m = xy.shape[0]
    out = np.ones((m, n_yaw), dtype=np.bool_)
    cs = np.cos(np.pi / n_yaw * np.arange(n_yaw))
    sn = np.sin(np.pi / n_yaw * np.arange(n_yaw))
    r = np.sqrt(ex * ex + ey * ey)
    for k in range(m):
        x, y = xy[k, 0], xy[k, 1]
        i0 = max(int(np.floor((x - r - ox) / res)), 0)
        i1 = min(int(np.floor((x + r - ox) / res)), w - 1)
        j0 = max(int(np.floor((y - r - oy) / res)), 0)
        j1 = min(int(np.floor((y + r - oy) / res)), h - 1)
        for j in range(j0, j1 + 1):
            cy = oy + (j + 0.5) * res - y
            for i in range(i0, i1 + 1):
                if not boundary[j, i]:
                    continue
                cx = ox + (i + 0.5) * res - x
                if cx * cx + cy * cy > r * r:
                    continue
                for q in range(n_yaw):
                    if abs(cs[q] * cx + sn[q] * cy) <= ex and abs(-sn[q] * cx + cs[q] * cy) <= ey:
                        out[k, q] = False
    return out


def free_yaws(
    costmap: Costmap, xy_world: F64, n_yaw: int, extra_growth: float = 0.0
) -> NDArray[np.bool_]:
    """(n, n_yaw) True where the footprint at ``xy_world`` (n, 2) with yaw j·π/n_yaw (or that
    plus π: the rectangle is symmetric) is free, grown by ``extra_growth`` m on every side.

    Only boundary obstacle cells are tested: a convex footprint whose centre is free and which
    holds an obstacle cell holds a boundary one. Points whose cell is an obstacle give False.
    """
    xy = np.ascontiguousarray(np.atleast_2d(xy_world), dtype=np.float64)
    hx, hy = costmap.footprint.half_extents
    g = costmap.resolution * np.sqrt(0.5) + extra_growth  # obstacle cells are squares
    out = _yaw_table(
        costmap.boundary,
        xy,
        costmap.origin_xy[0],
        costmap.origin_xy[1],
        costmap.resolution,
        hx + g,
        hy + g,
        n_yaw,
    )
    inside = costmap.contains(xy)
    c = costmap.to_cell(xy)
    on_obstacle = np.zeros(len(xy), dtype=np.bool_)
    on_obstacle[inside] = costmap.lethal[c[inside, 1], c[inside, 0]]
    out[on_obstacle | ~inside] = False
    return out


def _boundary(lethal: NDArray[np.bool_]) -> NDArray[np.bool_]:
    inner = lethal.copy()
    inner[1:-1, 1:-1] = (
        lethal[1:-1, 1:-1]
        & lethal[:-2, 1:-1]
        & lethal[2:, 1:-1]
        & lethal[1:-1, :-2]
        & lethal[1:-1, 2:]
    )
    return lethal & ~inner


def _fill_yaw_free(cm: Costmap, region: NDArray[np.bool_]) -> None:
    """Recompute ``cm.yaw_free`` in place for the cells of ``region`` (h, w)."""
    n_yaw = cm.yaw_free.shape[2]
    fp = cm.footprint
    grow = cm.resolution * np.sqrt(0.5)
    cm.yaw_free[region & (cm.clearance > fp.circumscribed_radius + grow)] = True
    cm.yaw_free[region & (cm.clearance <= fp.inscribed_radius)] = False
    iy, ix = np.nonzero(
        region
        & (cm.clearance > fp.inscribed_radius)
        & (cm.clearance <= fp.circumscribed_radius + grow)
    )
    if iy.size:
        cm.yaw_free[iy, ix] = free_yaws(cm, cm.to_world(np.column_stack([ix, iy])), n_yaw)


def build_costmap(
    grid: OccupancyGrid, footprint: Footprint, params: CostmapParams | None = None
) -> Costmap:
    """Inflate ``grid`` for ``footprint`` and tabulate the free yaws."""
    params = params or CostmapParams()
    lethal = grid.data >= params.occupied_threshold
    if params.unknown_is_obstacle:
        lethal = lethal | (grid.data < 0)
    clearance, cost = _inflate(lethal, grid.resolution, footprint, params)
    origin = (grid.origin[0], grid.origin[1])
    yaw_free = np.zeros((*lethal.shape, params.n_yaw), dtype=np.bool_)
    cm = Costmap(
        lethal,
        _boundary(lethal),
        clearance,
        cost,
        yaw_free,
        grid.resolution,
        origin,
        footprint,
        params,
    )
    _fill_yaw_free(cm, np.ones(lethal.shape, dtype=np.bool_))
    return cm


def with_obstacle_points(costmap: Costmap, points_world: F64) -> Costmap:
    """A copy of ``costmap`` with the cells holding ``points_world`` (n, 2) marked as obstacles
    (e.g. scan points of a blocking object, for replanning)."""
    params = costmap.params
    lethal = costmap.lethal.copy()
    pts = np.atleast_2d(np.asarray(points_world, dtype=np.float64)).reshape(-1, 2)
    c = costmap.to_cell(pts)[costmap.contains(pts)]
    lethal[c[:, 1], c[:, 0]] = True
    res, fp = costmap.resolution, costmap.footprint
    clearance, cost = _inflate(lethal, res, fp, params)
    # only cells within reach of a new obstacle can change their free yaws
    new = lethal & ~costmap.lethal
    if new.any():
        near = np.asarray(distance_transform_edt(~new)) * res <= fp.circumscribed_radius + 2 * res
    else:
        near = np.zeros(lethal.shape, dtype=np.bool_)
    cm = Costmap(
        lethal,
        _boundary(lethal),
        clearance,
        cost,
        costmap.yaw_free.copy(),
        res,
        costmap.origin_xy,
        fp,
        params,
    )
    _fill_yaw_free(cm, near)
    return cm


@nb.njit(cache=True)
def _footprint_hits(
    lethal: NDArray[np.bool_],
    clearance: F64,
    ox: float,
    oy: float,
    res: float,
    hx: float,
    hy: float,
    poses: F64,
) -> NDArray[np.bool_]:
    h, w = lethal.shape
    n = poses.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    r_c = np.sqrt(hx * hx + hy * hy)
    grow = res * np.sqrt(0.5)
    ex, ey = hx + grow, hy + grow
    for k in range(n):
        x, y, yaw = poses[k, 0], poses[k, 1], poses[k, 2]
        ix, iy = int(np.floor((x - ox) / res)), int(np.floor((y - oy) / res))
        if not (0 <= ix < w and 0 <= iy < h):
            out[k] = True
            continue
        near_edge = (
            x - r_c < ox or y - r_c < oy or x + r_c >= ox + w * res or y + r_c >= oy + h * res
        )
        if clearance[iy, ix] > r_c and not near_edge:
            continue
        c, s = np.cos(yaw), np.sin(yaw)
        # cells whose square can touch the rectangle have their centre inside it grown by grow
        ax = abs(c) * ex + abs(s) * ey  # half extents of the grown rectangle's bounding box
        ay = abs(s) * ex + abs(c) * ey
        i0 = max(int(np.floor((x - ax - ox) / res)), 0)
        i1 = min(int(np.floor((x + ax - ox) / res)), w - 1)
        j0 = max(int(np.floor((y - ay - oy) / res)), 0)
        j1 = min(int(np.floor((y + ay - oy) / res)), h - 1)
        if x - ax < ox or y - ay < oy or x + ax >= ox + w * res or y + ay >= oy + h * res:
            # the footprint may leave the map: test its corners
            for q in range(4):
                cx_ = hx if q < 2 else -hx
                cy_ = hy if q % 2 == 0 else -hy
                px = x + c * cx_ - s * cy_
                py = y + s * cx_ + c * cy_
                if px < ox or py < oy or px >= ox + w * res or py >= oy + h * res:
                    out[k] = True
            if out[k]:
                continue
        hit = False
        for j in range(j0, j1 + 1):
            if hit:
                break
            cy = oy + (j + 0.5) * res - y
            for i in range(i0, i1 + 1):
                if not lethal[j, i]:
                    continue
                cx = ox + (i + 0.5) * res - x
                bx = c * cx + s * cy
                by = -s * cx + c * cy
                if abs(bx) <= ex and abs(by) <= ey:
                    hit = True
                    break
        out[k] = hit
    return out


def footprint_collides(costmap: Costmap, poses_world: F64) -> NDArray[np.bool_]:
    """(n,) True where the padded footprint at poses (n, 3) (x, y, yaw) overlaps an obstacle cell
    or leaves the map. Conservative by at most half a cell diagonal."""
    poses = np.ascontiguousarray(np.atleast_2d(poses_world), dtype=np.float64)
    if poses.shape[1] != 3:
        raise ValueError(f"poses must be (n, 3), got {poses.shape}")
    hx, hy = costmap.footprint.half_extents
    return _footprint_hits(
        costmap.lethal,
        costmap.clearance,
        costmap.origin_xy[0],
        costmap.origin_xy[1],
        costmap.resolution,
        hx,
        hy,
        poses,
    )
