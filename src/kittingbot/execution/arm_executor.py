"""Runs one arm motion on a RobotInterface with execution monitoring and speed and separation
monitoring at the PTSS rate (sim time), charging compute time to the robot clock.

Each cycle: the depth frames of the monitoring cameras (the PTSS; optionally the wrist camera)
are back-projected to world, the robot's own points removed, points explained by the known scene
(the field's state when the motion started) dropped; the rest of the PTSS's is clustered (people
→ speed scale), and the supported clusters of every camera are obstacles, added to a copy of the
scene field that the monitor checks the rest of the path against. The field is rebuilt from the
known scene every frame, with the obstacle points of earlier frames kept only while no camera
sees through them (:class:`ObstacleMemory`): a person walking by leaves no trail, but a box that
the arm moves in front of stays in the field while it is hidden. Space that no camera has seen
is taken as the known scene has it (see :class:`ObstacleMemory`). The laser scans go to
separation monitoring only; with the static map at laser height (``laser_map``: the navigation
map of walls and table legs) their points that neither the known scene nor the map explains are
people even when they stand still (see :mod:`kittingbot.planning.safety`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from kittingbot.config.robot import load_robot
from kittingbot.core.records import CameraInfo, JointTrajectory
from kittingbot.core.transforms import invert, transform_points
from kittingbot.execution.interface import RobotInterface
from kittingbot.navigation.localization import LikelihoodField
from kittingbot.perception.depth_filters import drop_flying_pixels
from kittingbot.planning.collision import remove_robot_points
from kittingbot.planning.distance_field import DistanceField
from kittingbot.planning.monitor import Action, ExecutionMonitor, MonitorConfig, command, tail
from kittingbot.planning.records import HeldPart
from kittingbot.planning.robot_model import RobotModel
from kittingbot.planning.safety import (
    PersonTracker,
    SeparationReport,
    SSMParams,
    cluster_points,
    is_body,
    protective_distance,
)

F64 = NDArray[np.float64]

_ROBOT = load_robot()
CAMERA = _ROBOT.scene_camera.name
PIXEL_STRIDE = 4
"""Every 4th pixel in each direction is used (19 200 points of a 640 × 480 frame)."""
EXPLAINED_M = 0.06
"""m: a point this close to the known scene's surfaces is explained by it."""
ROBOT_PADDING_M = 0.09
"""m: points this close to the robot's own collision shapes are the robot (more than a 4 cm
field's conservative offset plus quantization, ≈ 7 cm, so its own surface never shows)."""
DEPTH_MAX_M = _ROBOT.scene_camera.depth_max_m
"""m: the PTSS's usable depth range (its spec's ``depth_max``)."""
_WRIST = _ROBOT.wrist_camera
CAMERA_DEPTH_MAX_M = {CAMERA: DEPTH_MAX_M, _WRIST.name: _WRIST.depth_max_m}
"""m: the usable depth range of each monitoring camera (the wrist D405's ideal range: 0.5 m)."""
CAMERA_PIXEL_STRIDE = {CAMERA: PIXEL_STRIDE, _WRIST.name: 8}
"""Pixel stride of each monitoring camera: the wrist camera's every 8th (4 800 points; 1 cm
apart at 0.5 m, four per field voxel, at a quarter of the cost of robot-point removal)."""
EDGE_JUMP = 0.05
"""relative depth jump to a neighbour that marks a flying pixel."""
SEEN_THROUGH_M = 0.05
"""m: a remembered obstacle point is seen through when a camera measures more than its depth
plus this at its pixel (sensor noise and the 4 cm voxel a remembered point stands for)."""
OBSTACLE_MIN_POINTS = 30
"""depth points a cluster needs to enter the field as an obstacle (fewer are sensor artefacts)."""
SSM_RANGE_M = 4.0
"""m: laser points farther from the base than this are ignored by separation monitoring."""
MAP_EXPLAINED_M = 0.12
"""m: a laser point this close to an occupied cell of the static map is the map (laser noise and
the base pose estimate's error; as the navigation's moving-obstacle tracker)."""
LIMIT_BULGE_RAD = 0.01
"""rad: how far beyond a position limit a command's knot may be clipped back to it (see
:func:`follow_within_limits`); a larger excess is a fault the controller refuses."""


