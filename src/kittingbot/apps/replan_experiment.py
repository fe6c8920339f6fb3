"""The replanning experiment (the paper's Fig. 9 made routine): execution monitoring, replanning
and speed & separation monitoring on the twin with unforeseen obstacles.

World: the showcase (with its walker, without its picker: see ``SUITE_WORKERS``) with three
obstacle slots (mocap bodies, parked until used): a box, a worker's arm and a walking person.
The robot stands at its start pose with the PTSS tilted down onto the arm's workspace. Each
seeded episode: the arm moves from the observation pose (the scenario's start configuration, TCP
forward and down) to above a random kit compartment (SMTO, on the known scene sensed before the
motion); one obstacle is inserted at a random time and place across the path — a box on the TCP
path before the arm gets there, a worker's arm reaching in onto the path and withdrawing after a
while, or a person walking by on a line clear of the arm's reach. Fairness: a box is only placed
where a monitoring camera (the PTSS or the wrist camera) sees it when it appears, with the arm
where it is then (rays through the camera's pixels, the arm in front of it hiding it:
:func:`seen_points`); an episode without such a place for its box is not run (``NO_FAIR_PLACE``).
The motion runs with :func:`execute_arm_motion` (PTSS and wrist camera, ``MONITOR_CAMERAS``, at
15 Hz sim time, compute charged to the robot clock) with the scenario's static laser map (walls
and table legs, as the navigation knows them), so people standing still beside the robot are
seen too.

Episode ``k`` of seed ``S`` is a function of (S, k) only (:func:`episode_rng`; its sensors'
noise is seeded from that stream, on a fresh simulation restored to the shared start state), so
``jobs`` > 1 (episodes in that many processes) gives the same episodes as a serial run — up to
the robot clock, which is charged the measured compute time and so differs by whole control
periods between any two runs, serial or not. Contacts and separation are measured on the twin's
ground truth every control period (:class:`Episode`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace

import mujoco
import numpy as np
from numpy.typing import NDArray

from kittingbot.config import load_scenario
from kittingbot.config.robot import load_robot
from kittingbot.core.parallel import map_in_processes, use_every_core
from kittingbot.core.records import JointTrajectory, RGBDFrame
from kittingbot.core.transforms import invert, transform_points
from kittingbot.execution.arm_executor import (
    CAMERA_DEPTH_MAX_M,
    CAMERA_PIXEL_STRIDE,
    EDGE_JUMP,
    OBSTACLE_MIN_POINTS,
    ROBOT_PADDING_M,
    ExecutionResult,
    depth_points,
    execute_arm_motion,
    known_scene,
    look_at,
    unexplained,
)
from kittingbot.execution.sim_robot import SimRobot
from kittingbot.navigation.localization import LikelihoodField, build_likelihood_field
from kittingbot.navigation.scenario_map import build_scenario_map
from kittingbot.perception.depth_filters import drop_flying_pixels
from kittingbot.planning import (
    DistanceField,
    PoseGoal,
    RobotModel,
    build_problem,
    fk_tip,
    remove_robot_points,
    solve,
    warm_up,
)
from kittingbot.planning.kinematics import sphere_centers
from kittingbot.planning.monitor import (
    MonitorConfig,
    Progress,
    command,
    ramp_time,
    sample_many,
    warm_up_monitor,
)
from kittingbot.planning.robots import arm_model
from kittingbot.planning.safety import SSMParams, protective_distance
from kittingbot.sensors import depth_noise
from kittingbot.sim.cameras import T_world_optical, camera_id
from kittingbot.sim.obstacles import PARK, Obstacle, ObstacleDriver, build_world_with_obstacles
from kittingbot.sim.simulation import SimState, Simulation
from kittingbot.sim.world import World

F64 = NDArray[np.float64]

ROBOT = load_robot()
"""The robot of the experiment (the showcase's)."""


KINDS = ("box", "arm", "person")
BOX_HALF = np.array([0.09, 0.09, 0.09])  # m
ARM_SIZE = np.array([0.045, 0.35, 0.0])  # radius, half length (m)
PERSON_SIZE = np.array([0.22, 0.65, 0.0])  # radius, half height (m)
PTU_TILT = 0.6
"""rad: the PTSS looks down onto the arm's workspace during arm motions."""
FIELD_RESOLUTION = 0.04  # m
FIELD_HALF = np.array([1.5, 1.5])  # m about the base, z from 0 to 2.2 m
MIN_VIEW_M = 0.7
"""m: obstacles are placed where the PTSS sees them at least this far (its depth starts at 0.3 m;
closer than this a box fills the view): only PTSS points beyond it count for a box's visibility
(a box 0.68 m away, a third of it sensed, was touched at its unsensed edge — episode 18 of the
first run with the point-count rule, which had dropped this condition)."""
GEOM_SPHERE, GEOM_CAPSULE = int(mujoco.mjtGeom.mjGEOM_SPHERE), int(mujoco.mjtGeom.mjGEOM_CAPSULE)
MOVING_RAD_S = 0.05
"""rad/s: the arm counts as moving when any joint is faster."""
LEAD_S = 0.9
"""s: a box or a worker's arm on the path is in place this long before any part of the arm
following the initial plan would touch it (a stop from full speed takes ≈ 0.55 s)."""
MIN_APPEAR_S = 0.1
"""s after the motion starts: the earliest an obstacle is in place."""
CONTACT_ALLOWANCE_M = 0.03
"""m: added to the collision spheres (without the model's margin) for the first-contact time
that sets the lead (the gripper's finger plates are not fully inside the planning spheres)."""
CONTACT_STEP_S = 0.02
"""s: sampling of the initial plan for the first-contact time."""
SEEN_MIN_POINTS = 3 * OBSTACLE_MIN_POINTS
"""depth points of a box that one monitoring camera must get when it appears (noise-free rays
through the monitor's pixels, less what the executor drops: see :func:`seen_points`); three
times the executor's cluster size, as about half of them survive the sensor noise (dev stream:
642 predicted, 332 sensed)."""
MONITOR_CAMERAS = (ROBOT.scene_camera.name, ROBOT.wrist_camera.name)
"""The cameras :func:`execute_arm_motion` monitors with in the suite: the PTSS and the wrist
camera (looking along the tool, it sees what the gripper moves towards)."""
CAMERA_NOISE = {c.name: depth_noise.camera_model(c.noise).depth for c in ROBOT.cameras}
"""Each camera's depth noise model (its nearest return and grazing-angle limit)."""
RENDERED_GROUPS = np.array([1, 1, 1, 0, 0, 0], np.uint8)
"""Geom groups the cameras render (visual: 0–2)."""
GOAL_CLEARANCE_M = 0.05
"""m: a box keeps this clearance from the goal configuration (else the task is infeasible)."""
ARM_REACH_M = 0.6
"""m: how far the worker's arm moves in (at ``ARM_SPEED`` m/s) before it holds still."""
ARM_SPEED = 1.0
BODY_WALK_M = 1.5
"""m: a worker reaching in walks this far to the table first (radially, at ``BODY_SPEED`` m/s)
and stands ``BODY_BEHIND_SHOULDER_M`` behind the shoulder of the arm that reaches in."""
BODY_SPEED = 1.0
BODY_BEHIND_SHOULDER_M = 0.1
DEFAULT_N = 12
"""episodes by default (≈ 10 min on the 2-core development VM)."""
SUITE_WORKERS = ("walker",)
"""The showcase's own workers in the suite's world: the walker passing the robot. The picker is
left out: every episode runs at sim time 1.5–30 s, while the picker idles at its first waypoint
(start delay 20 s) 1.45–1.7 m from the arm (S = 1.48 m), so it stopped every motion on that side
for up to 20 s; its reach (at 30 s, at table 1, 4 m away) never happens here. The inserted
walker and the worker reaching in are the suite's people near the arm."""
START_PHASES = 12
START_SPACING_S = 1.0
"""An episode starts from one of ``START_PHASES`` saved states ``START_SPACING_S`` s apart,
drawn per episode, so the twin's walker (12 s there and back) is anywhere on their walk. From a
single start state they passed the robot at the same moment of every episode, holding every
motion at its start: each box appeared while the arm waited, and no switch at speed was ever
tested (``replans_while_moving`` 0 of 34 at N = 60)."""
PARTIAL_EVERY = 10
"""episodes between writes of the partial result (``--json`` path with ``.partial.json``)."""
NO_PLAN = "no initial plan"
NO_FAIR_PLACE = "no fair place for the box"
"""Why an episode did not run: no initial plan, or no box candidate a camera sees."""
STOP_STREAM = 1 << 30
"""Index of the random stream of the stopping-time measurement (episodes use 0 … n − 1)."""


def episode_rng(seed: int, index: int) -> np.random.Generator:
    """The random stream of episode ``index`` of seed ``seed``: child ``index`` of
    ``SeedSequence(seed)`` (the same in any process and for any episode count)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))


def slots() -> list[Obstacle]:
    """The obstacle slots compiled into the world (geometry fixed; motions set per episode)."""
    z = np.zeros(3)
    return [
        Obstacle("box", "box", BOX_HALF, np.inf, z, z),
        Obstacle("arm", "arm", ARM_SIZE, np.inf, z, z),
        Obstacle("person", "person", PERSON_SIZE, np.inf, z, z),
    ]


class ObstacleRobot(SimRobot):
    """A SimRobot whose clock also moves the obstacles, and that records ground truth (contacts,
    clearance and separation of the arm to the obstacles) every control period."""

    def __init__(self, sim: Simulation, model: RobotModel, ssm: SSMParams) -> None:
        super().__init__(sim)
        self.driver = ObstacleDriver(sim, slots())
        self.model = model
        self.S = protective_distance(ssm)
        self.T_stop = ssm.stopping_time_s
        by_worker = _worker_geoms(sim)
        self._worker_ids = np.array([g for gs in by_worker.values() for g in gs], np.int64)
        self._workers: dict[str, NDArray[np.intp]] = {
            name: np.flatnonzero(np.isin(self._worker_ids, gs)) for name, gs in by_worker.items()
        }
        self.reset_truth()

    def reset_truth(self) -> None:
        """Clear the ground-truth records."""
        self.contacts: list[str] = []
        self.min_clearance = float("inf")
        self.violations = 0
        self.violations_by: dict[str, int] = {}
        self.breaches = 0
        self.entered: dict[str, float] = {}
        self.trace_t: list[float] = []
        self.trace_tcp: list[F64] = []

    def wait(self, seconds: float) -> None:
        """Advance the twin in control periods, moving obstacles and recording ground truth."""
        dt = self.sim.dt_control
        for _ in range(int(np.ceil(seconds / dt - 1e-9))):
            self.driver.step(dt)
            self._record()

    def _record(self) -> None:
        sim = self.sim
        for c in sim.robot_contacts():
            if c.other_body.startswith("obstacle_") or c.other_body.startswith("worker_"):
                self.contacts.append(f"{c.robot_geom}–{c.other_body}")
        q = sim.arm.position(sim.data)
        T = sim.T_world_base()
        c = sphere_centers(self.model, q[None], T)[0]
        r = self.model.sphere_radius - self.model.margin
        t = sim.time
        moving = float(np.abs(sim.arm.velocity(sim.data)).max()) > MOVING_RAD_S
        people: dict[str, float] = {}
        for ob in self.driver.obstacles:
            if t < ob.t_appear:
                continue
            d = _distance(ob, t, c, r)
            self.min_clearance = min(self.min_clearance, d)
            if ob.kind != "box":
                people[ob.name] = d
        if self._workers:
            d_geoms = _geoms_distance(sim, self._worker_ids, c, r)
            for name, sel in self._workers.items():
                people[name] = float(d_geoms[sel].min())
        for name, d in people.items():
            if d >= self.S:
                self.entered.pop(name, None)
                continue
            t_in = self.entered.setdefault(name, t)
            if moving:
                self.breaches += 1
                if t - t_in > self.T_stop:
                    self.violations += 1
                    self.violations_by[name] = self.violations_by.get(name, 0) + 1
        self.trace_t.append(t)
        self.trace_tcp.append(fk_tip(self.model, q, T)[:3, 3])


def _worker_geoms(sim: Simulation) -> dict[str, list[int]]:
    """Ids of the twin's workers' capsule and sphere geoms, by worker (``worker_<name>`` bodies
    and their ``_arm`` bodies)."""
    m = sim.model
    out: dict[str, list[int]] = {}
    for g in range(m.ngeom):
        body = m.body(int(m.geom_bodyid[g])).name
        if body.startswith("worker_") and int(m.geom_type[g]) in (GEOM_SPHERE, GEOM_CAPSULE):
            out.setdefault(body.removesuffix("_arm"), []).append(g)
    return out


def _geoms_distance(sim: Simulation, geoms: NDArray[np.int64], centres: F64, radii: F64) -> F64:
    """Smallest distance (m) between spheres (centres (S, 3), radii (S,)) and each capsule or
    sphere geom (G,) of the twin, where they are now: (G,)."""
    c = sim.data.geom_xpos[geoms]
    r, half = sim.model.geom_size[geoms, 0], sim.model.geom_size[geoms, 1]
    half = np.where(sim.model.geom_type[geoms] == GEOM_CAPSULE, half, 0.0)
    axis = sim.data.geom_xmat[geoms].reshape(-1, 3, 3)[:, :, 2] * half[:, None]
    a, ab = c - axis, 2 * axis  # (G, 3)
    L2 = np.maximum((ab * ab).sum(axis=1), 1e-12)
    u = np.clip(((centres[None] - a[:, None]) * ab[:, None]).sum(axis=2) / L2[:, None], 0, 1)
    near = a[:, None] + u[..., None] * ab[:, None]  # (G, S, 3)
    d = np.linalg.norm(centres[None] - near, axis=2) - radii[None]
    out: F64 = d.min(axis=1) - r
    return out


def _distance(ob: Obstacle, t: float, centres: F64, radii: F64) -> float:
    """Smallest distance (m) between spheres (centres (S, 3), radii (S,)) and the obstacle at
    time ``t`` (boxes are axis-aligned; negative: penetration)."""
    if ob.kind == "box":
        q = np.abs(centres - ob.position(t)) - ob.size
        out = np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
        return float(np.min(out - radii))
    a, b, rad = ob.segment(t)
    return float(np.min(_segment_distance(centres, a, b) - radii) - rad)


def _segment_distance(p: F64, a: F64, b: F64) -> F64:
    """Distances (m,) from points (m, 3) to the segment a–b."""
    ab = b - a
    L2 = float(ab @ ab)
    s = np.clip(((p - a) @ ab) / L2, 0.0, 1.0) if L2 > 1e-12 else np.zeros(p.shape[0])
    return np.linalg.norm(p - (a + s[:, None] * ab), axis=1)


@dataclass
class Context:
    """What the episodes share: the world, the planning model, the SSM parameters, the saved
    start states (``START_PHASES``) and the static laser map; ``sim`` and ``robot`` are the
    current episode's (a fresh simulation per episode, see :func:`new_episode_sim`)."""

    world: World
    sim: Simulation
    robot: ObstacleRobot
    model: RobotModel
    ssm: SSMParams
    starts: tuple[SimState, ...]
    laser_map: LikelihoodField
    skipped: str = ""
    """Why the last :func:`run_episode` returned None ("" if it did not)."""

    @property
    def start(self) -> SimState:
        """The first start state (PTSS down, settled)."""
        return self.starts[0]


def make_context(seed: int, ssm: SSMParams | None = None, workers: bool = True) -> Context:
    """Build the world with obstacle slots (and the scenario's ``SUITE_WORKERS`` unless
    ``workers`` is False), point the PTSS down and settle; warm up SMTO."""
    prm = ssm if ssm is not None else SSMParams()
    scenario = load_scenario("showcase")
    kept = tuple(w for w in scenario.workers if workers and w.name in SUITE_WORKERS)
    scenario = scenario.model_copy(update={"workers": kept})
    world = build_world_with_obstacles(scenario, slots(), seed)
    sim = Simulation(world, seed=seed)
    model = arm_model(load_robot())
    warm_up(model)
    warm_up_monitor(model)
    robot = ObstacleRobot(sim, model, prm)
    robot.point_ptu(0.0, PTU_TILT)
    sim.step(1.5)
    starts = [sim.save_state()]
    for _ in range(START_PHASES - 1):
        sim.step(START_SPACING_S)
        starts.append(sim.save_state())
    laser_map = build_likelihood_field(build_scenario_map(scenario).grid)
    return Context(world, sim, robot, model, prm, tuple(starts), laser_map)


def new_episode_sim(ctx: Context, sensor_seed: int, start: int = 0) -> None:
    """Replace the context's simulation by a fresh one whose sensor noise is seeded with
    ``sensor_seed``, restored to start state ``start`` (obstacles parked, truth cleared; the
    workers, whose mocap poses the physics state does not hold, placed at its time)."""
    ctx.sim.close()
    ctx.sim = Simulation(ctx.world, seed=sensor_seed)
    ctx.sim.restore_state(ctx.starts[start])
    ctx.sim.workers.update(ctx.sim.data, ctx.sim.time)
    mujoco.mj_forward(ctx.sim.model, ctx.sim.data)
    ctx.robot = ObstacleRobot(ctx.sim, ctx.model, ctx.ssm)


def scene_field(ctx: Context) -> DistanceField:
    """The known scene: the PTSS frame before the motion, the robot's own points removed."""
    T = ctx.sim.T_world_base()
    lo = np.r_[T[:2, 3] - FIELD_HALF, 0.0]
    hi = np.r_[T[:2, 3] + FIELD_HALF, 2.2]
    q = ctx.robot.arm_state().position
    pts = remove_robot_points(ctx.model, q, T, depth_points(ctx.robot), ROBOT_PADDING_M)
    return known_scene(pts, lo, hi, FIELD_RESOLUTION)


def initial_plan(
    ctx: Context, rng: np.random.Generator, field: DistanceField, slot: int, dz: float
) -> JointTrajectory | None:
    """SMTO from the current arm state to ``dz`` m above kit compartment ``slot``, TCP down."""
    sim, m = ctx.sim, ctx.model
    T = sim.T_world_base()
    q0 = ctx.robot.arm_state().position
    T_goal = np.eye(4)
    T_goal[:3, :3] = fk_tip(m, q0, T)[:3, :3]
    T_goal[:3, 3] = (T @ sim.T_base_site(f"kit_slot_{slot}"))[:3, 3] + [0.0, 0.0, dz]
    res = solve(build_problem(m, q0, PoseGoal(T_goal), rng, T_world_root=T, field=field), rng)
    return res.trajectory if res.success else None


def tcp_path(ctx: Context, traj: JointTrajectory) -> F64:
    """TCP positions (k, 3) in world at the trajectory's knots."""
    T = ctx.sim.T_world_base()
    return np.array([fk_tip(ctx.model, q, T)[:3, 3] for q in traj.positions])


def visible(frame: RGBDFrame, p_world: F64) -> NDArray[np.bool_]:
    """Which world points (k, 3) the camera of ``frame`` sees from where it took it (in the
    image, ``MIN_VIEW_M``–3 m deep)."""
    p_cam = transform_points(invert(frame.T_world_cam), p_world)
    uv = frame.info.project(np.where(p_cam[:, 2:] > 0, p_cam, 1.0))
    inside = (uv[:, 0] > 40) & (uv[:, 0] < frame.info.width - 40)
    inside &= (uv[:, 1] > 40) & (uv[:, 1] < frame.info.height - 40)
    return inside & (p_cam[:, 2] > MIN_VIEW_M) & (p_cam[:, 2] < 3.0)


def point_ptss(ctx: Context, traj: JointTrajectory) -> None:
    """Point the PTSS at the part of the TCP path farther than ``MIN_VIEW_M`` from it."""
    p = tcp_path(ctx, traj)
    eye = ctx.robot.rgbd("ptss_rgbd").T_world_cam[:3, 3]
    far = p[np.linalg.norm(p - eye, axis=1) > MIN_VIEW_M + 0.2]
    look_at(ctx.robot, (far if far.shape[0] else p).mean(axis=0), ctx.sim.T_world_base())


def first_contact_time(
    ctx: Context, traj: JointTrajectory, ob: Obstacle, t_at: float, allowance_m: float
) -> float:
    """Earliest time (s of ``traj``) at which the arm's collision spheres (without the model's
    margin) following ``traj`` come within ``allowance_m`` of the obstacle as it is at sim time
    ``t_at`` (inf: never)."""
    ts = np.arange(0.0, traj.duration + CONTACT_STEP_S, CONTACT_STEP_S)
    qs = sample_many(traj, ts)[0]
    c = sphere_centers(ctx.model, qs, ctx.sim.T_world_base())
    r = ctx.model.sphere_radius - ctx.model.margin + allowance_m
    hit = [k for k in range(ts.shape[0]) if _distance(ob, t_at, c[k], r) < 0.0]
    return float(ts[hit[0]]) if hit else float("inf")


def _on_path_candidates(
    ctx: Context, traj: JointTrajectory, u_range: tuple[float, float], view: RGBDFrame
) -> tuple[F64, F64, NDArray[np.bool_]]:
    """Fractions (k,) of the motion, their TCP points (k, 3) and which the PTSS (``view``)
    sees."""
    us = np.linspace(u_range[0], u_range[1], 23)
    qs = sample_many(traj, us * traj.duration)[0]
    T = ctx.sim.T_world_base()
    ps = np.array([fk_tip(ctx.model, q, T)[:3, 3] for q in qs])
    return us, ps, visible(view, ps)


def seen_points(
    ctx: Context,
    ob: Obstacle,
    q_arm: F64,
    scene: DistanceField | None = None,
    cameras: tuple[str, ...] = MONITOR_CAMERAS,
) -> int:
    """The most depth points of box ``ob`` (in place, the other obstacles parked) that one of
    ``cameras`` gets with the arm at ``q_arm`` (n,) and the rest of the twin as it is now:
    noise-free rays through the monitor's pixels (``CAMERA_PIXEL_STRIDE``) against the rendered
    geometry (but the camera's own body: its housing, which the renderer clips), within the
    camera's depth range (the PTSS's from ``MIN_VIEW_M``) and grazing-angle limit, less the
    points the executor drops (flying pixels at depth edges, on the robot, or explained by the
    known ``scene``). The arm hides what it stands in front of."""
    m = ctx.sim.model
    d = mujoco.MjData(m)
    d.qpos[:] = ctx.sim.data.qpos
    d.mocap_pos[:] = ctx.sim.data.mocap_pos
    d.mocap_quat[:] = ctx.sim.data.mocap_quat
    d.qpos[[int(m.joint(j).qposadr[0]) for j in ROBOT.arm.joint_names]] = q_arm
    for o in slots():
        d.mocap_pos[int(m.body_mocapid[m.body(f"obstacle_{o.name}").id])] = PARK
    k = int(m.body_mocapid[m.body(f"obstacle_{ob.name}").id])
    d.mocap_pos[k] = ob.p_end
    d.mocap_quat[k] = (1.0, 0.0, 0.0, 0.0)
    mujoco.mj_fwdPosition(m, d)
    box = m.geom(f"obstacle_{ob.name}").id
    T_base = ctx.sim.T_world_base()
    best = 0
    for cam in cameras:
        cid = camera_id(m, cam)
        T = T_world_optical(d, cid)
        info = ctx.sim.camera_info(cam)
        u, v = np.meshgrid(
            np.arange(0, info.width, CAMERA_PIXEL_STRIDE[cam]),
            np.arange(0, info.height, CAMERA_PIXEL_STRIDE[cam]),
        )
        ray_cam = np.stack([(u - info.cx) / info.fx, (v - info.cy) / info.fy, np.ones(u.shape)])
        ray_cam = ray_cam.reshape(3, -1).T
        norm = np.linalg.norm(ray_cam, axis=1)
        vec = (ray_cam / norm[:, None]) @ T[:3, :3].T
        n = vec.shape[0]
        geom, dist, normal = np.empty(n, np.int32), np.empty(n), np.empty(3 * n)
        z_max = CAMERA_DEPTH_MAX_M[cam]
        mujoco.mj_multiRay(
            m, d, T[:3, 3].copy(), np.ascontiguousarray(vec).ravel(), RENDERED_GROUPS, True,
            int(m.cam_bodyid[cid]), geom, dist, normal, n, z_max * float(norm.max()),
        )  # fmt: skip
        z = np.where(geom >= 0, dist / norm, np.nan)  # depth along the optical axis
        z = drop_flying_pixels(z.reshape(u.shape).astype(np.float32), EDGE_JUMP).ravel()
        noise = CAMERA_NOISE[cam]
        cos = np.abs((normal.reshape(-1, 3) * vec).sum(axis=1))
        graze = noise.grazing_angle_rad if noise.grazing_angle_rad is not None else np.pi / 2
        hit = (geom == box) & np.isfinite(z) & (cos >= np.cos(graze))  # half lost beyond
        z_min = max(noise.z_min_m, MIN_VIEW_M if cam == MONITOR_CAMERAS[0] else 0.0)
        hit &= (z >= z_min) & (z <= z_max)
        p = T[:3, 3] + dist[hit, None] * vec[hit]
        p = remove_robot_points(ctx.model, q_arm, T_base, p, ROBOT_PADDING_M)
        if scene is not None:
            p = unexplained(p, scene)
        best = max(best, int(p.shape[0]))
    return best


def place_obstacle(
    kind: str,
    traj: JointTrajectory,
    ctx: Context,
    t0: float,
    rng: np.random.Generator,
    u_range: tuple[float, float] = (0.3, 0.85),
    scene: DistanceField | None = None,
) -> Obstacle | None:
    """An obstacle of ``kind`` for a motion ``traj`` starting at sim time ``t0``: on the path
    (box, arm) at least ``LEAD_S`` before any part of the arm would touch it (the arm can stop):
    a box clear of the goal configuration (else the task is infeasible) where a monitoring
    camera sees it when it appears (``SEEN_MIN_POINTS`` of it with the arm where the plan has it
    then, :func:`seen_points`; ``scene`` the known scene, whose surfaces explain points), a
    worker's arm where the PTSS's frustum holds the TCP path and the arm along its reach; or
    walking by clear of the arm's reach (person). If no candidate meets all of this (short
    motions), the one that meets the view and goal conditions and leaves the most time is used,
    appearing at once; for a box, None if no candidate meets them."""
    T = ctx.sim.T_world_base()
    D = traj.duration
    if kind == "person":
        base = T[:3, 3]
        ang = rng.uniform(-np.pi, np.pi)
        d_min = rng.uniform(1.35, 1.9)  # m from the arm's axis to the walking line
        n = np.array([np.cos(ang), np.sin(ang), 0.0])
        along = np.array([-n[1], n[0], 0.0])
        c = base + d_min * n + np.array([0.0, 0.0, PERSON_SIZE[0] + PERSON_SIZE[1]])
        speed = rng.uniform(0.8, 1.4)
        return Obstacle(
            "person", "person", PERSON_SIZE, t0 + rng.uniform(0.0, 0.5 * D),
            c - 2.5 * along, c + 2.5 * along, speed,
        )  # fmt: skip
    view = ctx.robot.rgbd("ptss_rgbd")
    us, ps, seen = _on_path_candidates(ctx, traj, u_range, view)
    goal = sphere_centers(ctx.model, traj.positions[-1:], T)[0]
    best: tuple[tuple[bool, float], Obstacle] | None = None
    for k in rng.permutation(us.shape[0]):
        ob = _obstacle_at(kind, ps[k], T, rng)
        if kind == "box" and not np.isfinite(first_contact_time(ctx, traj, ob, 0.0, 0.0)):
            continue  # not on the path: the initial plan would not touch it
        t_hit = first_contact_time(ctx, traj, ob, _in_place(ob), CONTACT_ALLOWANCE_M)
        if kind == "arm":
            fair = bool(seen[k]) and _arm_visible(view, ob)
        else:  # a box: seen when it appears (tested below, once it is timed)
            fair = _distance(ob, 0.0, goal, ctx.model.sphere_radius) >= GOAL_CLEARANCE_M
        lo = MIN_APPEAR_S + _in_place(ob) - ob.t_appear  # appears after the motion starts
        latest = min(t_hit, D) - LEAD_S
        if fair and latest >= lo:
            timed = _timed(ob, t0 + float(rng.uniform(lo, latest)))
            if kind != "box" or _box_seen(ctx, traj, timed, t0, scene):
                return timed
            fair = False  # hidden from every camera when it appears
        if best is None or (fair, latest - lo) > best[0]:
            at_once = _timed(ob, t0 + MIN_APPEAR_S + _in_place(ob) - ob.t_appear)
            if fair and kind == "box" and not _box_seen(ctx, traj, at_once, t0, scene):
                fair = False
            if best is None or (fair, latest - lo) > best[0]:
                best = ((fair, latest - lo), at_once)
    assert best is not None
    if kind == "box" and not best[0][0]:
        return None
    return best[1]


def _box_seen(
    ctx: Context, traj: JointTrajectory, ob: Obstacle, t0: float, scene: DistanceField | None
) -> bool:
    """Whether a monitoring camera gets ``SEEN_MIN_POINTS`` of box ``ob`` when it appears, the
    arm where the motion ``traj`` (started at sim time ``t0``) has it then."""
    q = sample_many(traj, np.array([ob.t_appear - t0]))[0][0]
    return seen_points(ctx, ob, q, scene) >= SEEN_MIN_POINTS


def _obstacle_at(kind: str, p: F64, T_world_base: F64, rng: np.random.Generator) -> Obstacle:
    """A box just below the TCP path point ``p`` (3,), or a worker's arm reaching in
    horizontally from outside with the hand there (appearing at t = 0 with no motion delay)."""
    if kind == "box":
        c = p + rng.uniform(-0.04, 0.04, 3) + np.array([0.0, 0.0, -0.12])
        return Obstacle("box", "box", BOX_HALF, 0.0, c, c)
    radial = p - T_world_base[:3, 3]
    radial[2] = 0.0
    direction = radial / max(float(np.linalg.norm(radial)), 1e-9)
    tip = p + rng.uniform(-0.03, 0.03, 3) - np.array([0.0, 0.0, 0.1])
    p_end = tip + direction * ARM_SIZE[1]
    p_start = p_end + direction * ARM_REACH_M
    return Obstacle(
        "arm", "arm", ARM_SIZE, 0.0, p_start, p_end, ARM_SPEED, hold_s=rng.uniform(1.0, 2.5)
    )


def worker_body(arm: Obstacle) -> Obstacle:
    """The body of the worker whose ``arm`` reaches in (the ``person`` slot): it walks in
    radially at ``BODY_SPEED`` over ``BODY_WALK_M``, stands at the shoulder while the arm
    reaches in, holds and withdraws, then walks back out and disappears."""
    direction = arm.p_start - arm.p_end
    direction[2] = 0.0
    direction /= max(float(np.linalg.norm(direction)), 1e-9)
    shoulder = arm.p_end + direction * arm.size[1]
    stand = shoulder + direction * BODY_BEHIND_SHOULDER_M
    stand[2] = PERSON_SIZE[0] + PERSON_SIZE[1]
    walk_s = BODY_WALK_M / BODY_SPEED
    reach_s = _in_place(arm) - arm.t_appear
    return Obstacle(
        "person", "person", PERSON_SIZE, arm.t_appear - walk_s, stand + direction * BODY_WALK_M,
        stand, BODY_SPEED, hold_s=2 * reach_s + arm.hold_s,
    )  # fmt: skip


def _in_place(ob: Obstacle) -> float:
    """Sim time (s) at which ``ob`` has reached its end position."""
    L = float(np.linalg.norm(ob.p_end - ob.p_start))
    return ob.t_appear + (L / ob.speed if ob.speed > 0 else 0.0)


def _timed(ob: Obstacle, t_there: float) -> Obstacle:
    """``ob`` timed to be in place (a box appears, an arm has reached in) at sim time
    ``t_there``."""
    return replace(ob, t_appear=t_there - (_in_place(ob) - ob.t_appear))


def _arm_visible(view: RGBDFrame, ob: Obstacle) -> bool:
    """Whether the PTSS frustum (of ``view``) holds the worker's arm along its reach (points on
    its axis at the start and the end of the motion)."""
    pts = []
    for p in (ob.p_start, ob.p_end):
        axis = ob.R_world()[:, 2] * ob.size[1]
        pts += [p - axis, p, p + axis]
    return bool(visible(view, np.array(pts)).all())


@dataclass(frozen=True)
class Episode:
    """One episode's outcome (see the module docstring for the metrics)."""

    kind: str
    result: ExecutionResult
    collided: bool
    violations: int
    violations_by: dict[str, int]
    breaches: int
    min_clearance_m: float
    detection_latency_s: float
    obstacle: Obstacle
    initial_tcp: F64
    executed_tcp: F64


def run_episode(
    ctx: Context,
    kind: str,
    rng: np.random.Generator,
    on_cycle: Callable[[float], None] | None = None,
    slot: int | None = None,
    u_range: tuple[float, float] = (0.3, 0.85),
) -> Episode | None:
    """Reset (a fresh simulation at a random one of the start states, its sensor noise seeded
    from a child stream of ``rng``: the draws of ``rng`` itself are the task's), plan to kit
    compartment ``slot`` (random if None), insert an obstacle of ``kind`` (on the path between
    the fractions ``u_range`` of the motion) and execute; None if there is no initial plan or
    no fair place for a box (``ctx.skipped`` says which). ``on_cycle`` is called after every
    monitor cycle with the sim time."""
    ctx.skipped = ""
    aux = np.random.default_rng(rng.bit_generator.seed_seq.spawn(1)[0])  # type: ignore[attr-defined]
    new_episode_sim(ctx, int(aux.integers(2**31)), int(aux.integers(len(ctx.starts))))
    field = scene_field(ctx)
    k_slot = int(rng.integers(1, 4)) if slot is None else slot
    traj = initial_plan(ctx, rng, field, k_slot, float(rng.uniform(0.25, 0.35)))
    if traj is None:
        ctx.skipped = NO_PLAN
        return None
    point_ptss(ctx, traj)
    field = scene_field(ctx)
    # the motion starts after the executor's first separation-monitoring frames
    t0 = ctx.robot.now() + ctx.ssm.warmup_s
    ob = place_obstacle(kind, traj, ctx, t0, rng, u_range, field)
    if ob is None:
        ctx.skipped = NO_FAIR_PLACE
        return None
    placed = [ob, worker_body(ob)] if kind == "arm" else [ob]
    names = {o.name for o in placed}
    ctx.robot.driver.set_obstacles([*placed, *(o for o in slots() if o.name not in names)])
    T = ctx.sim.T_world_base()
    tcp0 = tcp_path(ctx, traj)
    res = execute_arm_motion(
        ctx.robot, ctx.model, traj, field, T, rng, ssm=ctx.ssm, on_cycle=on_cycle,
        laser_map=ctx.laser_map, cameras=MONITOR_CAMERAS,
    )  # fmt: skip
    det = res.first_detection_t - ob.t_appear if kind != "person" else float("nan")
    return Episode(
        kind,
        res,
        bool(ctx.robot.contacts),
        ctx.robot.violations,
        dict(ctx.robot.violations_by),
        ctx.robot.breaches,
        ctx.robot.min_clearance,
        det,
        ob,
        tcp0,
        np.array(ctx.robot.trace_tcp),
    )


def measure_stopping_time(ctx: Context, rng: np.random.Generator) -> float:
    """Sim time (s) from a stop command at full speed to the arm at rest (all joints below
    ``MOVING_RAD_S``), plus the frames it takes to classify a moving person
    (``min_track_frames`` monitor periods)."""
    ctx.sim.restore_state(ctx.start)
    field = scene_field(ctx)
    traj = initial_plan(ctx, rng, field, 2, 0.3)
    if traj is None:
        return float("nan")
    robot = SimRobot(ctx.sim)
    t0 = robot.now()
    robot.follow_arm_trajectory(traj)
    t_fast = float(traj.times[np.argmax(np.abs(traj.velocities).max(axis=1))])
    robot.wait(t_fast)
    t1 = robot.now()
    prog = Progress(t0, 0.0, 1.0, 1.0, 0.0)
    tau, _ = prog.at(t1)
    brake = Progress(t1, tau, 1.0, 0.0, ramp_time(ctx.model, traj, 1.0))
    robot.follow_arm_trajectory(command(traj, brake, t1))
    while float(np.abs(ctx.sim.arm.velocity(ctx.sim.data)).max()) > MOVING_RAD_S:
        robot.wait(0.01)
        if robot.now() - t1 > 3.0:
            break
    return robot.now() - t1 + ctx.ssm.min_track_frames / MonitorConfig().rate_hz


_WORKER: list[Context] = []
"""The context of an episode worker process (built once by :func:`_init_worker`)."""


def _init_worker(seed: int) -> None:
    """Episode worker: may use every core (the suite's runner pins its process to one), builds
    its context."""
    use_every_core()
    _WORKER.append(make_context(seed))


def _episode_job(seed_index: tuple[int, int]) -> Episode | str:
    seed, k = seed_index
    ep = run_episode(_WORKER[0], KINDS[k % len(KINDS)], episode_rng(seed, k))
    return ep if ep is not None else _WORKER[0].skipped


def run_episodes(
    ctx: Context, seed: int, indices: Sequence[int], jobs: int = 1
) -> Iterator[tuple[int, Episode | str]]:
    """Episodes ``indices`` of seed ``seed`` (kinds in turn by index), in order: in this
    process on ``ctx`` (``jobs`` = 1) or over ``jobs`` spawned worker processes, each with its
    own context; the same episodes either way (each is seeded from (seed, index) only). An
    episode that did not run is the reason (``NO_PLAN``, ``NO_FAIR_PLACE``)."""
    if jobs <= 1:
        for k in indices:
            ep = run_episode(ctx, KINDS[k % len(KINDS)], episode_rng(seed, k))
            yield k, ep if ep is not None else ctx.skipped
        return
    runs = map_in_processes(_episode_job, [(seed, k) for k in indices], jobs, _init_worker, (seed,))
    yield from zip(indices, runs, strict=True)
