"""The mapping run of ``kittingbot map``: drive the twin's base along a coverage route and build
the occupancy map from its laser scans and odometry, saved as ROS map_server PGM + YAML.

The route is planned once from the scenario's layout (as an operator who knows the floor plan
would drive it): rows across the room ``row_spacing`` m apart, swept back and forth, keeping the
base's heading (the two 270° scanners see all around). While driving, the pose comes from the
:class:`~kittingbot.navigation.OnlineMapper` (odometry prediction + scan-to-map matching), never
from the simulator; the local planner keeps the base off what the scanners see and off the table
tops. People are taken out of the scenario by default: a map is recorded with the room clear.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from rich.console import Console

from kittingbot.config import apply_overrides
from kittingbot.config.schema import Scenario
from kittingbot.navigation import (
    CommandMode,
    Footprint,
    LocalPlanner,
    LocalPlannerParams,
    OccupancyGrid,
    OnlineMapper,
    build_costmap,
    downsample,
    footprint_collides,
    plan,
    save_map,
)
from kittingbot.navigation.costmap import Costmap
from kittingbot.navigation.localization import scan_points_base
from kittingbot.navigation.navigator import keepout_outline, points_near_base
from kittingbot.navigation.records import MotionLimits
from kittingbot.navigation.scenario_map import build_scenario_map
from kittingbot.sim.simulation import Simulation
from kittingbot.sim.world import build_world

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class MappingResult:
    """A finished mapping run: the map, where it was saved (YAML), the route's waypoints (n, 3)
    (world, m/rad), the distance driven (m, as estimated), sim seconds driven, and the mapper's
    final pose error against the twin's ground truth (m) — reported, never used."""

    grid: OccupancyGrid
    yaml_path: Path
    route: F64
    driven_m: float
    sim_seconds: float
    final_pose_error_m: float


def coverage_route(
    costmap: Costmap,
    start: F64,
    room_size: tuple[float, float],
    row_spacing: float = 1.2,
    wall_margin: float = 0.8,
) -> F64:
    """Waypoints (n, 3) of a back-and-forth sweep at ``start``'s heading: rows ``row_spacing`` m
    apart across the room, their centres at least ``wall_margin`` m from the walls; each row's
    ends pulled in until the footprint is free in ``costmap`` (build it with a generous padding:
    the local planner keeps its own margin)."""
    sx, sy = room_size
    span = sy - 2.0 * wall_margin
    n_rows = max(1, int(np.floor(span / row_spacing)) + 1)
    ys = np.linspace(-0.5 * span, 0.5 * span, n_rows) if n_rows > 1 else np.zeros(1)
    xs = np.arange(-0.5 * sx + wall_margin, 0.5 * sx - wall_margin + 1e-9, 0.05)
    out = [np.asarray(start, dtype=np.float64)]
    for k, y in enumerate(ys):
        cand = np.column_stack([xs, np.full(len(xs), y), np.full(len(xs), start[2])])
        free = cand[~footprint_collides(costmap, cand)]
        if len(free) == 0:
            continue
        out += [free[0], free[-1]] if k % 2 == 0 else [free[-1], free[0]]
    return np.array(out)


def run_mapping(
    scenario: Scenario,
    seed: int,
    out_dir: Path,
    console: Console,
    resolution: float = 0.025,
    with_workers: bool = False,
    time_limit: float = 240.0,
) -> Path:
    """Drive the coverage route in the twin, build the map and save it as
    ``out_dir/<scenario>.yaml`` (+ ``.pgm``); returns the YAML path."""
    return map_scenario(
        scenario, seed, out_dir, console, resolution, with_workers, time_limit
    ).yaml_path


def map_scenario(
    scenario: Scenario,
    seed: int,
    out_dir: Path,
    console: Console,
    resolution: float = 0.025,
    with_workers: bool = False,
    time_limit: float = 240.0,
) -> MappingResult:
    """:func:`run_mapping` with the details of the run."""
    tuck = scenario.robot.description.arm.poses_deg["tuck"]  # driving: inside the footprint
    ov = [f"robot.arm_deg=[{', '.join(map(str, tuck))}]"]
    sc = apply_overrides(scenario, ov if with_workers else [*ov, "workers=[]"])
    sim = Simulation(build_world(sc, seed), seed, noise=True)
    base = sc.robot.description.base
    fp = Footprint.of(base)
    limits = MotionLimits.of(base)
    layout = build_scenario_map(sc, resolution=0.0125)
    costmap = build_costmap(downsample(layout.planning_grid, 2), fp)
    keep = keepout_outline(layout.grid, layout.planning_grid)
    start = sc.robot.start.pose
    roomy = build_costmap(downsample(layout.planning_grid, 2), Footprint.of(base, padding=0.15))
    route = coverage_route(roomy, start, sc.room.size_m)
    console.print(f"mapping '{sc.name}': coverage route of {len(route)} waypoints")
    g = layout.grid
    mapper = OnlineMapper(g.size_m, resolution, (g.origin[0], g.origin[1]), start)
    lp = LocalPlanner(fp, limits, LocalPlannerParams(goal_tolerance_xy=0.05))
    dt = max(round(1.0 / sc.sensors.laser_rate_hz / sim.dt_control), 1) * sim.dt_control
    hx, hy = 0.5 * fp.length, 0.5 * fp.width
    t0 = sim.time
    err, pose, driven = 0.0, start.copy(), 0.0
    last_cmd = np.zeros(3)  # accelerations are limited from the last command (see Navigator)
    for waypoint in route[1:]:
        # each leg planned from the mapper's pose; a blocked leg is planned again once
        for _attempt in range(2):
            r = plan(costmap, pose, waypoint)
            if not r.ok or r.path is None:
                console.print(f"no path to {waypoint[:2].round(2)} ({r.reason}): skipped")
                break
            lp.set_path(r.path)
            mode = CommandMode.FOLLOW
            while sim.time - t0 < time_limit:
                odom, scans = sim.odometry(), sim.laser_scans()
                est = mapper.update(scans, odom)
                err = float(np.hypot(*(est.pose[:2] - sim.true_base_pose()[:2])))  # report only
                driven += float(np.hypot(*(est.pose[:2] - pose[:2])))
                pose = est.pose
                pts = scan_points_base(scans)
                pts = pts[(np.abs(pts[:, 0]) > hx) | (np.abs(pts[:, 1]) > hy)]
                pts = np.vstack([pts, points_near_base(keep, pose)])
                cmd = lp.step(pose, last_cmd, pts, sim.time, dt)
                mode, last_cmd = cmd.mode, cmd.twist_base
                sim.base.set_command(cmd.twist_base)
                stopped = float(np.abs(odom.twist_base).max()) < 0.01
                if mode is CommandMode.BLOCKED or (mode is CommandMode.ARRIVED and stopped):
                    break
                sim.step(dt)
            if mode is not CommandMode.BLOCKED:
                break
    sim.base.set_command(np.zeros(3))
    grid = mapper.to_grid()
    yaml_path = save_map(grid, Path(out_dir) / f"{sc.name}.yaml")
    console.print(
        f"mapped in {sim.time - t0:.1f} s, {driven:.1f} m of driving; final pose error "
        f"{err * 1e3:.1f} mm (ground truth); wrote {yaml_path}"
    )
    return MappingResult(grid, yaml_path, route, driven, sim.time - t0, err)