@dataclass(frozen=True)
class ExecutionEvent:
    """A monitor decision other than continue, at sim time ``t`` s."""

    t: float
    action: str
    reason: str
    replan_s: float
    scale: float


@dataclass(frozen=True)
class ExecutionResult:
    """Outcome of :func:`execute_arm_motion`: ``success`` (goal reached), ``reason`` if not,
    ``events`` the decisions, ``replan_s`` planning times (s, CPU) of the plans switched to
    (while moving, ``switches_moving`` of them, or from rest after a stop),
    ``first_detection_t`` the first cycle that found the path blocked (sim s, NaN if none),
    ``stops`` how many times the arm was stopped, ``duration_s`` sim time of the motion,
    ``min_separation_m`` the smallest sensed separation to a person (m, inf: none seen)."""

    success: bool
    reason: str
    events: tuple[ExecutionEvent, ...]
    replan_s: tuple[float, ...]
    first_detection_t: float
    stops: int
    duration_s: float
    min_separation_m: float = float("inf")
    switches_moving: int = 0


@dataclass(frozen=True)
class DepthView:
    """A camera's depth frame as the monitor uses it: ``depth`` (h, w) m along the optical axis
    of every ``stride``-th pixel, flying pixels NaN (no range limit applied); ``info`` the
    intrinsics of that subsampled image; ``T_world_cam`` (4, 4) the optical frame's pose;
    ``points_world`` (m, 3) its returns within ``depth_max_m`` in world."""

    depth: NDArray[np.float32]
    info: CameraInfo
    T_world_cam: F64
    points_world: F64
    depth_max_m: float


def depth_view(
    robot: RobotInterface,
    camera: str = CAMERA,
    depth_max_m: float = DEPTH_MAX_M,
    stride: int = PIXEL_STRIDE,
) -> DepthView:
    """The camera's latest depth frame: edge-filtered, every ``stride``-th pixel in each
    direction, its returns within ``depth_max_m`` as world points."""
    frame = robot.rgbd(camera)
    depth = drop_flying_pixels(frame.depth[::stride, ::stride], EDGE_JUMP)
    depth = np.asarray(depth, dtype=np.float32)
    info = replace(
        frame.info,
        width=depth.shape[1],
        height=depth.shape[0],
        fx=frame.info.fx / stride,
        fy=frame.info.fy / stride,
        cx=frame.info.cx / stride,
        cy=frame.info.cy / stride,
    )
    p_cam = info.backproject(np.where(depth <= depth_max_m, depth, np.nan)).reshape(-1, 3)
    p_cam = p_cam[np.isfinite(p_cam[:, 2])]
    return DepthView(depth, info, frame.T_world_cam, transform_points(frame.T_world_cam, p_cam),
                     depth_max_m)  # fmt: skip


def depth_points(robot: RobotInterface, camera: str = CAMERA) -> F64:
    """World points (m, 3) of the camera's latest depth frame: edge-filtered, every
    ``PIXEL_STRIDE``-th pixel, within ``DEPTH_MAX_M``."""
    return depth_view(robot, camera).points_world


def seen_through(
    view: DepthView, points_world: F64, tolerance_m: float = SEEN_THROUGH_M
) -> NDArray[np.bool_]:
    """Which world points (m, 3) the view shows to be empty: in its image, within its range, and
    its depth at their pixel is beyond theirs plus ``tolerance_m`` (a point seen again at its
    depth, hidden behind something nearer — the arm —, outside the view or at a pixel without a
    return is not)."""
    p = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
    out = np.zeros(p.shape[0], bool)
    if p.shape[0] == 0:
        return out
    p_cam = transform_points(invert(view.T_world_cam), p)
    z = p_cam[:, 2]
    front = (z > 1e-3) & (z <= view.depth_max_m)
    uv = view.info.project(np.where(front[:, None], p_cam, 1.0))
    u, v = np.rint(uv[:, 0]).astype(np.int64), np.rint(uv[:, 1]).astype(np.int64)
    h, w = view.depth.shape
    ok = front & (u >= 0) & (v >= 0) & (u < w) & (v < h)
    d = view.depth[v[ok], u[ok]]
    out[ok] = np.isfinite(d) & (d > z[ok] + tolerance_m)
    return out


