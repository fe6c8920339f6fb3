"""Suite ``planning``: SMTO against vanilla STOMP and OMPL RRTConnect on seeded kitting problems.

Scenes: the showcase world (parts settled) with the robot's base at the picking pose of one
container, random clutter (extra boxes on that table) and a worker standing near the robot.
The planner's environment is what the robot senses: PTSS depth from a sweep of pan/tilt views
and the wrist depth at the container's observation pose, back-projected, with the robot's own
points removed, into a distance field. Per scene five problems: observation pose → a random
pre-grasp in the container, back, and lift (above the container) → above each kit compartment
(``kit_slot_1..3``) holding a part upright (payload, attached sphere, tool-axis constraint).
Goals are TCP poses resolved once by SMTO's ``build_problem``; the three planners then get
the very same problem (start, goal configuration, collision model). Generated problems whose
goal has no valid IK solution or whose start is invalid on the sensed scene are not benchmark
problems: they are rejected and counted (``rejected_problems``).

Each plan is timed without the independent check (CPU time of this process, after JIT warm-up:
planning on one core; wall time beside it), then its trajectory is checked densely on the
MuJoCo geometry (:class:`~kittingbot.sim.trajectory_check.MujocoTrajectoryChecker`). A success
is a plan that passes both (what ``solve(problem, rng, checker)`` returns); ``invalid_returned``
counts plans the planner accepted that the independent check rejects (the gate turns them into
``CHECK_FAILED``; must be 0). Ground truth (container poses, the worker's position) is used only
to place the base and generate goals.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray
from rich.console import Console

from kittingbot.assets.containers import klt
from kittingbot.bench.results import SuiteResult, summary
from kittingbot.config import load_scenario
from kittingbot.config.robot import load_robot
from kittingbot.core.records import JointTrajectory
from kittingbot.core.rng import make_rng, spawn
from kittingbot.core.transforms import T_from_Rt, se2_to_T, transform_points
from kittingbot.navigation.picking import picking_pose
from kittingbot.perception.depth_filters import drop_flying_pixels
from kittingbot.perception.observation import observation_pose
from kittingbot.planning import (
    DistanceField,
    EndEffectorConstraint,
    Payload,
    PlanningProblem,
    PlanStatus,
    PoseGoal,
    RobotModel,
    build_problem,
    check_trajectory,
    fk_tip,
    inverse_dynamics,
    remove_robot_points,
    time_parametrize,
    warm_up,
)
from kittingbot.planning.baselines import solve_rrtconnect, solve_stomp
from kittingbot.planning.records import PlanResult
from kittingbot.planning.robots import arm_model
from kittingbot.planning.smto import solve
from kittingbot.sim.obstacles import parked_clutter_and_person
from kittingbot.sim.simulation import Simulation
from kittingbot.sim.trajectory_check import MujocoTrajectoryChecker
from kittingbot.sim.world import World, build_world

F64 = NDArray[np.float64]

ROBOT = load_robot()
"""The robot the suite measures (the showcase's)."""

PLANNERS = ("smto", "stomp", "rrtconnect")
KIT_SLOTS = ("kit_slot_1", "kit_slot_2", "kit_slot_3")
PROBLEMS_PER_SCENE = 5
CLUTTER_POOL = 5
"""clutter boxes compiled into the world; a scene uses 1 … ``CLUTTER_POOL`` of them."""
CLUTTER_HALF_XY = (0.03, 0.10)
CLUTTER_HALF_Z = (0.03, 0.12)
"""m, ranges of the clutter boxes' half extents."""
WORKER_RADIUS = 0.2
WORKER_HEIGHT = 1.75
"""m: the standing worker's torso capsule (radius) and height."""
WORKER_DISTANCE = (0.8, 1.3)
"""m from the arm's first axis (horizontal) at which the worker stands."""
PTU_VIEWS = tuple((p, t) for p in (-1.3, -0.6, 0.0, 0.6, 1.3) for t in (0.45, 0.9))
"""(pan, tilt) rad of the PTSS sweep (positive tilt looks down)."""
PIXEL_STRIDE = 2
"""every PIXEL_STRIDE-th pixel of each row and column is back-projected."""
EDGE_JUMP = 0.03
"""relative depth jump to a neighbour above which a pixel counts as a flying pixel."""
MIN_VOXEL_POINTS = 3
"""sensed points a field voxel needs to count as occupied."""
ROBOT_PADDING = 0.05
"""m around the robot's spheres and shapes within which sensed points are the robot itself."""
FIELD_RESOLUTION = 0.025
FIELD_MAX_DISTANCE = 0.4
FIELD_HALF_EXTENT = (1.5, 1.5)
FIELD_HEIGHT = 2.2
"""m: the distance field around the arm's first axis (x, y half extents, z from the floor)."""
PRE_GRASP_ABOVE_RIM = (0.02, 0.08)
"""m, range of the pre-grasp TCP height above the container's rim."""
PRE_GRASP_INSET = 0.08
"""m kept between the pre-grasp TCP and the inner walls (horizontally)."""
LIFT_ABOVE_RIM = 0.25
ABOVE_SLOT = 0.25
"""m: TCP height of the lift above the rim and above a kit compartment's floor."""
PAYLOAD_KG = 0.6
HELD_PART_SPHERE = np.array([[0.0, 0.0, 0.03, 0.05]])
"""(x, y, z, r) m in the TCP frame: the held part (a sphere between and below the fingers)."""
UPRIGHT_MAX_ANGLE = float(np.radians(30.0))
"""rad: largest tilt of the tool axis from straight down while holding a part."""


@dataclass(frozen=True)
class PlannerRun:
    """One planner on one problem: ``status``/``reason`` of the planner, CPU and wall time (s),
    the trajectory's duration (s) and largest torque over the limit (max |τ|/τ_max at the
    knots) when it returned one, and the independent check (``check_ok``, ``check_reason``,
    ``check_s`` wall s)."""

    planner: str
    status: str
    reason: str
    cpu_s: float
    wall_s: float
    duration_s: float = float("nan")
    max_torque_ratio: float = float("nan")
    check_ok: bool = False
    check_reason: str = ""
    check_s: float = float("nan")

    @property
    def planner_success(self) -> bool:
        """The planner accepted its trajectory (before the independent check)."""
        return self.status == "success"

    @property
    def success(self) -> bool:
        """Accepted by the planner and by the independent check."""
        return self.planner_success and self.check_ok


@dataclass(frozen=True)
class ProblemRecord:
    """A benchmark problem: ``scene`` index, ``container``, ``kind``, and its runs."""

    scene: int
    container: str
    kind: str
    runs: tuple[PlannerRun, ...]


# ------------------------------------------------------------------------------------------------
# World and scenes (MuJoCo: this part belongs in sim/ once the lead moves it)
# ------------------------------------------------------------------------------------------------


def bench_world(seed: int) -> World:
    """The showcase world with ``CLUTTER_POOL`` mocap clutter boxes and a mocap worker (parked
    below the floor until a scene places them), the parts settled as in ``build_world``."""
    rng = make_rng(seed + 7919)
    halves = np.array(
        [
            [*rng.uniform(*CLUTTER_HALF_XY, 2), rng.uniform(*CLUTTER_HALF_Z)]
            for _ in range(CLUTTER_POOL)
        ]
    )
    extend = parked_clutter_and_person(
        "clutter", halves, "bench_worker", WORKER_RADIUS, WORKER_HEIGHT
    )
    return build_world(load_scenario("showcase"), seed, extend_spec=extend)


def _rect_hit(z: float, half: F64, T_world_rect: F64, xy: F64, r: float) -> bool:
    """Whether a disc (centre ``xy`` at height ``z``, radius ``r``) overlaps a rectangle (half
    extents ``half`` (2,) in its frame ``T_world_rect``)."""
    local = np.linalg.inv(T_world_rect) @ np.array([xy[0], xy[1], z, 1.0])
    d = np.maximum(np.abs(local[:2]) - half, 0.0)
    return bool(np.hypot(*d) < r)


@dataclass(frozen=True)
class Scene:
    """One sensed scene: the base pose ``T_world_base``, the sensed ``field`` (from ``points``
    points), the ``checker`` of the true geometry, the arm configuration ``q_obs`` at the
    observation pose, the number of ``clutter`` boxes and the kit slots ``T_base_slots``
    (3, 4, 4)."""

    index: int
    container: str
    T_world_base: F64
    field: DistanceField
    checker: MujocoTrajectoryChecker
    q_obs: F64
    points: int
    clutter: int
    T_base_slots: F64


def _place_clutter_and_worker(
    sim: Simulation, world: World, container: str, T_world_base: F64, rng: np.random.Generator
) -> int:
    """Put 1 … CLUTTER_POOL boxes on the container's table (clear of containers and each other)
    and the worker near the robot; returns the number of boxes placed."""
    sc = world.scenario
    table = sc.table(sc.container(container).table)
    T_table = table.T_world_table
    half_t = np.asarray(table.size_m[:2]) / 2
    boxes = [(c.T_world_box, np.array([klt(c.model).outer_length, klt(c.model).outer_width]) / 2)
             for c in world.containers]  # fmt: skip
    k_used = int(rng.integers(1, CLUTTER_POOL + 1))
    placed: list[tuple[F64, float]] = []
    n_ok = 0
    for k in range(CLUTTER_POOL):
        gid = sim.model.geom(f"clutter_{k}_box").id
        half = sim.model.geom_size[gid]
        r = float(np.hypot(half[0], half[1]))
        pos = np.array([0.0, 0.0, -5.0 - k])
        if k < k_used:
            for _ in range(50):
                local = rng.uniform(-half_t + r, half_t - r)
                xy = (T_table @ np.array([local[0], local[1], 0.0, 1.0]))[:2]
                z = float(T_table[2, 3])
                free = not any(_rect_hit(z, h2 + 0.02, T, xy, r) for T, h2 in boxes)
                free &= all(np.linalg.norm(xy - q) > r + rq + 0.02 for q, rq in placed)
                if free:
                    pos = np.array([xy[0], xy[1], z + half[2]])
                    placed.append((xy, r))
                    n_ok += 1
                    break
        sim.move_mocap(f"clutter_{k}", pos)
    mount = (T_world_base @ np.array([0.28, 0.0, 0.0, 1.0]))[:2]
    base_half = np.array([0.54, 0.315])
    for _ in range(200):
        a = rng.uniform(-np.pi, np.pi)
        xy = mount + rng.uniform(*WORKER_DISTANCE) * np.array([np.cos(a), np.sin(a)])
        if _rect_hit(0.0, base_half + 0.1, T_world_base, xy, WORKER_RADIUS):
            continue
        if any(
            _rect_hit(0.0, np.asarray(t.size_m[:2]) / 2 + 0.05, t.T_world_table, xy, WORKER_RADIUS)
            for t in sc.tables
        ):
            continue
        if np.any(np.abs(xy) > np.asarray(sc.room.size_m) / 2 - WORKER_RADIUS - 0.05):
            continue
        sim.move_mocap("bench_worker", np.array([xy[0], xy[1], 0.0]))
        break
    return n_ok


def _voxel_keys(p: F64, size: float) -> NDArray[np.int64]:
    """One integer key (m,) per cubic voxel of side ``size`` m for points (m, 3)."""
    k = np.floor(p / size).astype(np.int64)
    k -= k.min(axis=0)
    span = k.max(axis=0) + 1
    return (k[:, 0] * span[1] + k[:, 1]) * span[2] + k[:, 2]


def _sense(sim: Simulation, arm: RobotModel, q_arm: F64, T_world_base: F64) -> F64:
    """World points (m, 3) seen by the PTSS sweep and the wrist camera (edge-filtered, every
    ``PIXEL_STRIDE``-th pixel, one per half voxel), robot points removed."""
    pts = []
    scene, wrist = ROBOT.scene_camera, ROBOT.wrist_camera
    for cam, views in ((scene, PTU_VIEWS), (wrist, ((0.0, 0.0),))):
        for pan_tilt in views:
            if cam is scene:
                sim.teleport_joints(ROBOT.ptu.joints, np.asarray(pan_tilt))
            frame = sim.rgbd(cam.name)
            depth = drop_flying_pixels(frame.depth, EDGE_JUMP)
            p_cam = frame.info.backproject(depth)[::PIXEL_STRIDE, ::PIXEL_STRIDE].reshape(-1, 3)
            p_cam = p_cam[np.isfinite(p_cam[:, 2]) & (p_cam[:, 2] <= cam.depth_max_m)]
            pts.append(transform_points(frame.T_world_cam, p_cam))
    sim.teleport_joints(ROBOT.ptu.joints, np.zeros(2))
    p = np.concatenate(pts)
    # voxels hit by fewer than MIN_VOXEL_POINTS points are sensor artefacts (flying pixels
    # that survived the edge filter, outliers); then one point per half voxel
    _, inv, cnt = np.unique(_voxel_keys(p, FIELD_RESOLUTION), return_inverse=True,
                            return_counts=True)  # fmt: skip
    p = p[cnt[inv] >= MIN_VOXEL_POINTS]
    _, first = np.unique(_voxel_keys(p, FIELD_RESOLUTION / 2), return_index=True)
    p = p[first]
    return remove_robot_points(arm, q_arm, T_world_base, p, padding=ROBOT_PADDING)


def _ik_config(
    arm: RobotModel, q_seed: F64, T_world_tcp: F64, T_world_base: F64, field: DistanceField,
    rng: np.random.Generator, **held: object,
) -> F64 | None:  # fmt: skip
    """A valid IK configuration for a TCP pose on the sensed field (with the ``held`` part's
    constraint, payload and spheres if given: see ``build_problem``), or None."""
    pb = build_problem(
        arm, q_seed, PoseGoal(T_world_tcp), rng, T_world_root=T_world_base, field=field,
        **held,  # type: ignore[arg-type]
    )  # fmt: skip
    return pb.q_goal if pb.goal_status is PlanStatus.SUCCESS else None


def admissible(problem: PlanningProblem) -> str:
    """Why a generated problem is not a benchmark problem ("" if it is): its goal could not be
    resolved, or its start is invalid on the sensed scene (no planner could solve it)."""
    if problem.goal_status is not PlanStatus.SUCCESS:
        return problem.goal_reason
    m = problem.model
    still = time_parametrize(problem.q_start[None], m.v_max, m.a_max, m.joint_names)
    rep = check_trajectory(problem, still)
    return "" if rep.ok else f"start invalid: {rep.reason}"


def _down(p: F64, yaw: float) -> F64:
    """TCP pose at ``p`` (3,) pointing straight down, rotated by ``yaw`` about world z."""
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])
    return T_from_Rt(R, p)


