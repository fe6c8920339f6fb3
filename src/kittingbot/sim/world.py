"""World assembly: the robot MJCF plus a scenario's supermarket, containers, parts and workers.

``build_world(scenario, seed)`` returns a compiled :class:`World` whose initial state has the parts
settled by physics (supports standing in their slots, pipes dropped into an unordered pile), at
rest and asleep (MuJoCo's sleeping islands), so they cost nothing until touched. Its ground truth
(container poses, part bodies) is for tests and benchmarks only.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np
from numpy.typing import NDArray

from kittingbot.assets.containers import klt, slotted_insert
from kittingbot.assets.tables import TABLE_LEG_INSET_M, TABLE_LEG_RADIUS_M, TABLE_TOP_THICKNESS_M
from kittingbot.config.robot import RobotDescription
from kittingbot.config.schema import Scenario
from kittingbot.core.rng import make_rng, spawn
from kittingbot.core.transforms import invert
from kittingbot.sim import parts as simparts
from kittingbot.sim.workers import Reach, WorkerPlan, Workers, add_worker

F64 = NDArray[np.float64]
FLOOR_RGBA = (0.55, 0.56, 0.58, 1.0)
WALL_RGBA = (0.86, 0.86, 0.83, 1.0)
TABLE_TOP_RGBA = (0.62, 0.47, 0.32, 1.0)
TABLE_LEG_RGBA = (0.3, 0.3, 0.32, 1.0)
SLEEP_TOLERANCE = 0.002  # m/s: an island whose every dof moves slower than this may sleep
SETTLE_MAX_S = 6.0  # s: longest a pile (then all parts) is stepped to come to rest and sleep
NEAR_CLIP_M = 0.01  # m: cameras render from 1 cm (the D405's fingertips are 8 cm away)
REACH_DEPTH_BELOW_RIM = 0.05  # m: a worker's hand goes this far into the container
REACH_INSIDE_WALL = 0.08  # m: ... and this far past the inner wall nearest to them
STAND_OFF_TABLE = 0.22  # m: a reaching worker's body centre stays this far from the table edge


@dataclass(frozen=True)
class ContainerTruth:
    """Ground truth of one container: its KLT model name, ``T_world_box`` (4, 4), part bodies."""

    name: str
    model: str
    T_world_box: F64
    part_kind: str
    part_bodies: tuple[str, ...]


@dataclass(frozen=True)
class World:
    """A compiled world and its settled initial state (``state`` of ``mjSTATE_INTEGRATION``).

    The parts were at rest and asleep when ``state`` was taken (their velocities are zero).
    MuJoCo's state vector holds no sleep state: data made from it starts awake, and the parts
    fall asleep again after ``mujoco.mjMINAWAKE`` steps without moving.
    """

    scenario: Scenario
    seed: int
    model: mujoco.MjModel
    state: F64
    containers: tuple[ContainerTruth, ...]
    pipes: tuple[simparts.PipeHandle, ...]
    workers: tuple[WorkerPlan, ...]
    build_seconds: float
    settle_reports: tuple[simparts.SettleResult, ...] = field(default=())

    @property
    def robot(self) -> RobotDescription:
        """The robot's description (the scenario's)."""
        return self.scenario.robot.description

    def container(self, name: str) -> ContainerTruth:
        """Ground truth of the container called ``name``."""
        for c in self.containers:
            if c.name == name:
                return c
        raise KeyError(name)

    def new_data(self) -> mujoco.MjData:
        """Fresh MjData at the settled initial state (forward kinematics done)."""
        data = mujoco.MjData(self.model)
        mujoco.mj_setState(self.model, data, self.state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(self.model, data)
        return data


def _add_room(spec: mujoco.MjSpec, scenario: Scenario) -> None:
    room = scenario.room
    sx, sy = room.size_m
    wb = spec.worldbody
    wb.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[sx / 2 + 1, sy / 2 + 1, 0.1],
        material="floor_mat",
        group=0,
    )
    h, t = room.wall_height_m, room.wall_thickness_m
    walls = {
        "wall_east": ([sx / 2 + t / 2, 0, h / 2], [t / 2, sy / 2 + t, h / 2]),
        "wall_west": ([-sx / 2 - t / 2, 0, h / 2], [t / 2, sy / 2 + t, h / 2]),
        "wall_north": ([0, sy / 2 + t / 2, h / 2], [sx / 2, t / 2, h / 2]),
        "wall_south": ([0, -sy / 2 - t / 2, h / 2], [sx / 2, t / 2, h / 2]),
    }
    for name, (pos, half) in walls.items():
        wb.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=pos,
            size=half,
            rgba=list(WALL_RGBA),
            group=0,
        )
    wb.add_light(
        name="ceiling_a",
        pos=[-2.5, 0, 3.2],
        dir=[0, 0, -1],
        diffuse=[0.5, 0.5, 0.5],
        castshadow=False,
    )
    wb.add_light(
        name="ceiling_b",
        pos=[2.5, 0, 3.2],
        dir=[0, 0, -1],
        diffuse=[0.5, 0.5, 0.5],
        castshadow=False,
    )


def _add_tables(spec: mujoco.MjSpec, scenario: Scenario) -> None:
    for table in scenario.tables:
        L, W, H = table.size_m
        body = spec.worldbody.add_body(
            name=f"table_{table.name}",
            pos=[table.centre_m[0], table.centre_m[1], 0.0],
            quat=[np.cos(table.yaw / 2), 0, 0, np.sin(table.yaw / 2)],
        )
        body.add_geom(
            name=f"table_{table.name}_top",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=[0, 0, H - TABLE_TOP_THICKNESS_M / 2],
            size=[L / 2, W / 2, TABLE_TOP_THICKNESS_M / 2],
            rgba=list(TABLE_TOP_RGBA),
            group=0,
        )
        leg_h = H - TABLE_TOP_THICKNESS_M
        for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
            body.add_geom(
                name=f"table_{table.name}_leg{i}",
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                pos=[sx * (L / 2 - TABLE_LEG_INSET_M), sy * (W / 2 - TABLE_LEG_INSET_M), leg_h / 2],
                size=[TABLE_LEG_RADIUS_M, leg_h / 2, 0],
                rgba=list(TABLE_LEG_RGBA),
                group=0,
            )


def _reach(
    scenario: Scenario,
    plan: WorkerPlan,
    container: str,
    T_world_box: F64,
    at_s: float,
    duration_s: float,
) -> Reach:
    """Where a worker reaching into ``container`` at ``at_s`` stands and puts the hand."""
    walk = Workers.pose_on_path(plan, at_s)
    box = klt(scenario.container(container).model)
    T_box_world = invert(T_world_box)
    p_box = T_box_world[:2, :2] @ walk + T_box_world[:2, 3]
    half_in = np.array([box.inner_length, box.inner_width]) / 2 - REACH_INSIDE_WALL
    hand_box = np.append(np.clip(p_box, -half_in, half_in), -REACH_DEPTH_BELOW_RIM)
    target = T_world_box[:3, :3] @ hand_box + T_world_box[:3, 3]
    table = scenario.table(scenario.container(container).table)
    T_table_world = invert(table.T_world_table)
    # walk from the hand toward the worker until clear of the table top, plus the stand-off
    d = walk - target[:2]
    d /= max(float(np.linalg.norm(d)), 1e-9)
    o = T_table_world[:2, :2] @ target[:2] + T_table_world[:2, 3]
    u = T_table_world[:2, :2] @ d
    half = np.asarray(table.size_m[:2]) / 2
    with np.errstate(divide="ignore"):
        exits = np.where(np.abs(u) > 1e-9, (np.sign(u) * half - o) / u, np.inf)
    stand = target[:2] + d * (float(np.min(exits)) + STAND_OFF_TABLE)
    return Reach(target, stand, at_s, duration_s)


def _worker_plans(scenario: Scenario, T_boxes: dict[str, F64]) -> tuple[WorkerPlan, ...]:
    plans = []
    for w in scenario.workers:
        plan = WorkerPlan(
            w.name, np.asarray(w.path_m, dtype=float), w.speed_mps, w.loop, w.start_delay_s
        )
        if w.reach is not None:
            r = w.reach
            plan = replace(
                plan,
                reach=replace(
                    _reach(scenario, plan, r.container, T_boxes[r.container], r.at_s, r.duration_s),
                    then_leave=r.then_leave,
                ),
            )
        plans.append(plan)
    return tuple(plans)


def _set_robot_start(model: mujoco.MjModel, data: mujoco.MjData, scenario: Scenario) -> None:
    """Base, arm and pan-tilt at the scenario's start, the gripper fully open, servos holding."""
    robot = scenario.robot.description
    arm, ptu, gripper = robot.arm, robot.ptu, robot.gripper
    q = dict(zip(robot.base.joints, scenario.robot.start.pose, strict=True))
    q |= dict(zip(arm.joint_names, scenario.robot.arm, strict=True))
    q |= dict(zip(ptu.joints, scenario.robot.ptu_rad, strict=True))
    q |= dict.fromkeys(gripper.finger_joints, gripper.stroke_m / 2)
    for name, value in q.items():
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = value
    servos = (*zip(arm.joint_names, arm.actuators, strict=True), *((j, j) for j in ptu.joints))
    for joint, actuator in servos:
        data.ctrl[model.actuator(actuator).id] = q[joint]
    data.ctrl[model.actuator(gripper.actuator).id] = gripper.stroke_m