class ObstacleMemory:
    """The obstacle points of one motion (m, 3, world): each frame's new points are added, and
    points of earlier frames are dropped once a camera sees through them
    (:func:`seen_through`): a person who walked on is forgotten at once, an obstacle the arm now
    hides from every camera is kept. Points are kept one per voxel of the grid (``origin`` (3,)
    m, ``voxel_m``) of the field they go into, so they occupy the same voxels as all of them.

    Space that no camera sees (hidden by the arm, behind objects, outside the views) is not made
    an obstacle: the monitor keeps the known scene's view of it, as the planner did. The arm
    hides part of its own path from the PTSS on most motions (measured on three dev episodes of
    the replanning suite: 0 %, 0 % and 85 % of the monitor cycles saw the whole TCP path of the
    next second), so stopping or crawling for unseen space would stall most motions; instead
    obstacles must be seen before they are hidden (kept here) or be seen by the wrist camera,
    which looks where the tool is going."""

    def __init__(self, origin: F64, voxel_m: float) -> None:
        self.origin = np.asarray(origin, dtype=np.float64)
        self.voxel_m = voxel_m
        self.points = np.zeros((0, 3))

    def update(self, views: list[DepthView], new_points_world: F64) -> F64:
        """Forget the points a view sees through, add ``new_points_world`` (m, 3); all points
        kept (m, 3)."""
        keep = np.ones(self.points.shape[0], bool)
        for view in views:
            keep &= ~seen_through(view, self.points)
        p = np.concatenate(
            [self.points[keep], np.asarray(new_points_world, np.float64).reshape(-1, 3)]
        )
        if p.shape[0]:
            _, first = np.unique(
                np.floor((p - self.origin) / self.voxel_m).astype(np.int64),
                axis=0,
                return_index=True,
            )
            p = p[np.sort(first)]
        self.points = p
        return p


def laser_points(robot: RobotInterface, T_world_base: F64) -> F64:
    """World points (m, 3) of every laser scan (at the scanners' height)."""
    pts = []
    for scan in robot.laser_scans():
        xy = scan.points_base()
        p = np.c_[xy, np.full(xy.shape[0], scan.T_base_laser[2, 3])]
        pts.append(transform_points(T_world_base, p))
    return np.concatenate(pts) if pts else np.zeros((0, 3))


def unmapped(points_world: F64, laser_map: LikelihoodField) -> F64:
    """The points (m, 3) farther than ``MAP_EXPLAINED_M`` (horizontally) from the static map's
    occupied cells (points outside the map count as unmapped)."""
    f = laser_map
    ij = np.floor((points_world[:, :2] - np.asarray(f.origin_xy)) / f.resolution).astype(np.int64)
    h, w = f.distance.shape
    ok = (ij[:, 0] >= 0) & (ij[:, 1] >= 0) & (ij[:, 0] < w) & (ij[:, 1] < h)
    d = np.full(points_world.shape[0], np.inf)
    d[ok] = f.distance[ij[ok, 1], ij[ok, 0]]
    return points_world[d > MAP_EXPLAINED_M]


def unexplained(points_world: F64, scene_field: DistanceField) -> F64:
    """The points (m, 3) farther than ``EXPLAINED_M`` from the known scene's surfaces (points
    outside the field count as unexplained)."""
    if points_world.shape[0] == 0:
        return points_world
    d, _ = scene_field.query(points_world)
    return points_world[d > EXPLAINED_M]


def known_scene(points_world: F64, lo: F64, hi: F64, resolution: float) -> DistanceField:
    """The known scene a motion starts from: a field over the world box [``lo``, ``hi``] (3,) m
    of the sensed points (m, 3; robot points already removed) in supported clusters — isolated
    outliers and people standing in view left out — plus the floor (z = 0), which is seen only
    where nothing hides it."""
    field = DistanceField.around(lo, hi, resolution)
    prm = SSMParams(min_points=5)
    objects = [c.points for c in cluster_points(points_world, prm) if not is_body(c, prm)]
    if objects:
        field.add_points(np.concatenate(objects))
    step = resolution / 2
    X, Y = np.meshgrid(np.arange(lo[0], hi[0], step), np.arange(lo[1], hi[1], step))
    field.add_points(np.c_[X.ravel(), Y.ravel(), np.full(X.size, 0.001)])
    return field