def make_scene(
    index: int, world: World, sim: Simulation, arm: RobotModel, rng: np.random.Generator
) -> tuple[Scene | None, str]:
    """Scene ``index`` (containers in turn): base at the picking pose, clutter and worker, arm at
    the container's observation pose, sensed field. (None, reason) if the pose is unreachable."""
    sc = world.scenario
    container = sc.containers[index % len(sc.containers)].name
    pose = picking_pose(sc, container).pose_world
    T_world_base = se2_to_T(*pose)
    sim.teleport_joints(ROBOT.base.joints, pose)
    truth = world.container(container)
    n_clutter = _place_clutter_and_worker(sim, world, container, T_world_base, rng)
    wrist = ROBOT.wrist_camera
    obs = observation_pose(truth.T_world_box, klt(truth.model), wrist.info, wrist.depth_max_m)
    empty = DistanceField.around(np.zeros(3), np.ones(3), 0.5)
    q_home = sc.robot.arm
    q_obs = _ik_config(arm, q_home, obs.T_world_tcp, T_world_base, empty, rng)
    if q_obs is None:
        return None, f"no IK for the observation pose of {container}"
    sim.teleport_joints(ROBOT.arm.joint_names, q_obs)
    points = _sense(sim, arm, q_obs, T_world_base)
    mount = T_world_base @ np.array([0.28, 0.0, 0.0, 1.0])
    lo = np.array([mount[0] - FIELD_HALF_EXTENT[0], mount[1] - FIELD_HALF_EXTENT[1], 0.0])
    hi = np.array([mount[0] + FIELD_HALF_EXTENT[0], mount[1] + FIELD_HALF_EXTENT[1], FIELD_HEIGHT])
    field = DistanceField.around(lo, hi, FIELD_RESOLUTION, FIELD_MAX_DISTANCE)
    field.add_points(points)
    checker = MujocoTrajectoryChecker(sim.model, sim.data, ROBOT.arm.joint_names)
    slots = np.stack([sim.T_base_site(site) for site in KIT_SLOTS])
    scene = Scene(
        index, container, T_world_base, field, checker, q_obs, points.shape[0], n_clutter, slots
    )
    return scene, ""


