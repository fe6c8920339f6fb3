"""Local planner on a kinematic box robot: reaches goals, never touches, yields and goes around."""

from __future__ import annotations

import numpy as np

from kittingbot.config.robot import load_robot
from kittingbot.core.transforms import se2_compose, wrap_angle
from kittingbot.navigation.costmap import build_costmap, with_obstacle_points
from kittingbot.navigation.docking import segments_from_boxes
from kittingbot.navigation.global_planner import plan
from kittingbot.navigation.local_planner import (
    LocalPlanner,
    footprint_clearance,
    free_distance,
    stopping_speed,
)
from kittingbot.navigation.localization import scan_points_base
from kittingbot.navigation.records import CommandMode, Footprint, MotionLimits, Path2D
from kittingbot.navigation.synthetic import (
    corner_laser_mounts,
    grid_from_boxes,
    room_boxes,
    synth_scan,
)

ROBOT = load_robot()
MOUNTS = corner_laser_mounts(Footprint.of(ROBOT.base))
FP = Footprint.of(ROBOT.base)
LIM = MotionLimits.of(ROBOT.base)


def test_free_distance_and_stopping_speed_against_hand_values() -> None:
    box = (0.5, 0.3)
    pts = np.array([[1.5, 0.0], [0.0, 2.0], [0.4, 0.31]])
    assert free_distance(pts, np.array([1.0, 0.0]), box) == 1.0
    assert np.isclose(free_distance(pts, np.array([0.0, 1.0]), box), 0.01)
    assert free_distance(pts[:2], np.array([0.0, 1.0]), box) == 1.7
    assert free_distance(pts, np.array([-1.0, 0.0]), box) == np.inf
    d = np.array([1.0, 1.0]) / np.sqrt(2)
    assert free_distance(pts[1:2], d, box) == np.inf  # (0, 2) passes beside the corner
    assert np.isclose(free_distance(np.array([[1.9, 1.9]]), d, box), 1.6 * np.sqrt(2))
    assert free_distance(np.array([[0.2, 0.1]]), np.array([1.0, 0.0]), box) == 0.0
    assert free_distance(np.array([[0.2, 0.1]]), np.array([-1.0, 0.0]), box) == np.inf
    assert np.isclose(footprint_clearance(pts, box), 0.01)
    v = stopping_speed(1.0, 0.5, 0.1)
    assert np.isclose(v * 0.1 + v**2 / (2 * 0.5), 1.0)
    assert stopping_speed(0.0, 0.5, 0.1) == 0.0


def _world(extra: list[tuple[float, float, float, float]] | None = None):
    c, s, y = room_boxes(10.0, 5.0)
    for cx, cy, sx, sy in extra or []:
        c = np.vstack([c, [[cx, cy]]])
        s = np.vstack([s, [[sx, sy]]])
        y = np.concatenate([y, [0.0]])
    return c, s, y


def _drive(lp: LocalPlanner, pose: np.ndarray, scan, t_max: float, dt: float):
    """The planner on a kinematic robot from ``pose``; ``scan(t, pose)`` gives the obstacle
    points (base frame). Returns the trace of (t, pose, command) and every pose visited."""
    pose, twist, t, trace, poses = pose.astype(float).copy(), np.zeros(3), 0.0, [], [pose]
    while t < t_max:
        cmd = lp.step(pose, twist, scan(t, pose), t, dt)
        trace.append((t, pose.copy(), cmd))
        if cmd.mode is CommandMode.ARRIVED:
            break
        twist = cmd.twist_base
        pose = se2_compose(pose, twist * dt)
        poses.append(pose)
        t += dt
    return trace, poses


def _simulate(path: Path2D, boxes_at, t_max: float, rng: np.random.Generator, dt: float = 0.1):
    """Run the planner along ``path`` with laser scans of ``boxes_at(t)`` (the world boxes at
    time t). Returns the trace of (t, pose, command) and the smallest true clearance to any box
    (dense samples of every box edge in the robot frame, at every pose visited)."""
    lp = LocalPlanner(FP, LIM)
    lp.set_path(path)
    segs = []

    def scan(t: float, pose: np.ndarray) -> np.ndarray:
        segs.append(segments_from_boxes(*boxes_at(t)))
        return scan_points_base(
            [synth_scan(segs[-1], pose, T, rng, noise_std=0.005, n_beams=181) for T in MOUNTS]
        )

    trace, poses = _drive(lp, path.poses[0], scan, t_max, dt)
    e = np.linspace(0, 1, 60)[:, None]
    min_clear = np.inf
    for seg, pose in zip(segs, poses[1:], strict=False):  # the world of a step, the pose after it
        q = (seg[:, None, 0, :] + e[None] * (seg[:, None, 1, :] - seg[:, None, 0, :])).reshape(
            -1, 2
        )
        cs, sn = np.cos(pose[2]), np.sin(pose[2])
        qb = (q - pose[:2]) @ np.array([[cs, -sn], [sn, cs]])
        min_clear = min(min_clear, footprint_clearance(qb, (0.5 * FP.length, 0.5 * FP.width)))
    return trace, min_clear


