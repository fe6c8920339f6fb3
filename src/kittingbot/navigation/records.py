"""Typed records of the navigation layer (frozen dataclasses; shapes, units and frames below).

Grid convention (as ROS ``nav_msgs/OccupancyGrid``): cell ``[iy, ix]`` covers the world square
``[x0 + ix·res, x0 + (ix+1)·res) × [y0 + iy·res, y0 + (iy+1)·res)``; row 0 is the lowest y. The
map origin has no rotation (rotated origins are refused).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from kittingbot.config.robot import BaseSpec

F64 = NDArray[np.float64]
I8 = NDArray[np.int8]
U8 = NDArray[np.uint8]
F32 = NDArray[np.float32]

#: Occupancy values as in ``nav_msgs/OccupancyGrid``.
UNKNOWN = -1
FREE = 0
OCCUPIED = 100


@dataclass(frozen=True)
class OccupancyGrid:
    """An occupancy map in the world frame.

    data: (h, w) int8, -1 unknown, 0..100 occupancy probability in percent (``data[iy, ix]``).
    resolution: cell side in m. origin: (x0, y0, yaw0) world pose of the lower-left corner of cell
    (0, 0) in m, rad; yaw0 must be 0.
    """

    data: I8
    resolution: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.data.ndim != 2 or self.data.dtype != np.int8:
            raise ValueError(f"data must be (h, w) int8, got {self.data.shape} {self.data.dtype}")
        if not self.resolution > 0:
            raise ValueError(f"resolution must be > 0 m, got {self.resolution}")
        if abs(self.origin[2]) > 1e-9:
            raise ValueError("rotated map origins are not supported (origin yaw must be 0)")

    @property
    def shape(self) -> tuple[int, int]:
        """(h, w) in cells."""
        return (int(self.data.shape[0]), int(self.data.shape[1]))

    @property
    def size_m(self) -> tuple[float, float]:
        """(width along x, height along y) in m."""
        return (self.data.shape[1] * self.resolution, self.data.shape[0] * self.resolution)

    def occupied(self, threshold: int = 65) -> NDArray[np.bool_]:
        """(h, w) bool: cells with occupancy ≥ ``threshold`` percent."""
        return self.data >= threshold

    def world_to_cell(self, xy_world: F64) -> NDArray[np.int64]:
        """Cell indices (n, 2) as (ix, iy) of world points (n, 2) in m (may lie outside)."""
        xy = np.atleast_2d(xy_world)
        o = np.array(self.origin[:2])
        return np.floor((xy - o) / self.resolution).astype(np.int64)

    def cell_to_world(self, ixy: NDArray[np.int64]) -> F64:
        """World coordinates (n, 2) in m of the centres of cells (n, 2) given as (ix, iy)."""
        o = np.array(self.origin[:2])
        return o + (np.atleast_2d(ixy).astype(np.float64) + 0.5) * self.resolution


@dataclass(frozen=True)
class Footprint:
    """Rectangular base footprint, centred on the base frame origin, x forward.

    length along x and width along y in m; ``padding`` in m is added on every side for checks.
    A robot's is :meth:`of` its base description.
    """

    length: float
    width: float
    padding: float = 0.02

    @classmethod
    def of(cls, base: BaseSpec, padding: float = 0.02) -> Footprint:
        """The footprint of a robot's base (its description), grown by ``padding`` m."""
        return cls(base.footprint_m[0], base.footprint_m[1], padding)

    @property
    def half_extents(self) -> tuple[float, float]:
        """(half length, half width) in m including padding."""
        return (0.5 * self.length + self.padding, 0.5 * self.width + self.padding)

    @property
    def inscribed_radius(self) -> float:
        """Radius in m of the largest circle about the origin inside the padded footprint."""
        return min(self.half_extents)

    @property
    def circumscribed_radius(self) -> float:
        """Radius in m of the smallest circle about the origin containing the padded footprint."""
        hx, hy = self.half_extents
        return float(np.hypot(hx, hy))


@dataclass(frozen=True)
class MotionLimits:
    """Speed and acceleration limits of the holonomic base (base frame).

    v_max m/s (norm of the planar velocity), a_max m/s², w_max rad/s, alpha_max rad/s². A
    robot's are :meth:`of` its base description.
    """

    v_max: float
    a_max: float
    w_max: float
    alpha_max: float

    @classmethod
    def of(cls, base: BaseSpec) -> MotionLimits:
        """The limits of a robot's base (its description)."""
        return cls(
            v_max=base.max_speed_mps,
            a_max=base.max_accel_mps2,
            w_max=base.max_yaw_rate_radps,
            alpha_max=base.max_yaw_accel_radps2,
        )