def scene_problems(
    scene: Scene, world: World, arm: RobotModel, rng: np.random.Generator
) -> tuple[list[tuple[str, PlanningProblem]], list[tuple[str, str]]]:
    """The scene's admissible problems (kind, problem) — obs → pre-grasp, pre-grasp → obs,
    lift → slot k — and the rejected ones (kind, reason). Problems that start where a rejected
    one ends are rejected with it."""
    truth = world.container(scene.container)
    box = klt(truth.model)
    T_box = truth.T_world_box
    half_in = np.array([box.inner_length, box.inner_width]) / 2 - PRE_GRASP_INSET
    xy = rng.uniform(-half_in, half_in)
    yaw_box = float(np.arctan2(T_box[1, 0], T_box[0, 0]))
    yaw = yaw_box + float(rng.choice([0.0, np.pi / 2])) + rng.uniform(-0.3, 0.3)
    p_pre = (T_box @ np.array([xy[0], xy[1], rng.uniform(*PRE_GRASP_ABOVE_RIM), 1.0]))[:3]
    T_pre = _down(p_pre, yaw)
    T_lift = _down(p_pre + np.array([0.0, 0.0, LIFT_ABOVE_RIM]), yaw)
    kw = {"T_world_root": scene.T_world_base, "field": scene.field}
    kinds = ("obs_to_pregrasp", "pregrasp_to_obs", *(f"lift_to_slot_{k}" for k in (1, 2, 3)))
    pb = build_problem(arm, scene.q_obs, PoseGoal(T_pre), rng, **kw)  # type: ignore[arg-type]
    why = admissible(pb)
    if why:
        return [], [(k, f"pre-grasp: {why}") for k in kinds]
    out: list[tuple[str, PlanningProblem]] = [(kinds[0], pb)]
    rejected: list[tuple[str, str]] = []
    q_pre = pb.q_goal
    T_obs = fk_tip(arm, scene.q_obs, scene.T_world_base)
    pb_back = build_problem(arm, q_pre, PoseGoal(T_obs), rng, **kw)  # type: ignore[arg-type]
    why = admissible(pb_back)
    if why:
        rejected.append((kinds[1], why))
    else:
        out.append((kinds[1], pb_back))
    cons = EndEffectorConstraint(
        axis_tip=np.array([0.0, 0.0, 1.0]),
        axis_world=np.array([0.0, 0.0, -1.0]),
        max_angle=UPRIGHT_MAX_ANGLE,
    )
    held = {
        "constraint": cons,
        "payload": Payload.point(PAYLOAD_KG),
        "attached_spheres_tip": HELD_PART_SPHERE,
    }
    q_lift = _ik_config(arm, q_pre, T_lift, scene.T_world_base, scene.field, rng, **held)
    for k, kind in enumerate(kinds[2:], start=1):
        if q_lift is None:
            rejected.append((kind, "no valid IK for the lift holding the part"))
            continue
        T_slot = scene.T_world_base @ scene.T_base_slots[k - 1]
        T_goal = _down(T_slot[:3, 3] + np.array([0.0, 0.0, ABOVE_SLOT]), yaw)
        pb_k = build_problem(arm, q_lift, PoseGoal(T_goal), rng, **kw, **held)  # type: ignore[arg-type]
        why = admissible(pb_k)
        if why:
            rejected.append((kind, why))
        else:
            out.append((kind, pb_k))
    return out, rejected