def _path(start, goal, boxes) -> Path2D:
    c, s, y = boxes
    cm = build_costmap(grid_from_boxes(c, s, y, (10.4, 5.4), 0.025, (-5.2, -2.7)), FP)
    r = plan(cm, np.asarray(start, float), np.asarray(goal, float))
    assert r.ok and r.path is not None, r.reason
    return r.path


def test_reaches_the_goal_at_the_speed_limits() -> None:
    rng = np.random.default_rng(0)
    world = _world([(0.0, -1.0, 1.5, 1.2)])
    path = _path([-3.5, -1.0, 0.0], [3.5, -0.5, 0.5], world)
    trace, clear = _simulate(path, lambda t: world, 40.0, rng)
    t_end, pose, cmd = trace[-1]
    assert cmd.mode is CommandMode.ARRIVED
    assert np.hypot(*(pose[:2] - path.poses[-1, :2])) < 0.01
    assert abs(wrap_angle(pose[2] - path.poses[-1, 2])) < np.deg2rad(0.5)
    assert clear > 0.02
    speeds = np.array([np.hypot(*c.twist_base[:2]) for _, _, c in trace])
    assert speeds.max() <= LIM.v_max + 1e-9
    acc = np.abs(np.diff(speeds)) / 0.1
    assert acc.max() <= LIM.a_max + 1e-6
    t_opt = path.length / LIM.v_max + LIM.v_max / LIM.a_max  # trapezoid at the limits
    print(
        f"\npath {path.length:.2f} m in {t_end:.2f} s, ratio to the trapezoid {t_end / t_opt:.2f}"
    )
    assert t_end / t_opt < 1.3


def test_stops_before_an_obstacle_that_appears_and_never_touches_it() -> None:
    rng = np.random.default_rng(1)
    world = _world()
    path = _path([-3.0, 0.0, 0.0], [3.0, 0.0, 0.0], world)

    def boxes(t: float):
        if t < 2.0:
            return world
        return _world([(0.2, 0.0, 0.4, 2.0)])  # a cart crosses ≈ 1.3 m ahead, too wide to pass

    trace, clear = _simulate(path, boxes, 10.0, rng)
    modes = [c.mode for _, _, c in trace]
    assert clear > 0.03, clear
    assert modes[-1] is CommandMode.BLOCKED  # yielded, then asked for a new plan
    assert CommandMode.YIELD in modes
    assert np.hypot(*trace[-1][2].twist_base[:2]) < 1e-6


def test_resumes_when_the_way_clears_and_goes_around_a_small_object() -> None:
    rng = np.random.default_rng(2)
    world = _world()
    path = _path([-3.0, 0.0, 0.0], [3.0, 0.0, 0.0], world)

    def passing(t: float):  # a cart blocks the way for 3 s, then moves on
        return _world([(0.2, 0.0, 0.4, 2.0)]) if 2.0 <= t < 5.0 else world

    trace, clear = _simulate(path, passing, 25.0, rng)
    assert trace[-1][2].mode is CommandMode.ARRIVED and clear > 0.03
    assert CommandMode.YIELD in [c.mode for _, _, c in trace]

    for y in (0.05, 0.2):  # an unmapped box on the path: the base steps around it
        box = _world([(0.0, y, 0.3, 0.3)])
        trace, clear = _simulate(path, lambda t, box=box: box, 30.0, rng)
        modes = [c.mode for _, _, c in trace]
        assert CommandMode.AVOID in modes
        assert trace[-1][2].mode is CommandMode.ARRIVED, modes[-1]
        assert clear > 0.03


