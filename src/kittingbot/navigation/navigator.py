"""Navigate-to-pose for the holonomic base: localize, plan, follow, replan when blocked, dock.

One object the mission (or the benchmark) drives with sensor data only: every control period it
gets the odometry and the laser scans and returns a :class:`NavStep` with the base command. For a
goal with docking, the global planner brings the base to the staging pose ``backoff`` m before
the goal, then the docking controller makes the last approach against the known line segments
(table edges, walls); the next goal starts by backing out to that staging pose. When the local
planner reports BLOCKED, the current scan is written into the costmap and the path is planned
again (at most ``max_replans`` times per goal).
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from kittingbot.core.records import LaserScan, Odometry
from kittingbot.navigation.costmap import (
    Costmap,
    CostmapParams,
    build_costmap,
    footprint_collides,
    with_obstacle_points,
)
from kittingbot.navigation.docking import DockingController, DockingParams, staging_pose
from kittingbot.navigation.global_planner import PlannerParams, plan
from kittingbot.navigation.grid import downsample
from kittingbot.navigation.local_planner import LocalPlanner, LocalPlannerParams
from kittingbot.navigation.localization import Localizer, LocalizerParams, scan_points_base
from kittingbot.navigation.records import (
    BaseCommand,
    CommandMode,
    Footprint,
    LocalizationEstimate,
    MotionLimits,
    OccupancyGrid,
    PathPlanResult,
)
from kittingbot.navigation.tracking import MovingObstacles, TrackerParams

F64 = NDArray[np.float64]


class NavState(enum.Enum):
    """Where the navigator is with its current goal."""

    IDLE = "idle"
    UNDOCKING = "undocking"
    FOLLOWING = "following"
    DOCKING = "docking"
    SUCCEEDED = "succeeded"
    FAILED = "failed"


@dataclass(frozen=True)
class NavigatorParams:
    """Navigator tuning.

    backoff (m): staging distance before a docking goal. planning_resolution (m): the costmap is
    the map downsampled to about this cell size (localization keeps the full resolution: a 1 cm
    map localizes to a few mm, a 2.5 cm one to about a centimetre). staging_tolerance_xy (m),
    staging_tolerance_yaw (rad): when the docking takes over (near the staging pose, or past it on
    the way into the goal). max_replans per goal. The nested parameters go to the costmap, global
    planner, local planner, localizer, docking and the moving-obstacle tracker.
    """

    backoff: float = 0.15
    planning_resolution: float = 0.025
    staging_tolerance_xy: float = 0.05
    staging_tolerance_yaw: float = float(np.deg2rad(2.0))
    max_replans: int = 5
    costmap: CostmapParams = field(default_factory=CostmapParams)
    planner: PlannerParams = field(default_factory=PlannerParams)
    local: LocalPlannerParams = field(default_factory=LocalPlannerParams)
    localizer: LocalizerParams = field(default_factory=LocalizerParams)
    docking: DockingParams = field(default_factory=DockingParams)
    tracker: TrackerParams = field(default_factory=TrackerParams)


@dataclass(frozen=True)
class NavStep:
    """One control period: the command, the navigator's state, the pose estimate used (map
    frame), the last plan (None before the first) and a reason when FAILED."""

    command: BaseCommand
    state: NavState
    estimate: LocalizationEstimate
    plan: PathPlanResult | None
    reason: str = ""


class Navigator:
    """Navigation stack of the base over a static map (see the module docstring).

    grid: the map (localization uses it at full resolution). segments_world (m, 2, 2) and
    circles_world (k, 3) = (x, y, r): what the scanners see of the tables and walls at their
    height (edges, legs), world frame, for docking; without either, goals are reached by the
    path follower alone (about a centimetre). planning_grid: the map with keep-out zones the
    scanners cannot see (table tops above the scan plane, see ``grid.mark_boxes``) for the
    costmap; default: ``grid``. The outlines of those unseen zones and the corridors that moving
    obstacles are predicted to sweep (:mod:`kittingbot.navigation.tracking`) are added to the
    scan points of the local planner and the docking as virtual obstacles.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        initial_pose: F64,
        initial_covariance: F64,
        segments_world: F64 | None = None,
        circles_world: F64 | None = None,
        *,
        footprint: Footprint,
        limits: MotionLimits,
        params: NavigatorParams | None = None,
        planning_grid: OccupancyGrid | None = None,
    ) -> None:
        self.params = p = params or NavigatorParams()
        self.footprint = footprint
        self.limits = limits
        pgrid = grid if planning_grid is None else planning_grid
        factor = max(1, round(p.planning_resolution / pgrid.resolution))
        self.static_costmap: Costmap = build_costmap(
            downsample(pgrid, factor), self.footprint, p.costmap
        )
        self.keepout_world = keepout_outline(grid, pgrid)
        self.localizer = Localizer(grid, initial_pose, initial_covariance, p.localizer)
        self.tracker = MovingObstacles(self.localizer.field, p.tracker)
        self.local = LocalPlanner(self.footprint, self.limits, p.local)
        have = segments_world is not None or circles_world is not None
        self.docker = (
            DockingController(
                np.zeros((0, 2, 2)) if segments_world is None else segments_world,
                circles_world,
                footprint=self.footprint,
                limits=self.limits,
                params=p.docking,
            )
            if have
            else None
        )
        self.state = NavState.IDLE
        self.goal: F64 | None = None
        self._target: F64 | None = None  # staging pose or the goal itself
        self._undock_to: F64 | None = None  # staging pose of the goal the base is docked at
        self._dock = False
        self._replans = 0
        self._plan: PathPlanResult | None = None
        self._reason = ""
        self._last_twist = np.zeros(3)

    def set_goal(
        self, goal: F64, dock: bool = False, approach_base: tuple[float, float] = (1.0, 0.0)
    ) -> PathPlanResult:
        """Plan to ``goal`` (3,) (map frame); with ``dock`` via the staging pose along
        ``approach_base`` (the direction the base moves into the goal, in the goal's frame)."""
        self.goal = np.asarray(goal, dtype=np.float64).copy()
        self._dock = dock and self.docker is not None
        self._target = self.goal
        if self._dock:
            staging = staging_pose(self.goal, approach_base, self.params.backoff)
            if not footprint_collides(self.static_costmap, staging[None])[0]:
                self._target = staging
            else:
                self._dock = False
        self._replans = 0
        here = self.localizer.estimate.pose
        if self._undock_to is not None and footprint_collides(self.static_costmap, here[None])[0]:
            # docked closer than the padded footprint allows: back out to the staging pose first
            return self._plan_to_target(self.static_costmap, self._undock_to)
        return self._plan_to_target(self.static_costmap)

    def _plan_to_target(self, costmap: Costmap, start: F64 | None = None) -> PathPlanResult:
        assert self._target is not None
        undock = start is not None
        origin = start if start is not None else self.localizer.estimate.pose
        r = plan(costmap, origin, self._target, self.params.planner)
        self._plan = r
        if r.ok and r.path is not None:
            self.local.set_path(r.path)
            self.state = NavState.UNDOCKING if undock else NavState.FOLLOWING
            self._reason = ""
        else:
            self.state = NavState.FAILED
            self._reason = f"planning failed: {r.reason}"
        return r

    def step(self, odom: Odometry, scans: Sequence[LaserScan], stamp: float, dt: float) -> NavStep:
        """Update the estimate with ``odom`` and ``scans`` and command the next ``dt`` s."""
        self.localizer.predict(odom)
        est = self.localizer.correct(scans, stamp)
        pts = scan_points_base(scans)
        # returns inside the base's own outline hit the robot itself (pole, arm): not obstacles
        hx, hy = 0.5 * self.footprint.length, 0.5 * self.footprint.width
        pts = pts[(np.abs(pts[:, 0]) > hx) | (np.abs(pts[:, 1]) > hy)]
        c, s = np.cos(est.pose[2]), np.sin(est.pose[2])
        self.tracker.update(pts @ np.array([[c, s], [-s, c]]) + est.pose[:2], est.pose[:2], stamp)
        # virtual obstacles: unseen keep-out outlines and where moving obstacles are heading
        keep = np.vstack(
            [
                points_near_base(self.keepout_world, est.pose),
                points_near_base(self.tracker.predicted_points(), est.pose),
            ]
        )
        # accelerations are limited from the last command, which the drives track within the same
        # limits; ramping from the measured twist would let odometry that overstates the speed
        # by more than a_max·dt per period cancel every braking step
        twist = self._last_twist
        stop = BaseCommand(np.zeros(3), CommandMode.YIELD, stamp)
        if self.state is NavState.UNDOCKING:
            assert self.docker is not None and self._undock_to is not None
            ds = self.docker.step(est, twist, pts, self._undock_to, stamp, dt, keep)
            self.localizer.reset(ds.estimate.pose, est.covariance)
            if ds.command.mode is not CommandMode.ARRIVED:
                return self._out(ds.command, ds.estimate)
            self._undock_to = None
            self.state = NavState.FOLLOWING
        if self.state is NavState.FOLLOWING:
            cmd = self.local.step(est.pose, twist, np.vstack([pts, keep]), stamp, dt)
            if self._at_target(est.pose) or cmd.mode is CommandMode.ARRIVED:
                if self._dock:
                    self.state = NavState.DOCKING
                    self._undock_to = self._target
                elif cmd.mode is CommandMode.ARRIVED:
                    self.state = NavState.SUCCEEDED
                    return self._out(cmd, est)
            elif cmd.mode is CommandMode.BLOCKED:
                return self._replan(est, pts, stamp)
            if self.state is NavState.FOLLOWING:
                return self._out(cmd, est)
        if self.state is NavState.DOCKING:
            assert self.docker is not None and self.goal is not None
            ds = self.docker.step(est, twist, pts, self.goal, stamp, dt, keep)
            self.localizer.reset(ds.estimate.pose, est.covariance)
            if ds.command.mode is CommandMode.ARRIVED:
                self.state = NavState.SUCCEEDED
            return self._out(ds.command, ds.estimate)
        return self._out(
            stop
            if self.state is not NavState.SUCCEEDED
            else BaseCommand(np.zeros(3), CommandMode.ARRIVED, stamp),
            est,
        )

    def _at_target(self, pose: F64) -> bool:
        if not self._dock or self._target is None:
            return False
        # near the staging pose, or already past it on the way into the goal
        assert self.goal is not None
        p = self.params
        seg = self.goal[:2] - self._target[:2]
        n = float(np.hypot(*seg))
        q = pose[:2] - self._target[:2]
        along = float(q @ seg) / n if n > 1e-9 else 0.0
        if n <= 1e-9 or along < 0.0:
            d = float(np.hypot(*q))
        else:
            d = abs(float(q[0] * seg[1] - q[1] * seg[0])) / n if along <= n else float("inf")
        e = float(abs((pose[2] - self._target[2] + np.pi) % (2 * np.pi) - np.pi))
        return d < p.staging_tolerance_xy and e < p.staging_tolerance_yaw

    def _replan(self, est: LocalizationEstimate, pts_base: F64, stamp: float) -> NavStep:
        stop = BaseCommand(np.zeros(3), CommandMode.BLOCKED, stamp)
        if self._replans >= self.params.max_replans:
            self.state = NavState.FAILED
            self._reason = f"still blocked after {self._replans} replans"
            return self._out(stop, est)
        self._replans += 1
        c, s = np.cos(est.pose[2]), np.sin(est.pose[2])
        pts_world = pts_base @ np.array([[c, s], [-s, c]]) + est.pose[:2]
        r = self._plan_to_target(with_obstacle_points(self.static_costmap, pts_world))
        if not r.ok:  # no way around now: keep the path, wait for the way to clear, try again
            self.state = NavState.FOLLOWING
            self._reason = ""
            self.local.reset_patience()
        return self._out(stop, est)

    def _out(self, cmd: BaseCommand, est: LocalizationEstimate) -> NavStep:
        self._last_twist = np.asarray(cmd.twist_base, dtype=np.float64).copy()
        return NavStep(cmd, self.state, est, self._plan, self._reason)