# ------------------------------------------------------------------------------------------------
# Running and scoring
# ------------------------------------------------------------------------------------------------

Solver = Callable[[PlanningProblem, np.random.Generator], PlanResult]
SOLVERS: dict[str, Solver] = {
    "smto": lambda p, r: solve(p, r),
    "stomp": lambda p, r: solve_stomp(p, r),
    "rrtconnect": lambda p, r: solve_rrtconnect(p, r),
}


def max_torque_ratio(problem: PlanningProblem, traj: JointTrajectory) -> float:
    """Largest |τ|/τ_max over the trajectory's knots (payload included)."""
    m = problem.model
    tau = inverse_dynamics(
        m,
        traj.positions,
        traj.velocities,
        traj.accelerations,
        gravity_root=problem.gravity_root,
        params=problem.inertia,
    )
    return float(np.max(np.abs(tau) / m.tau_max))


def run_planner(
    name: str, problem: PlanningProblem, rng: np.random.Generator, checker: MujocoTrajectoryChecker
) -> PlannerRun:
    """Plan with ``name`` (timed), then check the trajectory independently."""
    res = SOLVERS[name](problem, rng)
    run = PlannerRun(name, res.status.value, res.reason, res.cpu_time_s, res.time_total_s)
    if res.trajectory is None:
        return run
    t0 = time.perf_counter()
    rep = checker.check(res.trajectory)
    return replace(
        run,
        duration_s=res.trajectory.duration,
        max_torque_ratio=max_torque_ratio(problem, res.trajectory),
        check_ok=rep.ok,
        check_reason=rep.reason,
        check_s=time.perf_counter() - t0,
    )