def follow_within_limits(robot: RobotInterface, model: RobotModel, traj: JointTrajectory) -> None:
    """Command ``traj`` with its knots clipped to the position limits where they exceed them by at
    most ``LIMIT_BULGE_RAD``. A trajectory's cubic Hermite interpolation bulges past its knots
    where a joint turns back; where it turns back at a limit, a knot resampled between checked
    knots (a speed change, a switch, a tail) lies up to about a mrad beyond it, and the
    controller refuses the whole motion ("leaves the joint ranges")."""
    q, lo, hi = traj.positions, model.lower, model.upper
    bulge = ((q < lo) & (q >= lo - LIMIT_BULGE_RAD)) | ((q > hi) & (q <= hi + LIMIT_BULGE_RAD))
    if np.any(bulge):
        traj = replace(traj, positions=np.where(bulge, model.clip(q), q))
    robot.follow_arm_trajectory(traj)


def execute_arm_motion(
    robot: RobotInterface,
    model: RobotModel,
    trajectory: JointTrajectory,
    scene_field: DistanceField,
    T_world_base: F64,
    rng: np.random.Generator,
    *,
    config: MonitorConfig | None = None,
    ssm: SSMParams | None = None,
    max_duration_s: float = 60.0,
    on_cycle: Callable[[float], None] | None = None,
    tracker: PersonTracker | None = None,
    laser_map: LikelihoodField | None = None,
    held: HeldPart | None = None,
    cameras: tuple[str, ...] = (CAMERA,),
) -> ExecutionResult:
    """Execute ``trajectory`` (starting at the arm's current configuration) with monitoring.

    ``scene_field`` holds the known scene (not modified); ``T_world_base`` the base pose
    estimate. Compute time of perception and monitoring (on ``config.clock``: by default the CPU
    time of this process) is charged with ``robot.wait``; rendering the camera frame is the
    sensor's, not charged.
    ``tracker`` (optional) a person tracker kept across motions (its parameters replace
    ``ssm``); a fresh one first observes ``SSMParams.warmup_s`` with the arm at rest (people
    must be classified before the arm may start), then the arm starts at the speed scale
    allowed. ``on_cycle`` (optional, called with the sim time after every cycle: benchmarks
    record ground truth there). ``laser_map`` (optional) the static map at laser height in the
    world frame (walls, table legs: the navigation's localization map): laser points it does
    not explain are people even standing still; without it only moving or tall clusters are.
    ``held`` (optional) the part in the gripper: the camera points on it are the robot's, and
    the monitor checks and replans with it (spheres, constraint, payload). A motion not
    finished after ``max_duration_s`` s of robot time fails. ``cameras`` the depth cameras
    whose frames go into the field every cycle (the PTSS, which also feeds separation
    monitoring, and optionally ``"wrist_rgbd"``, within its ``CAMERA_DEPTH_MAX_M``).
    """
    cfg = config if config is not None else MonitorConfig()
    live = DistanceField(
        scene_field.origin, scene_field.shape, scene_field.resolution, scene_field.max_distance
    )
    live.occupied[:] = scene_field.occupied
    live.dist[:] = scene_field.dist
    if tracker is None:
        tracker = PersonTracker(model, ssm)
    obstacle_params = replace(tracker.params, min_points=OBSTACLE_MIN_POINTS)
    if CAMERA not in cameras or not set(cameras) <= set(CAMERA_DEPTH_MAX_M):
        raise ValueError(
            f"cameras {cameras}: the PTSS ('{CAMERA}') and others of {tuple(CAMERA_DEPTH_MAX_M)}"
        )
    memory = ObstacleMemory(scene_field.origin, scene_field.resolution)
    held_spheres = None if held is None else held.spheres_tip

    def sense(t: float) -> tuple[SeparationReport, float]:
        """Perceive at sim time ``t``: track people, rebuild the live field; the report and
        the compute time (s, on ``config.clock``; rendering the frames is the sensors', not
        counted)."""
        views = [
            depth_view(robot, c, CAMERA_DEPTH_MAX_M[c], CAMERA_PIXEL_STRIDE[c]) for c in cameras
        ]
        w0 = cfg.clock()
        q = robot.arm_state().position
        found, cam = [], np.zeros((0, 3))
        for c, view in zip(cameras, views, strict=True):
            p = remove_robot_points(
                model, q, T_world_base, view.points_world, ROBOT_PADDING_M, held_spheres
            )
            p = unexplained(p, scene_field)
            if c == CAMERA:
                cam = p
            # only supported clusters: isolated outliers are no obstacles
            found += [cl.points for cl in cluster_points(p, obstacle_params)]
        las = unexplained(laser_points(robot, T_world_base), scene_field)
        near = las[np.linalg.norm(las[:, :2] - T_world_base[:2, 3], axis=1) < SSM_RANGE_M]
        if laser_map is None:
            rep = tracker.update(np.concatenate([cam, near]), t, q, T_world_base)
        else:
            rep = tracker.update(cam, t, q, T_world_base, unmapped(near, laser_map))
        obstacles = memory.update(views, np.concatenate(found) if found else np.zeros((0, 3)))
        live.occupied[:] = scene_field.occupied
        live.dist[:] = scene_field.dist
        if obstacles.shape[0]:
            live.add_points(obstacles)
        return rep, cfg.clock() - w0

    period = 1.0 / cfg.rate_hz
    # separation monitoring first: a person must be classified before the arm may start
    rep = SeparationReport(float("inf"), 0.0, 1.0, protective_distance(tracker.params), 0, 0)
    for _ in range(int(np.ceil(tracker.params.warmup_s * cfg.rate_hz)) + 1):
        if tracker.warmed_up(robot.now()):
            break
        rep, compute_s = sense(robot.now())
        robot.wait(max(period, compute_s))
    t_start = robot.now()
    mon = ExecutionMonitor(
        model, trajectory, t_start, rng, T_world_root=T_world_base, field=live, config=cfg,
        start_scale=rep.scale, held=held,
    )  # fmt: skip
    follow_within_limits(robot, model, command(trajectory, mon.progress, t_start))
    events: list[ExecutionEvent] = []
    replans: list[float] = []
    first_det = float("nan")
    stops = switches = 0
    min_sep = rep.separation_m
    while True:
        t_cycle = robot.now()
        if t_cycle - t_start > max_duration_s:
            return ExecutionResult(
                False, f"the motion did not finish within {max_duration_s:.0f} s",
                tuple(events), tuple(replans), first_det, stops, t_cycle - t_start, min_sep,
                switches,
            )  # fmt: skip
        rep, perception_s = sense(t_cycle)
        min_sep = min(min_sep, rep.separation_m)
        st = mon.step(t_cycle + perception_s, rep.scale)
        robot.wait(perception_s + st.compute_s)
        if st.action is not Action.CONTINUE:
            events.append(
                ExecutionEvent(t_cycle, st.action.value, st.reason, st.replan_s, st.scale)
            )
        if st.path_blocked and np.isnan(first_det):
            first_det = t_cycle
        if st.action is Action.STOP:
            stops += 1
        if st.replan_ok:
            replans.append(st.replan_s)
            switches += st.action is Action.REPLAN
        if st.trajectory is not None:
            lag = st.start_time - robot.now()
            if lag > 0:
                robot.wait(lag)
            cmd = tail(st.trajectory, max(robot.now() - st.start_time, 0))
            follow_within_limits(robot, model, cmd)
        if on_cycle is not None:
            on_cycle(robot.now())
        if st.action is Action.DONE or st.action is Action.FAIL:
            ok = st.action is Action.DONE
            return ExecutionResult(
                ok, st.reason, tuple(events), tuple(replans), first_det, stops,
                robot.now() - t_start, min_sep, switches,
            )  # fmt: skip
        rest = t_cycle + period - robot.now()
        if rest > 0:
            robot.wait(rest)


def look_at(robot: RobotInterface, p_world: F64, T_world_base: F64, settle_s: float = 1.0) -> None:
    """Point the PTSS at a world point (3,) m (pan about the base's z, positive towards +y;
    tilt positive downwards), from the camera position of its latest frame, and let the
    pan-tilt unit get there (``settle_s`` s of robot time)."""
    eye = robot.rgbd(CAMERA).T_world_cam[:3, 3]
    d = T_world_base[:3, :3].T @ (np.asarray(p_world, dtype=np.float64) - eye)
    robot.point_ptu(float(np.arctan2(d[1], d[0])), float(np.arctan2(-d[2], np.hypot(d[0], d[1]))))
    robot.wait(settle_s)