def points_near_base(points_world: F64, pose_world_base: F64, radius: float = 3.0) -> F64:
    """The points (n, 2) (world, m) within ``radius`` m of the base, in the base frame (k, 2)."""
    q = np.asarray(points_world, dtype=np.float64).reshape(-1, 2) - pose_world_base[:2]
    q = q[(q**2).sum(axis=1) < radius * radius]
    c, s = np.cos(pose_world_base[2]), np.sin(pose_world_base[2])
    return np.asarray(q @ np.array([[c, -s], [s, c]]), dtype=np.float64)


def keepout_outline(grid: OccupancyGrid, planning_grid: OccupancyGrid) -> F64:
    """Centres (k, 2) in m of the boundary cells of the occupied region of ``planning_grid`` that
    are not occupied in ``grid`` (outlines of keep-out zones the scanners do not see); empty if
    the grids differ in shape."""
    if planning_grid is grid or planning_grid.shape != grid.shape:
        return np.zeros((0, 2))
    keep = planning_grid.occupied()
    inner = keep.copy()
    inner[1:-1, 1:-1] &= keep[:-2, 1:-1] & keep[2:, 1:-1] & keep[1:-1, :-2] & keep[1:-1, 2:]
    iy, ix = np.nonzero(keep & ~inner & ~grid.occupied())
    return grid.cell_to_world(np.column_stack([ix, iy])) if len(ix) else np.zeros((0, 2))