def _warm_up(arm: RobotModel, problem: PlanningProblem) -> None:
    """JIT warm-up of every kernel the three planners use (results discarded)."""
    warm_up(arm)
    rng = make_rng(0)
    for name in PLANNERS:
        SOLVERS[name](problem, rng)


def metrics_of(records: list[ProblemRecord]) -> dict[str, float | int]:
    """The suite's metrics from its problem records (see the module docstring)."""
    out: dict[str, float | int] = {"problems": len(records)}
    best = []
    for rec in records:
        d = [r.duration_s for r in rec.runs if r.success]
        best.append(min(d) if d else float("nan"))
    for p in PLANNERS:
        runs = [next(r for r in rec.runs if r.planner == p) for rec in records]
        ok = [r.success for r in runs]
        cpu = summary([1e3 * r.cpu_s for r in runs])
        wall = summary([1e3 * r.wall_s for r in runs])
        dur = [r.duration_s for r in runs if r.success]
        ratio = [r.duration_s / b for r, b in zip(runs, best, strict=True) if r.success]
        out[f"{p}_success_rate"] = float(np.mean(ok)) if ok else float("nan")
        out[f"{p}_time_ms_median"] = cpu["median"]
        out[f"{p}_time_ms_p95"] = cpu["p95"]
        out[f"{p}_wall_ms_median"] = wall["median"]
        out[f"{p}_wall_ms_p95"] = wall["p95"]
        out[f"{p}_duration_s_median"] = summary(dur)["median"]
        out[f"{p}_duration_ratio_to_best_median"] = summary(ratio)["median"]
        out[f"{p}_max_torque_ratio_median"] = summary(
            [r.max_torque_ratio for r in runs if r.success]
        )["median"]
        out[f"{p}_invalid_returned"] = sum(r.planner_success and not r.check_ok for r in runs)
    out["check_ms_median"] = summary(
        [1e3 * r.check_s for rec in records for r in rec.runs if np.isfinite(r.check_s)]
    )["median"]
    return out


