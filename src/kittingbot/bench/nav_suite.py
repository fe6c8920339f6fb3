"""Suite ``navigation``: the navigation stack driving the twin's base to picking poses (issue 8).

Each run (seeded, independent): a layout — the showcase or the compact scenario, as given or with
its tables moved by up to ±0.15 m and ±5° — with 0–3 workers walking back and forth across the
room, a random collision-free start pose and the picking pose of a random container. The robot
gets its start pose with an error (σ 3 cm, 1°) as an initial estimate, the map of the layout
(walls and table legs as the scanners see them, table tops as keep-out) and drives with noisy
scans and drifting odometry only; the arm is in its description's tuck pose, inside the footprint.

The workers see the robot and give way to it as people do (``kittingbot.sim.workers.Reaction``:
they slow down and stop short of the base in their way, after a reaction time); the robot knows
nothing of that and sees them only in its scans. How much they had to give way is reported.

Metrics, against the twin's ground truth: success (the navigator reports arrival within
:data:`TIME_LIMIT_S`, final error ≤ 20 mm and ≤ 1°, no contact), ``collisions`` (runs with any
contact between the robot and anything else, checked every control period; split into contacts
with static things, contacts while the base was moving (the robot's fault whoever walked into
whom) and with workers the base was moving towards), the final position and yaw
errors of the runs that arrived, the localization error (median over runs of each run's median
over its control periods), the time ratio (travel time, including the charged planning time, over
max(shortest collision-free path length / top speed, turn / top yaw rate); the ratios to the
acceleration-limited time and to the translation alone are reported too, and the bound: the
acceleration-limited time over the full-speed time, the best ratio any controller reaches within
the base's limits; the docking time), the runs in which a worker lost more than
:data:`GAVE_WAY_S` s giving way to the robot, the global planning
time of the first plan and the navigator's compute time per control period (12.5 Hz, the laser
rate).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from rich.console import Console

from kittingbot.bench.results import SuiteResult, summary
from kittingbot.config import apply_overrides, load_robot, load_scenario
from kittingbot.config.schema import Scenario
from kittingbot.core.errors import InputError
from kittingbot.core.rng import make_rng, spawn
from kittingbot.core.transforms import wrap_angle
from kittingbot.navigation import (
    LocalPlannerParams,
    Navigator,
    NavigatorParams,
    NavState,
    PlannerParams,
    footprint_collides,
    plan,
    staging_pose,
)
from kittingbot.navigation.picking import PickingPose, picking_poses
from kittingbot.navigation.records import Footprint, MotionLimits
from kittingbot.navigation.scenario_map import ScenarioMap, build_scenario_map
from kittingbot.sim.simulation import Simulation
from kittingbot.sim.world import build_world

F64 = NDArray[np.float64]

DEFAULT_N = 50
TIME_LIMIT_S = 90.0
SUCCESS_XY_M = 0.02
SUCCESS_YAW_RAD = float(np.deg2rad(1.0))
START_SIGMA_XY_M = 0.03
START_SIGMA_YAW_RAD = float(np.deg2rad(1.0))
ROBOT = load_robot()
"""The robot the suite measures (the showcase's); its arm drives in its ``tuck`` pose."""
FOOTPRINT = Footprint.of(ROBOT.base)
LIMITS = MotionLimits.of(ROBOT.base)
LAYOUTS = ("showcase", "compact", "showcase_moved", "compact_moved")
GAVE_WAY_S = 0.5


@dataclass(frozen=True)
class Episode:
    """One run's outcome (errors against ground truth; times in s on the sim clock).

    loc_err_m (k,): localization error at every control period. contacts: names of the bodies the
    robot touched; at the first contact, ``contact_while_moving``: the base moved (> 1 cm/s), and
    ``contact_robot_approaching``: it moved towards the touched body (> 5 cm/s along the line
    between their centres; False when a person walked into a base standing or moving away).
    worker_lost_s: the most time a worker lost giving way to the robot (s at their speed).
    """

    layout: str
    workers: int
    container: str
    start: F64
    goal: F64
    state: str
    reason: str
    travel_s: float
    shortest_m: float
    plan_ms: float
    final_xy_m: float
    final_yaw_rad: float
    loc_err_m: F64
    step_ms: F64
    contacts: tuple[str, ...] = ()
    contact_while_moving: bool = False
    contact_robot_approaching: bool = False
    wall_s: float = 0.0
    docking_s: float = 0.0
    turn_rad: float = 0.0
    worker_lost_s: float = 0.0

    @property
    def success(self) -> bool:
        """Arrived in time, within 20 mm and 1°, without any contact."""
        return (
            self.state == NavState.SUCCEEDED.value
            and self.final_xy_m <= SUCCESS_XY_M
            and self.final_yaw_rad <= SUCCESS_YAW_RAD
            and not self.contacts
        )


def _trapezoid_s(distance: float, v: float, a: float) -> float:
    """Shortest time (s) over ``distance`` from rest to rest at speed ``v`` and acceleration
    ``a`` (m or rad)."""
    return distance / v + v / a if distance >= v * v / a else 2.0 * np.sqrt(distance / a)


def optimal_s(ep: Episode, accel: bool = False) -> float:
    """Lower bound (s) of the travel time: the shortest path length at the top speed or the
    turn at the top yaw rate, whichever takes longer (with ``accel``: each from rest to rest
    within the acceleration limits)."""
    lim = LIMITS
    if accel:
        return max(
            _trapezoid_s(ep.shortest_m, lim.v_max, lim.a_max),
            _trapezoid_s(ep.turn_rad, lim.w_max, lim.alpha_max),
        )
    return max(ep.shortest_m / lim.v_max, ep.turn_rad / lim.w_max)


def move_tables(
    scenario: Scenario, rng: np.random.Generator, shift: float, yaw_deg: float
) -> Scenario:
    """A copy of ``scenario`` with every table (and what stands on it) moved by up to ``shift`` m
    and turned by up to ``yaw_deg``; draws again (up to 20 times) while the result is invalid."""
    for _ in range(20):
        ov = []
        for i, t in enumerate(scenario.tables):
            d = rng.uniform(-shift, shift, 2)
            ov.append(
                f"tables[{i}].centre_m=[{t.centre_m[0] + d[0]:.4f}, {t.centre_m[1] + d[1]:.4f}]"
            )
            ov.append(f"tables[{i}].yaw_deg={t.yaw_deg + rng.uniform(-yaw_deg, yaw_deg):.3f}")
        try:
            return apply_overrides(scenario, ov)
        except InputError:
            continue
    return scenario


def _free_pose(
    smap: ScenarioMap, nav: Navigator, rng: np.random.Generator, margin: float
) -> F64 | None:
    """A random pose whose footprint grown by ``margin`` m is collision-free in the costmap."""
    g = smap.grid
    x0, y0 = g.origin[0], g.origin[1]
    w, h = g.size_m
    for _ in range(200):
        p = np.array([rng.uniform(x0, x0 + w), rng.uniform(y0, y0 + h), rng.uniform(-np.pi, np.pi)])
        cm = nav.static_costmap
        if footprint_collides(cm, p[None])[0]:
            continue
        c, s = np.cos(p[2]), np.sin(p[2])
        ring = [
            p + np.array([c * dx - s * dy, s * dx + c * dy, 0.0])
            for dx in (-margin, margin)
            for dy in (-margin, margin)
        ]
        if not footprint_collides(cm, np.array(ring)).any():
            return p
    return None


def _seg_dist(p: F64, a: F64, b: F64) -> float:
    t = float(np.clip((p - a) @ (b - a) / max(float((b - a) @ (b - a)), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * (b - a))))


def add_crossing_workers(
    scenario: Scenario,
    count: int,
    keep_clear: list[F64],
    clear_m: float,
    rng: np.random.Generator,
) -> Scenario:
    """A copy with ``count`` workers walking back and forth across the room (along y), each path
    at least ``clear_m`` m from the points ``keep_clear`` (2,) and valid for the scenario."""
    sx, sy = scenario.room.size_m
    out = apply_overrides(scenario, ["workers=[]"])
    walkers: list[dict[str, object]] = []
    for _ in range(40 * max(count, 1)):
        if len(walkers) == count:
            break
        x = rng.uniform(-0.5 * sx + 0.5, 0.5 * sx - 0.5)
        a = np.array([x, -0.5 * sy + 0.35])
        b = np.array([x + rng.uniform(-0.5, 0.5), 0.5 * sy - 0.35])
        if rng.random() < 0.5:
            a, b = b, a
        if min(_seg_dist(p, a, b) for p in keep_clear) < clear_m:
            continue
        w = {
            "name": f"walker{len(walkers)}",
            "path_m": [[round(float(v), 3) for v in a], [round(float(v), 3) for v in b]],
            "speed_mps": round(float(rng.uniform(0.5, 1.2)), 2),
            "loop": True,
            "start_delay_s": round(float(rng.uniform(0.0, 5.0)), 2),
        }
        try:
            out = apply_overrides(out, [f"workers={json.dumps([*walkers, w])}"])
        except InputError:
            continue
        walkers.append(w)
    return out


def run_episode(
    scenario: Scenario,
    goal: PickingPose,
    seed: int,
    rng: np.random.Generator,
    layout: str = "",
    time_limit: float = TIME_LIMIT_S,
) -> Episode:
    """Drive from the scenario's start pose to ``goal`` in the twin (noisy sensors) and measure."""
    t_wall = time.perf_counter()
    tuck = ROBOT.arm.poses_deg["tuck"]
    sc = apply_overrides(scenario, [f"robot.arm_deg=[{', '.join(map(str, tuck))}]"])
    world = build_world(sc, seed)
    sim = Simulation(world, seed, noise=True)
    smap = build_scenario_map(sc)
    start = sim.true_base_pose()
    init = start + np.array(
        [
            rng.normal(0.0, START_SIGMA_XY_M),
            rng.normal(0.0, START_SIGMA_XY_M),
            rng.normal(0.0, START_SIGMA_YAW_RAD),
        ]
    )
    cov = np.diag([0.05**2, 0.05**2, np.deg2rad(2.0) ** 2])
    dt = max(round(1.0 / sc.sensors.laser_rate_hz / sim.dt_control), 1) * sim.dt_control
    # reaction time: one control period (the command holds until the next scan) + 0.1 s
    params = NavigatorParams(local=LocalPlannerParams(latency=dt + 0.1))
    nav = Navigator(
        smap.grid,
        init,
        cov,
        segments_world=smap.wall_segments,
        circles_world=smap.leg_circles,
        footprint=FOOTPRINT,
        limits=LIMITS,
        planning_grid=smap.planning_grid,
        params=params,
    )
    for _ in range(3):  # localize at rest before planning
        nav.step(sim.odometry(), sim.laser_scans(), sim.time, dt)
        sim.step(dt)
    t0 = sim.time
    r = nav.set_goal(goal.pose_world, dock=True, approach_base=goal.approach_base)
    sim.step(r.time_s)  # the robot waits while it plans
    ref = plan(
        nav.static_costmap,
        start,
        staging_pose(goal.pose_world, goal.approach_base, nav.params.backoff),
        PlannerParams(cost_weight=0.0, near_penalty=0.0),
    )
    shortest = ref.length + nav.params.backoff if ref.ok else float("nan")
    loc_err, step_ms = [], []
    contacts: tuple[str, ...] = ()
    moving = approaching = False
    docking_s = 0.0
    state = nav.state
    reason = r.reason
    while state not in (NavState.SUCCEEDED, NavState.FAILED) and sim.time - t0 < time_limit:
        odom, scans = sim.odometry(), sim.laser_scans()
        tc = time.perf_counter()
        st = nav.step(odom, scans, sim.time, dt)
        step_ms.append((time.perf_counter() - tc) * 1e3)
        state, reason = st.state, st.reason
        docking_s += dt if state is NavState.DOCKING else 0.0
        truth = sim.true_base_pose()
        loc_err.append(float(np.hypot(*(st.estimate.pose[:2] - truth[:2]))))
        sim.base.set_command(st.command.twist_base)
        sim.step(dt)
        hit = sim.robot_contacts()
        if hit and not contacts:
            contacts = tuple(sorted({c.other_body for c in hit}))
            pose = sim.true_base_pose()
            c, s = np.cos(pose[2]), np.sin(pose[2])
            v_world = np.array([[c, -s], [s, c]]) @ sim.base.twist[:2]
            moving = bool(np.hypot(*v_world) > 0.01)
            to = sim.body_pose(hit[0].other_body)[:2, 3] - pose[:2]
            approaching = bool(v_world @ to / max(float(np.hypot(*to)), 1e-9) > 0.05)
    travel = sim.time - t0
    lost = max(
        (
            float(sim.workers.lag(i)) / p.speed
            for i, p in enumerate(sim.workers.plans)
            if p.speed > 0
        ),
        default=0.0,
    )
    sim.base.set_command(np.zeros(3))
    sim.step(0.3)
    truth = sim.true_base_pose()
    if state not in (NavState.SUCCEEDED, NavState.FAILED):
        reason = f"not arrived within {time_limit:g} s"
    return Episode(
        layout=layout or sc.name,
        workers=len(sc.workers),
        container=goal.container,
        start=start,
        goal=goal.pose_world.copy(),
        state=state.value,
        reason=reason,
        travel_s=travel,
        shortest_m=shortest,
        plan_ms=r.time_s * 1e3,
        final_xy_m=float(np.hypot(*(truth[:2] - goal.pose_world[:2]))),
        final_yaw_rad=abs(float(wrap_angle(truth[2] - goal.pose_world[2]))),
        loc_err_m=np.asarray(loc_err),
        step_ms=np.asarray(step_ms),
        contacts=contacts,
        contact_while_moving=moving,
        contact_robot_approaching=approaching,
        wall_s=time.perf_counter() - t_wall,
        docking_s=docking_s,
        turn_rad=abs(float(wrap_angle(goal.pose_world[2] - start[2]))),
        worker_lost_s=lost,
    )


def draw_problem(k: int, rng: np.random.Generator) -> tuple[str, Scenario, PickingPose] | None:
    """Layout, scenario (start pose, workers) and goal of run ``k`` (None if no start fits)."""
    layout = LAYOUTS[k % len(LAYOUTS)]
    sc = load_scenario(layout.split("_")[0])
    if layout.endswith("_moved"):
        sc = move_tables(sc, rng, 0.15, 5.0)
    smap = build_scenario_map(sc, resolution=0.025)
    probe = Navigator(
        smap.grid,
        np.zeros(3),
        np.eye(3),
        footprint=FOOTPRINT,
        limits=LIMITS,
        planning_grid=smap.planning_grid,
    )
    goals = picking_poses(sc)
    goal = goals[int(rng.integers(len(goals)))]
    for _ in range(20):
        start = _free_pose(smap, probe, rng, 0.1)
        if start is not None and np.hypot(*(start[:2] - goal.pose_world[:2])) > 1.5:
            break
    else:
        return None
    sc = apply_overrides(
        sc,
        [
            f"robot.start={{x_m: {start[0]:.4f}, y_m: {start[1]:.4f}, "
            f"yaw_deg: {np.rad2deg(start[2]):.3f}}}"
        ],
    )
    keep = [start[:2], goal.pose_world[:2], staging_pose(goal.pose_world, goal.approach_base)[:2]]
    sc = add_crossing_workers(sc, int(rng.integers(0, 4)), keep, 1.1, rng)
    return layout, sc, goal


def _warm_up() -> None:
    """Load the numba kernels of planning and localization (timings are of hot code)."""
    smap = build_scenario_map(load_scenario("compact"))
    nav = Navigator(
        smap.grid,
        np.array([0.0, 0.0, 0.0]),
        np.eye(3) * 1e-3,
        footprint=FOOTPRINT,
        limits=LIMITS,
        planning_grid=smap.planning_grid,
    )
    plan(nav.static_costmap, np.array([0.0, -0.5, 0.0]), np.array([1.0, 0.5, 1.0]))


def run(n: int | None, seed: int, console: Console) -> SuiteResult:
    """``n`` runs (default :data:`DEFAULT_N`: 3–15 s each on a shared 2-core VM) from ``seed``."""
    n = n or DEFAULT_N
    _warm_up()
    rngs = spawn(make_rng(seed), n)
    eps: list[Episode] = []
    for k in range(n):
        prob = draw_problem(k, rngs[k])
        if prob is None:
            continue
        layout, sc, goal = prob
        ep = run_episode(sc, goal, seed * 100_003 + k, rngs[k], layout)
        eps.append(ep)
        console.print(
            f"[{k + 1}/{n}] {layout:15s} workers {ep.workers} → {ep.container:9s} "
            f"{ep.state:9s} err {ep.final_xy_m * 1e3:6.1f} mm {np.rad2deg(ep.final_yaw_rad):5.2f}° "
            f"t {ep.travel_s:5.1f} s  wall {ep.wall_s:5.1f} s "
            f"{'contact ' + ','.join(ep.contacts) if ep.contacts else ''} {ep.reason}"
        )
    ok = [e for e in eps if e.state == NavState.SUCCEEDED.value]
    ratio = [e.travel_s / optimal_s(e) for e in ok if np.isfinite(e.shortest_m)]
    trap = [e.travel_s / optimal_s(e, accel=True) for e in ok if np.isfinite(e.shortest_m)]
    pos = summary([e.final_xy_m * 1e3 for e in ok])
    # per run, so that a run that lost itself for 90 s does not outweigh the others
    loc_med = [float(np.median(e.loc_err_m)) * 1e3 for e in eps if len(e.loc_err_m)]
    loc_p95 = [float(np.percentile(e.loc_err_m, 95)) * 1e3 for e in eps if len(e.loc_err_m)]
    steps = np.concatenate([e.step_ms for e in eps]) if eps else np.zeros(0)
    metrics: dict[str, float | int] = {
        "success_rate": sum(e.success for e in eps) / max(len(eps), 1),
        "collisions": sum(bool(e.contacts) for e in eps),
        "collisions_static": sum(any(not b.startswith("worker_") for b in e.contacts) for e in eps),
        "collisions_while_moving": sum(bool(e.contacts) and e.contact_while_moving for e in eps),
        "collisions_worker_robot_approaching": sum(
            any(b.startswith("worker_") for b in e.contacts) and e.contact_robot_approaching
            for e in eps
        ),
        "final_position_error_mm_median": pos["median"],
        "final_position_error_mm_p95": pos["p95"],
        "final_yaw_error_deg_median": summary([np.rad2deg(e.final_yaw_rad) for e in ok])["median"],
        "localization_error_mm_median": summary(loc_med)["median"],
        "localization_error_mm_p95_median": summary(loc_p95)["median"],
        "time_ratio_to_optimal_median": summary(ratio)["median"],
        "time_ratio_to_accel_limited_median": summary(trap)["median"],
        "time_ratio_translation_only_median": summary(
            [e.travel_s / (e.shortest_m / LIMITS.v_max) for e in ok if np.isfinite(e.shortest_m)]
        )["median"],
        "time_ratio_bound_median": summary(
            [optimal_s(e, accel=True) / optimal_s(e) for e in ok if np.isfinite(e.shortest_m)]
        )["median"],
        "docking_s_median": summary([e.docking_s for e in ok])["median"],
        "runs_worker_gave_way": int(sum(e.worker_lost_s > GAVE_WAY_S for e in eps)),
        "worker_lost_s_max": float(max((e.worker_lost_s for e in eps), default=0.0)),
        "plan_ms_median": summary([e.plan_ms for e in eps])["median"],
        "plan_ms_p95": summary([e.plan_ms for e in eps])["p95"],
        "nav_step_ms_median": summary(steps)["median"],
        "nav_step_ms_p95": summary(steps)["p95"],
        "arrived": len(ok),
        "runs": len(eps),
    }
    details: dict[str, object] = {
        "layouts": list(LAYOUTS),
        "time_limit_s": TIME_LIMIT_S,
        "success": f"arrived, final error ≤ {SUCCESS_XY_M * 1e3:g} mm and ≤ 1°, no contact",
        "optimal_time": "max(shortest collision-free path length / v_max, |yaw change| / w_max); "
        "the shortest path is planned from the true start without cost weighting",
        "map": "walls + table legs from the scenario at 1.25 cm; table tops keep-out",
        "episodes": [
            {
                "layout": e.layout,
                "workers": e.workers,
                "container": e.container,
                "start": [round(float(v), 4) for v in e.start],
                "state": e.state,
                "reason": e.reason,
                "final_xy_mm": round(e.final_xy_m * 1e3, 2),
                "final_yaw_deg": round(float(np.rad2deg(e.final_yaw_rad)), 3),
                "travel_s": round(e.travel_s, 2),
                "docking_s": round(e.docking_s, 2),
                "turn_deg": round(float(np.rad2deg(e.turn_rad)), 1),
                "shortest_m": round(e.shortest_m, 3),
                "contacts": list(e.contacts),
                "contact_while_moving": e.contact_while_moving,
                "contact_robot_approaching": e.contact_robot_approaching,
                "wall_s": round(e.wall_s, 1),
                "worker_lost_s": round(float(e.worker_lost_s), 2),
            }
            for e in eps
        ],
        "wall_s_per_run_median": summary([e.wall_s for e in eps])["median"],
    }
    return SuiteResult("navigation", n, seed, metrics, details)