def build_spec(scenario: Scenario, seed: int) -> tuple[mujoco.MjSpec, dict[str, object]]:
    """The uncompiled world spec and what was placed where (container poses, part handles)."""
    rng_place, rng_parts = spawn(make_rng(seed), 2)
    robot = scenario.robot.description
    spec = mujoco.MjSpec.from_file(str(robot.model_path))
    # The robot never sleeps: an actuated tree that fell asleep would ignore its commands.
    spec.body(robot.base.body).sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER
    spec.modelname = f"kittingbot_{scenario.name}"
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    spec.visual.quality.offsamples = 0  # no multisampling: it would blend depth across edges
    spec.add_material(name="floor_mat", rgba=list(FLOOR_RGBA), reflectance=0.05)
    _add_room(spec, scenario)
    _add_tables(spec, scenario)
    placed: dict[str, object] = {"T_boxes": {}, "supports": {}, "pipes": {}, "handles": {}}
    T_boxes: dict[str, F64] = placed["T_boxes"]  # type: ignore[assignment]
    for c in scenario.containers:
        noise = c.jitter.sample(rng_place)
        T_world_box = scenario.T_world_container(c.name, noise)
        model = klt(c.model)
        insert = None
        if c.insert is not None:
            insert = slotted_insert(c.insert.slots, c.insert.pitch_m)
        handle = simparts.add_container(spec.worldbody, c.name, model, T_world_box, insert)
        T_boxes[c.name] = T_world_box
        placed["handles"][c.name] = handle  # type: ignore[index]
        kind, count = c.part.kind, c.part.count
        if kind == "pipe":
            pipes = [
                simparts.add_pipe(
                    spec, f"part_pipe_{_next(placed, 'pipe')}", T_world_box @ _above(0.5 + 0.1 * i)
                )
                for i in range(count)
            ]
            placed["pipes"][c.name] = pipes  # type: ignore[index]
        else:
            if insert is None:
                raise ValueError(f"container '{c.name}' holds supports but has no insert")
            slots = handle.T_parent_slots
            chosen = np.sort(
                rng_parts.choice(len(slots), size=min(count, len(slots)), replace=False)
            )
            names = []
            for k in chosen:
                T_part = simparts.support_slot_pose(
                    slots[k], simparts.SUPPORTS[kind], insert, rng_parts
                )
                h = simparts.add_support(spec, kind, f"part_{kind}_{_next(placed, kind)}", T_part)
                names.append(h.body_name)
            placed["supports"][c.name] = names  # type: ignore[index]
    for plan in _worker_plans(scenario, T_boxes):
        add_worker(spec, plan)
    placed["rng_parts"] = rng_parts
    return spec, placed