def test_blocked_base_replans_around_a_wall_of_boxes() -> None:
    rng = np.random.default_rng(3)
    world = _world()
    c, s, y = world
    cm = build_costmap(grid_from_boxes(c, s, y, (10.4, 5.4), 0.025, (-5.2, -2.7)), FP)
    start, goal = np.array([-3.0, 0.0, 0.0]), np.array([3.0, 0.0, 0.0])
    path = plan(cm, start, goal).path
    assert path is not None
    blocked = _world([(0.0, 0.0, 0.4, 2.4)])  # too wide to step around locally
    trace, clear = _simulate(path, lambda t: blocked, 12.0, rng)
    _, pose, cmd = trace[-1]
    assert cmd.mode is CommandMode.BLOCKED and clear > 0.03
    # what the mission does on BLOCKED: mark the scan points in the costmap and plan again
    cb, sb, yb = blocked
    seg = segments_from_boxes(cb, sb, yb)
    pts_b = scan_points_base([synth_scan(seg, pose, T, rng) for T in MOUNTS])
    cs_, sn_ = np.cos(pose[2]), np.sin(pose[2])
    pts_w = pts_b @ np.array([[cs_, sn_], [-sn_, cs_]]) + pose[:2]
    r = plan(with_obstacle_points(cm, pts_w), pose, goal)
    assert r.ok and r.path is not None, r.reason
    assert np.abs(r.path.poses[:, 1]).max() > 1.2  # around the end of the boxes
    trace, clear = _simulate(r.path, lambda t: blocked, 40.0, rng)
    assert trace[-1][2].mode is CommandMode.ARRIVED and clear > 0.03


def test_does_not_turn_a_corner_into_a_wall_beside_it() -> None:
    lp = LocalPlanner(FP, LIM)
    lp.set_path(Path2D(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, np.pi / 2]])))  # turn in place
    hy = FP.half_extents[1]
    wall = np.column_stack([np.linspace(-1.5, 1.5, 300), np.full(300, hy + 0.03)])
    cmd = lp.step(np.zeros(3), np.zeros(3), wall, 0.0, 0.1)
    assert cmd.twist_base[2] == 0.0 and cmd.mode is CommandMode.YIELD
    far = wall + np.array([0.0, 1.0])  # with room to turn it turns
    cmd = lp.step(np.zeros(3), np.zeros(3), far, 0.1, 0.1)
    assert cmd.twist_base[2] > 0.0


def _run_free(lp: LocalPlanner, start: np.ndarray, t_max: float, dt: float = 0.08):
    """The planner on a kinematic robot in an empty room; the trace of (t, pose, command)."""
    far = np.array([[9.0, 9.0]])  # no obstacle within reach
    return _drive(lp, start, lambda t, pose: far, t_max, dt)[0]


def test_a_long_turn_starts_at_once_and_the_drive_waits_for_it() -> None:
    # 1.5 m with a half turn: the turn (π / w_max ≈ 3.9 s) is the longer part
    path = Path2D(np.array([[0.0, 0.0, 0.0], [1.5, 0.0, np.pi - 0.01]])).resampled(0.05)
    lp = LocalPlanner(FP, LIM)
    lp.set_path(path)
    trace = _run_free(lp, path.poses[0], 20.0)
    t_end, _, cmd = trace[-1]
    assert cmd.mode is CommandMode.ARRIVED
    w = np.array([c.twist_base[2] for _, _, c in trace])
    t_full = next(t for (t, _, _), wk in zip(trace, w, strict=True) if wk >= LIM.w_max - 1e-6)
    assert t_full <= LIM.w_max / LIM.alpha_max + 0.3  # full yaw rate as soon as the ramp allows
    t_turn = (np.pi - 0.01) / LIM.w_max + LIM.w_max / LIM.alpha_max  # trapezoid, rest to rest
    assert t_end < 1.15 * t_turn
    # the drive does not arrive first and wait: the last 10 cm take the last part of the turn
    near = [t for t, p, _ in trace if np.hypot(*(p[:2] - path.poses[-1, :2])) < 0.1]
    assert t_end - near[0] < 1.5
    assert np.all(np.abs(np.diff(w)) <= LIM.alpha_max * 0.08 + 1e-9)


def test_no_detour_for_a_mapped_table_beyond_the_end_of_a_curved_approach() -> None:
    """The path curves in to a pose 0.2 m before a table's edge (as to a staging pose): the table
    is where the path ends, not in its way, so the base follows without detours and arrives."""
    rng = np.random.default_rng(4)
    world = _world([(-2.8, 0.3, 0.8, 1.2)])  # table top edge at x = -2.4
    goal = [-2.4 + 0.2 + 0.5 * FP.length, 0.3, np.pi]
    path = _path([0.0, -0.55, -2.0], goal, world)
    trace, clear = _simulate(path, lambda t: world, 20.0, rng, dt=0.08)
    modes = [c.mode for _, _, c in trace]
    assert modes[-1] is CommandMode.ARRIVED and clear > 0.03
    assert CommandMode.AVOID not in modes
    assert trace[-1][0] < 2.0 * (path.length / LIM.v_max + LIM.v_max / LIM.a_max)