def run(n: int | None, seed: int, console: Console) -> SuiteResult:
    """``n`` admissible problems (default 150, ≈ 30 scenes: about 5 min on the project's shared
    2-core VM), generated from ``seed``."""
    n = n or 150
    t_start = time.perf_counter()
    world = bench_world(seed)
    sim = Simulation(world, seed)
    arm = arm_model(load_robot())
    rng_scene, rng_plan = spawn(make_rng(seed), 2)
    records: list[ProblemRecord] = []
    skipped: list[str] = []
    rejected: list[dict[str, object]] = []
    warmed = False
    scene_s: list[float] = []
    index = 0
    while len(records) < n:
        t0 = time.perf_counter()
        scene, why = make_scene(index, world, sim, arm, rng_scene)
        index += 1
        if scene is None:
            skipped.append(why)
        if len(skipped) + len(rejected) > 3 * n:
            break  # the generator rejects nearly everything: report what was measured
        if scene is None:
            continue
        problems, rej = scene_problems(scene, world, arm, rng_scene)
        rejected += [{"scene": scene.index, "kind": k, "reason": r} for k, r in rej]
        scene_s.append(time.perf_counter() - t0)
        if not problems:
            continue
        if not warmed:
            _warm_up(arm, problems[0][1])
            warmed = True
        for kind, pb in problems[: n - len(records)]:
            runs = tuple(run_planner(p, pb, rng_plan, scene.checker) for p in PLANNERS)
            records.append(ProblemRecord(scene.index, scene.container, kind, runs))
        done = len(records)
        rate = {p: np.mean([next(r for r in x.runs if r.planner == p).success for x in records])
                for p in PLANNERS}  # fmt: skip
        console.print(
            f"planning: scene {scene.index} ({scene.container}, {scene.points} points) "
            f"{done}/{n} problems; success "
            + ", ".join(f"{p} {100 * v:.0f} %" for p, v in rate.items())
        )
    sim.close()
    metrics = metrics_of(records)
    metrics["rejected_problems"] = len(rejected)
    metrics["scene_build_s_median"] = summary(scene_s)["median"]
    metrics["suite_wall_s"] = time.perf_counter() - t_start
    details: dict[str, object] = {
        "problems_per_scene": PROBLEMS_PER_SCENE,
        "scenes": len(scene_s),
        "skipped_scenes": skipped,
        "rejected_problems": rejected,
        "time_is": "CPU time of the planning call (one core), failures included",
        "failures": [
            {
                "scene": rec.scene,
                "container": rec.container,
                "kind": rec.kind,
                "planner": r.planner,
                "status": r.status,
                "reason": r.reason or r.check_reason,
            }
            for rec in records
            for r in rec.runs
            if not r.success
        ],
    }
    return SuiteResult("planning", len(records), seed, metrics, details)


__all__ = [
    "PLANNERS",
    "PlannerRun",
    "ProblemRecord",
    "admissible",
    "bench_world",
    "make_scene",
    "metrics_of",
    "run",
    "run_planner",
    "scene_problems",
]