def _next(placed: dict[str, object], kind: str) -> int:
    counters: dict[str, int] = placed.setdefault("counters", {})  # type: ignore[assignment]
    counters[kind] = counters.get(kind, -1) + 1
    return counters[kind]


def _above(dz: float) -> F64:
    T = np.eye(4)
    T[2, 3] = dz
    return T


def sim_options(scenario: Scenario) -> simparts.SimOptions:
    """The world's physics options: those the parts are tested with, at the scenario's timestep.

    Elliptic friction cones (the gripper pads' grasps) with ``impratio`` 100 and the noslip
    pass (resting parts do not creep, so they fall asleep); sleeping on with
    :data:`SLEEP_TOLERANCE`. See :class:`~kittingbot.sim.parts.SimOptions` for the measurements.
    """
    return simparts.SimOptions(timestep=scenario.sim.timestep_s, sleep_tolerance=SLEEP_TOLERANCE)


def build_world(
    scenario: Scenario,
    seed: int | None = None,
    extend_spec: Callable[[mujoco.MjSpec], None] | None = None,
) -> World:
    """Compile the scenario's world for ``seed`` (default: the scenario's) and settle its parts.

    ``extend_spec`` may add bodies to the spec before it is compiled (tests and benchmarks: e.g.
    parked mocap obstacles or clutter that is moved into place later).
    """
    seed = scenario.seed if seed is None else seed
    t0 = time.perf_counter()
    spec, placed = build_spec(scenario, seed)
    if extend_spec is not None:
        extend_spec(spec)
    # Parts at rest sleep (MuJoCo's sleeping islands): they cost nothing until something that
    # is awake (the robot, a worker's mocap arm) touches them, which wakes them exactly.
    simparts.apply_sim_options(spec, sim_options(scenario))
    model = spec.compile()
    model.vis.map.znear = NEAR_CLIP_M / model.stat.extent  # the wrist camera sees its fingertips
    pipes_by_box: dict[str, list[simparts.PipeHandle]] = placed["pipes"]  # type: ignore[assignment]
    simparts.set_pipe_dof_lengths(model, [p for ps in pipes_by_box.values() for p in ps])
    data = mujoco.MjData(model)
    _set_robot_start(model, data, scenario)
    mujoco.mj_forward(model, data)
    reports = []
    rng_parts: np.random.Generator = placed["rng_parts"]  # type: ignore[assignment]
    T_boxes: dict[str, F64] = placed["T_boxes"]  # type: ignore[assignment]
    for name, pipes in pipes_by_box.items():
        if pipes:
            box = klt(scenario.container(name).model)
            reports.append(
                simparts.pile_pipes(
                    model,
                    data,
                    pipes,
                    T_boxes[name],
                    box,
                    rng_parts,
                    max_time=SETTLE_MAX_S,
                    speed_tol=SLEEP_TOLERANCE,
                )
            )
    supports: dict[str, list[str]] = placed["supports"]  # type: ignore[assignment]
    all_parts = [b for names in supports.values() for b in names]
    all_parts += [p.body_name for ps in pipes_by_box.values() for p in ps]
    if all_parts:
        reports.append(
            simparts.settle(
                model, data, all_parts, speed_tol=SLEEP_TOLERANCE, max_time=SETTLE_MAX_S
            )
        )
    data.time = 0.0
    state = np.zeros(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_INTEGRATION))
    mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    truths = []
    for c in scenario.containers:
        bodies = tuple(supports.get(c.name, [])) + tuple(
            p.body_name for p in pipes_by_box.get(c.name, [])
        )
        truths.append(ContainerTruth(c.name, c.model, T_boxes[c.name], c.part.kind, bodies))
    return World(
        scenario=scenario,
        seed=seed,
        model=model,
        state=state,
        containers=tuple(truths),
        pipes=tuple(p for ps in pipes_by_box.values() for p in ps),
        workers=_worker_plans(scenario, T_boxes),
        build_seconds=time.perf_counter() - t0,
        settle_reports=tuple(reports),
    )
