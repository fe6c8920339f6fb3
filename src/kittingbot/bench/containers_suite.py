"""Suite ``containers``: container detection and pose on twin renders (paper §4.1, issue 3).

Each world is the showcase with the ES1 box turned by a seeded yaw in ±``MAX_BOX_YAW_DEG`` on
table 1 and a smaller KLT with parts beside it as clutter. Views are placed by moving the base
(``base_x/base_y/base_yaw``) and aiming the PTU so that the box appears at a random pixel near the
image centre, seen from ``DISTANCE_M`` with viewing azimuths in ±``MAX_AZIMUTH_DEG`` about the
table's open side; in ``WORKER_SHARE`` of the views the picking worker's arm is moved across the
line of sight to the rim (its mocap body), the walker is wherever its path puts it.
A view is kept when the whole rim is in the image and at least ``MIN_RIM_VISIBLE`` of it is
unoccluded (measured on the clean render). Box-free views have no box of the model in the image:
half look at the clutter KLT, half anywhere else in the room (walls, floor, the walker). Frames
come from ``Simulation.rgbd("ptss_rgbd")`` with sensor noise on; the detector sees only the frame.
Errors are against ``World.container("es1_box").T_world_box`` modulo the rim's 180° yaw symmetry.
Time: thread CPU time of ``detect_containers`` with OpenCV on one thread, after one warm-up frame.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cv2
import numpy as np
from rich.console import Console

from kittingbot.assets.containers import ContainerModel, klt
from kittingbot.bench.results import SuiteResult, summary
from kittingbot.config import Scenario, load_scenario
from kittingbot.config.robot import load_robot
from kittingbot.core.rng import make_rng
from kittingbot.core.transforms import R_to_quat, invert, rot_z, transform_points
from kittingbot.perception.container_model import rim_edges
from kittingbot.perception.container_params import DetectorParams
from kittingbot.perception.containers import detect_containers
from kittingbot.sim.simulation import Simulation
from kittingbot.sim.workers import ARM_LENGTH
from kittingbot.sim.world import World, build_world

ROBOT = load_robot()
"""The robot the suite measures (the showcase's)."""

BOX = "es1_box"
"""The container whose pose is measured."""
CLUTTER = "clutter_box"
"""The smaller KLT placed beside it."""
MAX_BOX_YAW_DEG = 30.0
DISTANCE_M = (0.7, 2.0)
"""Camera-to-box-centre distance range (m); views nearer than the robot can reach are resampled."""
MAX_AZIMUTH_DEG = 60.0
"""Viewing azimuth about the normal of table 1's open side (degrees)."""
PIXEL_OFFSET = (100.0, 70.0)
"""Largest offset (px) of the box centre from the image centre (u, v)."""
WORKER_SHARE = 0.35
"""Share of box views with the worker's arm over the rim (:func:`arm_over_rim`)."""
ARM_HEIGHT = (0.04, 0.25)
"""Height range (m) above the rim at which the arm crosses the line of sight."""
ARM_REACH_SHARE = 0.8
MIN_RIM_VISIBLE = 0.7
"""Views with a larger hidden share of the rim than 30 % are resampled."""
VIEWS_PER_WORLD = 20
BOX_FREE_SHARE = 0.2
"""Box-free views per box view (100 per 500)."""
MAX_POSITION_ERROR = 0.010
MAX_ROTATION_ERROR_DEG = 1.0
NMS_DISTANCE = 0.1
"""m: a detection whose centre is farther than this from the box is another (wrong) container."""
ROOM_MARGIN = 0.15
"""Base footprint clearance (m) to the walls and the table."""


@dataclass(frozen=True)
class ViewOutcome:
    """One benchmark view: ``has_box``; ``detected`` (anything reported); the top detection's
    errors (m, degrees; NaN without one); ``time_s`` thread CPU time of the detector;
    ``distance`` camera–box (m, NaN box-free); ``rim_visible`` share of the rim unoccluded;
    ``n_wrong`` detections farther than ``NMS_DISTANCE`` from the box (all of them box-free);
    ``reason`` the detector's no-detection reason ("" when something was reported)."""

    has_box: bool
    detected: bool
    n_wrong: int
    position_error: float
    rotation_error_deg: float
    time_s: float
    distance: float
    rim_visible: float
    reason: str = ""


def pose_error(T_est: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """Position (m) and rotation (degrees) error modulo the rim's 180° turn about z."""
    dp = float(np.linalg.norm(T_est[:3, 3] - T_true[:3, 3]))
    R = T_true[:3, :3].T @ T_est[:3, :3]
    angles = []
    for Rs in (R, R @ np.diag([-1.0, -1.0, 1.0])):
        c = np.clip((np.trace(Rs) - 1.0) / 2.0, -1.0, 1.0)
        angles.append(float(np.degrees(np.arccos(c))))
    return dp, min(angles)


def scenario_for(base: Scenario, rng: np.random.Generator) -> Scenario:
    """The showcase with the ES1 box at a random yaw and a clutter KLT beside it on table 1."""
    data = base.model_dump(mode="json", exclude_none=True)
    box = next(c for c in data["containers"] if c["name"] == BOX)
    box["yaw_deg"] = float(rng.uniform(-MAX_BOX_YAW_DEG, MAX_BOX_YAW_DEG))
    box["offset_m"] = [0.0, -0.05]
    box["jitter"] = {"position_m": 0.01, "yaw_deg": 0.0}
    side = float(rng.choice([-1.0, 1.0]))
    data["containers"].append(
        {
            "name": CLUTTER,
            "model": "RL-KLT 4147",
            "table": box["table"],
            "offset_m": [side * 0.57, float(rng.uniform(-0.15, 0.15))],
            "yaw_deg": 90.0 + float(rng.uniform(-10.0, 10.0)),
            "part": {"kind": "es1", "count": 3},
            "insert": {"slots": 4, "pitch_m": 0.08},
        }
    )
    return Scenario.model_validate(data)


class ViewRig:
    """Places the robot's PTSS by writing base and PTU joint positions (then ``mj_forward``)."""

    def __init__(self, sim: Simulation) -> None:
        self.sim = sim
        self.info = sim.camera_info(ROBOT.scene_camera.name)
        self._lo = ROBOT.ptu.lower
        self._hi = ROBOT.ptu.upper
        # Pan axis position (2,) in the base frame, from the model at the base origin.
        self.set(np.zeros(3), np.zeros(2))
        self.pan_xy = sim.body_pose("ptu_pan_link")[:2, 3].copy()

    def set(self, base: np.ndarray, ptu: np.ndarray) -> None:
        """Base (x, y, yaw) in m, rad and PTU (pan, tilt) in rad."""
        self.sim.teleport_joints(
            (*ROBOT.base.joints, *ROBOT.ptu.joints), np.concatenate([base, ptu])
        )

    def T_world_cam(self) -> np.ndarray:
        """Optical frame of the PTSS now (4, 4)."""
        return self.sim.T_world_camera(ROBOT.scene_camera.name)

    def base_for_camera(self, cam_xy: np.ndarray, yaw: float) -> np.ndarray:
        """Base (x, y, yaw) whose pan axis stands at ``cam_xy`` (2,) in world."""
        p = rot_z(yaw)[:2, :2] @ self.pan_xy
        return np.array([cam_xy[0] - p[0], cam_xy[1] - p[1], yaw])

    def aim(self, base: np.ndarray, p_world: np.ndarray, pixel: np.ndarray) -> bool:
        """Pan/tilt that put ``p_world`` (3,) at ``pixel`` (2,); False if out of the PTU range."""
        q = np.zeros(2)
        info = self.info
        for _ in range(8):
            self.set(base, q)
            p = transform_points(invert(self.T_world_cam()), p_world[None])[0]
            want = np.array([(pixel[0] - info.cx) / info.fx, (pixel[1] - info.cy) / info.fy])
            have_az = np.arctan2(p[0], p[2])
            have_el = np.arctan2(p[1], np.hypot(p[0], p[2]))
            d_pan = -(have_az - np.arctan(want[0]))  # pan about +z turns the view left
            d_tilt = have_el - np.arctan(want[1])  # tilt positive = view down
            q = q + np.array([d_pan, d_tilt])
            q[0] = (q[0] + np.pi) % (2 * np.pi) - np.pi
            if abs(d_pan) < 1e-4 and abs(d_tilt) < 1e-4:
                break
        if np.any(q < self._lo) or np.any(q > self._hi):
            return False
        self.set(base, q)
        return True


def footprint_clear(base: np.ndarray, world: World) -> bool:
    """True if the base footprint keeps ``ROOM_MARGIN`` to every table and wall."""
    sc = world.scenario
    half = np.array(ROBOT.base.footprint_m) / 2 + ROOM_MARGIN
    R = rot_z(base[2])[:2, :2]
    corners = np.array([[sx * half[0], sy * half[1]] for sx in (-1, 1) for sy in (-1, 1)])
    c_world = corners @ R.T + base[:2]
    room = np.array(sc.room.size_m) / 2
    if np.any(np.abs(c_world) > room - sc.room.wall_thickness_m):
        return False
    for t in sc.tables:
        Rt = rot_z(np.deg2rad(t.yaw_deg))[:2, :2]
        th = np.array(t.size_m[:2]) / 2
        # Separating axes of two rectangles: table axes and base axes.
        pts_t = np.array(
            [[sx * th[0], sy * th[1]] for sx in (-1, 1) for sy in (-1, 1)]
        ) @ Rt.T + np.array(t.centre_m)
        overlap = True
        for axes, own, other in ((Rt, pts_t, c_world), (R, c_world, pts_t)):
            for k in range(2):
                a = axes[:, k]
                pa, pb = own @ a, other @ a
                if pa.max() < pb.min() or pb.max() < pa.min():
                    overlap = False
        if overlap:
            return False
    return True


def rim_visibility(
    sim: Simulation, rig: ViewRig, T_world_box: np.ndarray, model: ContainerModel
) -> float:
    """Share of points on the rim's top face unoccluded in the clean render (0 if the rim leaves
    the image)."""
    edges = rim_edges(model)
    mid = (edges[:4] + edges[4:]) / 2  # the middle line of the rim's top face
    s = np.linspace(0.0, 1.0, 40)
    p_box = (mid[:, :1, :] + s[None, :, None] * (mid[:, 1:, :] - mid[:, :1, :])).reshape(-1, 3)
    p_cam = transform_points(invert(rig.T_world_cam()), transform_points(T_world_box, p_box))
    if np.any(p_cam[:, 2] <= 0.05):
        return 0.0
    uv = rig.info.project(p_cam)
    if np.any((uv < 2) | (uv > np.array([rig.info.width, rig.info.height]) - 3)):
        return 0.0
    depth = sim.render_clean(ROBOT.scene_camera.name).depth
    ij = np.round(uv).astype(int)
    z = depth[ij[:, 1], ij[:, 0]]
    return float(np.mean(np.abs(z - p_cam[:, 2]) < 0.02))


def _box_in_image(rig: ViewRig, world: World, model_name: str) -> bool:
    """True if any part of a container of ``model_name`` projects into the image."""
    T_cam_world = invert(rig.T_world_cam())
    for c in world.containers:
        if c.model != model_name:
            continue
        m = klt(c.model)
        corners = np.array(
            [
                [sx * m.outer_length / 2, sy * m.outer_width / 2, z]
                for sx in (-1, 1)
                for sy in (-1, 1)
                for z in (0.0, -m.height)
            ]
        )
        p = transform_points(T_cam_world @ c.T_world_box, corners)
        if np.all(p[:, 2] <= 0):
            continue
        p = p[p[:, 2] > 0]
        uv = rig.info.project(p)
        if (
            np.any(uv[:, 0] > -50)
            and np.any(uv[:, 0] < rig.info.width + 50)
            and np.any(uv[:, 1] > -50)
            and np.any(uv[:, 1] < rig.info.height + 50)
        ):
            return True
    return False


def arm_over_rim(
    sim: Simulation,
    rig: ViewRig,
    T_world_box: np.ndarray,
    model: ContainerModel,
    rng: np.random.Generator,
) -> None:
    """Put the picking worker's arm between the camera and a random point of the rim.

    The arm (a capsule along its body's x from the shoulder, ``ARM_LENGTH`` long) crosses the
    line of sight to that point ``ARM_HEIGHT`` above the rim, at a random angle, its hand
    ``ARM_REACH_SHARE`` of the way along.
    """
    edges = rim_edges(model)
    mid = (edges[:4] + edges[4:]) / 2
    k = int(rng.integers(4))
    q_box = mid[k, 0] + rng.uniform(0.2, 0.8) * (mid[k, 1] - mid[k, 0])
    q = transform_points(T_world_box, q_box[None])[0]
    cam = rig.T_world_cam()[:3, 3]
    sight = (cam - q) / np.linalg.norm(cam - q)
    crossing = q + sight * rng.uniform(*ARM_HEIGHT) / max(sight[2], 0.2)
    across = np.cross(sight, [0.0, 0.0, 1.0])
    across /= np.linalg.norm(across)
    a = rng.uniform(-0.6, 0.6)
    direction = np.cos(a) * across + np.sin(a) * np.cross(across, sight)
    direction *= rng.choice([-1.0, 1.0])
    shoulder = crossing - ARM_REACH_SHARE * ARM_LENGTH * direction
    plan = next(p for p in sim.workers.plans if p.reach is not None)
    y = np.cross([0.0, 0.0, 1.0], direction)
    y /= np.linalg.norm(y)
    R = np.stack([direction, y, np.cross(direction, y)], axis=1)
    sim.move_mocap(f"worker_{plan.name}_arm", shoulder, R_to_quat(R))


def _base_facing(
    rig: ViewRig, world: World, target: np.ndarray, rng: np.random.Generator
) -> np.ndarray | None:
    """A random base pose (x, y, yaw) whose PTSS is ``DISTANCE_M`` from ``target`` (3,) on
    table 1's open side, within ``MAX_AZIMUTH_DEG``; None if the footprint does not fit."""
    table = world.scenario.tables[[t.name for t in world.scenario.tables].index("table1")]
    outward = rot_z(np.deg2rad(table.yaw_deg))[:2, :2] @ np.array([0.0, -1.0])
    r = rng.uniform(*DISTANCE_M)
    dz = rig.T_world_cam()[2, 3] - target[2]
    if r**2 <= dz**2:
        return None
    h = np.sqrt(r**2 - dz**2)
    az = np.deg2rad(rng.uniform(-MAX_AZIMUTH_DEG, MAX_AZIMUTH_DEG))
    cam_xy = target[:2] + h * (rot_z(az)[:2, :2] @ outward)
    # The pole stands near the base's rear right corner: turn the base so it extends away.
    away = np.arctan2(cam_xy[1] - target[1], cam_xy[0] - target[0])
    yaw = away - np.arctan2(rig.pan_xy[1], rig.pan_xy[0]) - np.pi + rng.uniform(-0.6, 0.6)
    base = rig.base_for_camera(cam_xy, yaw)
    return base if footprint_clear(base, world) else None


def place_box_view(
    sim: Simulation, rig: ViewRig, world: World, rng: np.random.Generator
) -> tuple[float, float] | None:
    """A random view of the box (distance m, rim visibility) or None after too many tries."""
    truth = world.container(BOX)
    model = klt(truth.model)
    box_c = truth.T_world_box[:3, 3]
    for _ in range(40):
        base = _base_facing(rig, world, box_c, rng)
        if base is None:
            continue
        sim.workers.update(sim.data, float(rng.uniform(0.0, 20.0)))  # walker somewhere
        pixel = np.array([rig.info.cx, rig.info.cy]) + rng.uniform(-1, 1, 2) * PIXEL_OFFSET
        if not rig.aim(base, box_c, pixel):
            continue
        if rng.random() < WORKER_SHARE:
            arm_over_rim(sim, rig, truth.T_world_box, model, rng)
        vis = rim_visibility(sim, rig, truth.T_world_box, model)
        if vis >= MIN_RIM_VISIBLE:
            cam = rig.T_world_cam()[:3, 3]
            return float(np.linalg.norm(cam - box_c)), vis
    return None


def place_free_view(
    sim: Simulation, rig: ViewRig, world: World, model_name: str, rng: np.random.Generator
) -> bool:
    """A random view with no container of ``model_name`` in the image: half of them aimed at the
    clutter KLT on table 1 (a box of another size; anywhere after 30 failed tries), the others
    anywhere in the room."""
    room = np.array(world.scenario.room.size_m) / 2
    at_clutter = rng.random() < 0.5
    for attempt in range(60):
        sim.workers.update(sim.data, float(rng.uniform(0.0, 60.0)))
        if at_clutter and attempt < 30:
            target = world.container(CLUTTER).T_world_box[:3, 3]
            facing = _base_facing(rig, world, target, rng)
            pixel = np.array([rig.info.cx, rig.info.cy]) + rng.uniform(-1, 1, 2) * PIXEL_OFFSET
            if facing is None or not rig.aim(facing, target, pixel):
                continue
        else:
            base = np.array(
                [
                    rng.uniform(-room[0] + 1, room[0] - 1),
                    rng.uniform(-room[1] + 0.8, room[1] - 0.8),
                    rng.uniform(-np.pi, np.pi),
                ]
            )
            if not footprint_clear(base, world):
                continue
            rig.set(base, np.array([rng.uniform(-2.5, 2.5), rng.uniform(0.0, 0.9)]))
        if not _box_in_image(rig, world, model_name):
            return True
    return False


DISTANCE_BINS = (0.7, 1.0, 1.5, 1.8, 2.0)
"""Bin edges (m) of the failure buckets by distance."""
VISIBILITY_BINS = (0.7, 0.8, 0.9, 1.0)
"""Bin edges of the failure buckets by unoccluded rim share (the last bin is exactly 1)."""


def failure_buckets(failed: list[ViewOutcome]) -> dict[str, dict[str, int]]:
    """Counts of failed box views by distance bin, by unoccluded rim share and by kind: a
    missed view by the detector's reason, a detected one as ``inaccurate`` (the top detection
    is the box, outside the error bounds) or ``wrong_place`` (farther than ``NMS_DISTANCE``)."""
    by_dist: dict[str, int] = {}
    by_vis: dict[str, int] = {}
    by_kind: dict[str, int] = {}
    for o in failed:
        k = int(np.clip(np.searchsorted(DISTANCE_BINS, o.distance) - 1, 0, len(DISTANCE_BINS) - 2))
        key = f"{DISTANCE_BINS[k]:.1f}-{DISTANCE_BINS[k + 1]:.1f} m"
        by_dist[key] = by_dist.get(key, 0) + 1
        if o.rim_visible >= 1.0:
            vkey = "1.0"
        else:
            j = int(
                np.clip(np.searchsorted(VISIBILITY_BINS, o.rim_visible, side="right") - 1, 0, 2)
            )
            vkey = f"{VISIBILITY_BINS[j]:.1f}-{VISIBILITY_BINS[j + 1]:.1f}"
        by_vis[vkey] = by_vis.get(vkey, 0) + 1
        if not o.detected:
            kind = o.reason
        elif o.position_error > NMS_DISTANCE:
            kind = "wrong_place"
        else:
            kind = "inaccurate"
        by_kind[kind] = by_kind.get(kind, 0) + 1
    return {
        "distance": dict(sorted(by_dist.items())),
        "rim_visible": dict(sorted(by_vis.items())),
        "kind": dict(sorted(by_kind.items())),
    }


def run(n: int | None, seed: int, console: Console) -> SuiteResult:
    """``n`` box views (default 500: 2.5–6.5 min on one core here) and ``n`` × ``BOX_FREE_SHARE``
    box-free views, all drawn from seed ``seed``."""
    n = n or 500
    n_free = round(n * BOX_FREE_SHARE)
    cv2.setNumThreads(1)
    rng = make_rng(seed)
    params = DetectorParams()
    base_sc = load_scenario("showcase")
    outcomes: list[ViewOutcome] = []
    t_start = time.perf_counter()
    render_s: list[float] = []
    build_s: list[float] = []
    k = 0
    warm = False
    while sum(o.has_box for o in outcomes) < n or sum(not o.has_box for o in outcomes) < n_free:
        sc = scenario_for(base_sc, rng)
        world = build_world(sc, seed * 1000 + k)
        build_s.append(world.build_seconds)
        k += 1
        sim = Simulation(world, seed=seed * 1000 + k)
        rig = ViewRig(sim)
        truth = world.container(BOX)
        model = klt(truth.model)
        per_world = VIEWS_PER_WORLD
        plan = [True] * per_world + [False] * round(per_world * BOX_FREE_SHARE)
        for has_box in plan:
            if has_box and sum(o.has_box for o in outcomes) >= n:
                continue
            if not has_box and sum(not o.has_box for o in outcomes) >= n_free:
                continue
            if has_box:
                placed = place_box_view(sim, rig, world, rng)
                if placed is None:
                    continue
                dist, vis = placed
            else:
                if not place_free_view(sim, rig, world, model.name, rng):
                    continue
                dist, vis = float("nan"), float("nan")
            t0 = time.perf_counter()
            frame = sim.rgbd(ROBOT.scene_camera.name)
            render_s.append(time.perf_counter() - t0)
            det_rng = np.random.default_rng(rng.integers(2**63))
            if not warm:
                detect_containers(frame, [model], params, det_rng)
                warm = True
            c0 = time.thread_time()
            res = detect_containers(frame, [model], params, det_rng)
            cpu = time.thread_time() - c0
            dp, dr = float("nan"), float("nan")
            if res.ok and has_box:
                dp, dr = pose_error(res.detections[0].T_world_box, truth.T_world_box)
            far = [
                np.linalg.norm(d.T_world_box[:3, 3] - truth.T_world_box[:3, 3]) > NMS_DISTANCE
                for d in res.detections
            ]
            reason = res.no_detection.reason.value if res.no_detection is not None else ""
            outcomes.append(
                ViewOutcome(has_box, res.ok, int(sum(far)), dp, dr, cpu, dist, vis, reason)
            )
        sim.close()
        done = len(outcomes)
        console.print(f"containers: world {k}, {done}/{n + n_free} views")
    box = [o for o in outcomes if o.has_box]
    free = [o for o in outcomes if not o.has_box]
    detected = [o for o in box if o.detected]
    ok = [
        o
        for o in detected
        if o.position_error <= MAX_POSITION_ERROR and o.rotation_error_deg <= MAX_ROTATION_ERROR_DEG
    ]
    pe = summary([o.position_error * 1e3 for o in detected])
    re = summary([o.rotation_error_deg for o in detected])
    tm = summary([o.time_s * 1e3 for o in outcomes])
    metrics: dict[str, float | int] = {
        "success_rate": len(ok) / len(box),
        "detection_rate": len(detected) / len(box),
        "position_error_mm_median": pe["median"],
        "position_error_mm_p95": pe["p95"],
        "rotation_error_deg_median": re["median"],
        "rotation_error_deg_p95": re["p95"],
        "false_positive_rate": sum(o.detected for o in free) / max(len(free), 1),
        "wrong_detections_in_box_views": sum(o.n_wrong for o in box),
        "time_ms_median": tm["median"],
        "time_ms_p95": tm["p95"],
        "n_box_views": len(box),
        "n_box_free_views": len(free),
    }
    dist_s = summary([o.distance for o in box])
    shares = np.array([o.rim_visible for o in box])
    vis_s = {
        "min": float(shares.min()),
        "p5": float(np.percentile(shares, 5)),
        "median": float(np.median(shares)),
        "share_below_1": float(np.mean(shares < 1.0)),
    }
    details: dict[str, object] = {
        "scenario": "showcase + ES1 box yaw ±30° + a clutter RL-KLT 4147 with 3 ES1 on table 1",
        "model": BOX,
        "success": f"position ≤ {MAX_POSITION_ERROR * 1e3:.0f} mm and rotation ≤ "
        f"{MAX_ROTATION_ERROR_DEG:.0f}° (modulo the 180° rim symmetry)",
        "errors_over": "views with a detection",
        "distance_m": dist_s,
        "rim_visible_share": vis_s,
        "worker_share": WORKER_SHARE,
        "time": "thread CPU time of detect_containers, cv2.setNumThreads(1), after warm-up",
        "render_ms": summary([t * 1e3 for t in render_s]),
        "world_build_s": summary(build_s),
        "worlds": k,
        "wall_s": time.perf_counter() - t_start,
        "failure_buckets": failure_buckets([o for o in box if o not in ok]),
        "failures": [
            {
                "distance_m": o.distance,
                "rim_visible": o.rim_visible,
                "detected": o.detected,
                "position_error_mm": o.position_error * 1e3,
                "rotation_error_deg": o.rotation_error_deg,
                "reason": o.reason,
            }
            for o in box
            if o not in ok
        ][:50],
    }
    return SuiteResult("containers", n, seed, metrics, details)