@dataclass(frozen=True)
class Path2D:
    """A planar path in the world frame.

    poses: (n, 3) as x, y in m and yaw in rad, n ≥ 1, first = start, last = goal.
    """

    poses: F64

    def __post_init__(self) -> None:
        if self.poses.ndim != 2 or self.poses.shape[1] != 3 or self.poses.shape[0] < 1:
            raise ValueError(f"poses must be (n ≥ 1, 3), got {self.poses.shape}")

    @property
    def length(self) -> float:
        """Length in m of the polyline through the positions."""
        return float(np.sum(np.linalg.norm(np.diff(self.poses[:, :2], axis=0), axis=1)))

    def resampled(self, step: float) -> Path2D:
        """The same path with vertices at most ``step`` m apart (yaw on the shortest arc)."""
        out = [self.poses[:1]]
        for a, b in zip(self.poses[:-1], self.poses[1:], strict=True):
            n = max(1, int(np.ceil(np.hypot(*(b[:2] - a[:2])) / step)))
            s = np.arange(1, n + 1)[:, None] / n
            dyaw = (b[2] - a[2] + np.pi) % (2 * np.pi) - np.pi
            seg = np.hstack([a[:2] + s * (b[:2] - a[:2]), a[2] + s * dyaw])
            seg[:, 2] = (seg[:, 2] + np.pi) % (2 * np.pi) - np.pi
            out.append(seg)
        return Path2D(np.vstack(out))


class PathPlanStatus(enum.Enum):
    """Outcome of a global planning request."""

    SUCCESS = "success"
    START_IN_COLLISION = "start_in_collision"
    GOAL_IN_COLLISION = "goal_in_collision"
    OUT_OF_MAP = "out_of_map"
    UNREACHABLE = "unreachable"
    FOOTPRINT_COLLISION = "footprint_collision"


@dataclass(frozen=True)
class PathPlanResult:
    """Result of :func:`kittingbot.navigation.global_planner.plan`.

    ``path`` is None unless status is SUCCESS (then it is collision-free for the footprint).
    ``cost`` is the grid search cost (m, weighted by the costmap), ``length`` the path length in m,
    ``expansions`` the number of expanded cells, ``time_s`` the wall time, ``reason`` a sentence,
    ``repairs`` how often a footprint collision blocked cells and the search ran again.
    """

    status: PathPlanStatus
    path: Path2D | None
    cost: float
    length: float
    expansions: int
    time_s: float
    reason: str = ""
    repairs: int = 0

    @property
    def ok(self) -> bool:
        """True if a path was found."""
        return self.status is PathPlanStatus.SUCCESS


@dataclass(frozen=True)
class LocalizationEstimate:
    """Pose estimate of the base in the map (world) frame.

    pose: (3,) x, y in m, yaw in rad. covariance: (3, 3) in m², m·rad, rad² (order x, y, yaw).
    ``score`` is the mean likelihood (0..1) of the scan points in the map, ``n_points`` how many
    scan points were matched, ``stamp`` in s.
    """

    pose: F64
    covariance: F64
    score: float
    n_points: int
    stamp: float

    @property
    def sigma(self) -> F64:
        """(3,) standard deviations (m, m, rad)."""
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))


class CommandMode(enum.Enum):
    """Why the local controller sent its command."""

    FOLLOW = "follow"  # path following at full speed
    SLOW = "slow"  # speed reduced by nearby obstacles or the goal approach
    AVOID = "avoid"  # deviating from the path around an obstacle
    YIELD = "yield"  # stopped, waiting for an obstacle to move
    BLOCKED = "blocked"  # stopped for longer than the patience: the global planner should replan
    ARRIVED = "arrived"  # at the goal within tolerance, stopped


@dataclass(frozen=True)
class BaseCommand:
    """Velocity command for the holonomic base.

    twist_base: (3,) vx, vy in m/s and wz in rad/s in the base frame. ``clearance`` in m is the
    smallest distance from the footprint to a scan point (inf without points).
    """

    twist_base: F64
    mode: CommandMode
    stamp: float
    clearance: float = float("inf")
