"""Arm executor on the kinematic FakeRobot (nothing sensed): the arm waits at rest while a fresh
person tracker warms up, then follows the plan to its goal; a tracker kept across motions lets
the next motion start at once. With laser returns: a person standing still, seen only by the
laser scanners, keeps the arm at rest when the static map explains everything else."""

from __future__ import annotations

import numpy as np
import pytest

from kittingbot.config.robot import load_robot
from kittingbot.core.errors import SimulationError
from kittingbot.core.records import JointTrajectory, LaserScan
from kittingbot.execution.arm_executor import (
    MAP_EXPLAINED_M,
    execute_arm_motion,
    follow_within_limits,
    unmapped,
)
from kittingbot.execution.fake_robot import FakeRobot
from kittingbot.navigation.localization import build_likelihood_field
from kittingbot.navigation.records import OccupancyGrid
from kittingbot.planning import DistanceField, JointGoal, build_problem, solve, warm_up
from kittingbot.planning.monitor import tail
from kittingbot.planning.robots import arm_model
from kittingbot.planning.safety import PersonTracker, SSMParams, protective_distance

Q0 = np.array([0.0, 0.5, 0.0, -1.2, 0.0, 1.2, 0.0])
Q1 = np.array([1.6, 0.3, 0.0, -1.4, 0.0, 1.3, 0.0])


@pytest.fixture(scope="module")
def setup():
    model = arm_model(load_robot())
    warm_up(model)
    field = DistanceField.around(np.array([-1.5, -1.5, 0.0]), np.array([1.5, 1.5, 2.2]), 0.04)
    plans = []
    for a, b in ((Q0, Q1), (Q1, Q0)):
        res = solve(build_problem(model, a, JointGoal(b), field=field), np.random.default_rng(0))
        assert res.success and res.trajectory is not None
        plans.append(res.trajectory)
    return model, field, plans


def _run(model, field, robot, traj, tracker=None, **kw):
    log: list[tuple[float, np.ndarray]] = []
    t0 = robot.now()
    res = execute_arm_motion(
        robot, model, traj, field, np.eye(4), np.random.default_rng(0), tracker=tracker,
        on_cycle=lambda t: log.append((t, robot.arm_state().position)), **kw,
    )  # fmt: skip
    return res, t0, log


WALL_X = 2.2  # m: a wall across +x (in the static map)
LEGS = ((1.6, 0.1), (1.6, -0.1))  # m: a person's legs (0.07 m radius), standing still


class LaserRobot(FakeRobot):
    """A FakeRobot whose one laser scanner (at the base origin, 0.2 m high, 360°) sees the wall
    and, if ``legs``, a person's legs standing still."""

    def __init__(self, legs: bool, **kw) -> None:
        super().__init__(**kw)
        self.legs = legs

    def laser_scans(self) -> list[LaserScan]:
        a = np.linspace(-np.pi, np.pi, 1440, endpoint=False)
        c, s = np.cos(a), np.sin(a)
        r = np.where(c > 1e-6, WALL_X / np.maximum(c, 1e-6), np.nan)
        for x, y in LEGS if self.legs else ():
            b = c * x + s * y  # ray–circle intersection
            disc = b * b - (x * x + y * y - 0.07**2)
            hit = (disc >= 0) & (b > 0)
            r = np.where(hit, np.fmin(r, b - np.sqrt(np.maximum(disc, 0.0))), r)
        r = np.where(r < 5.0, r, np.nan)
        T = np.eye(4)
        T[2, 3] = 0.2
        return [LaserScan(r.astype(np.float32), -np.pi, a[1] - a[0], 0.05, 5.0, T, self.now(), "l")]


def _wall_map():
    res = 0.05
    data = np.zeros((120, 120), np.int8)  # x, y from -3 to 3 m
    data[:, int((WALL_X + 3.0) / res) : int((WALL_X + 3.0) / res) + 2] = 100
    return build_likelihood_field(OccupancyGrid(data, res, (-3.0, -3.0, 0.0)))


def test_unmapped_drops_laser_points_on_the_map():
    fld = _wall_map()
    pts = np.array([[WALL_X + 0.02, 0.5, 0.2], [1.6, 0.0, 0.2], [9.0, 0.0, 0.2]])
    kept = unmapped(pts, fld)
    np.testing.assert_array_equal(kept, pts[1:])  # on the wall: the map; outside it: unmapped
    assert MAP_EXPLAINED_M < 0.2


def test_person_standing_still_seen_only_by_the_lasers_keeps_the_arm_at_rest(setup):
    model, field, (there, _) = setup
    laser_map = _wall_map()
    # the wall alone (explained by the map): the motion runs
    res, _, _ = _run(model, field, LaserRobot(False, q_arm=Q0), there, laser_map=laser_map)
    assert res.success, res.reason
    # a person standing still ≈ 1 m from the arm, seen only by the lasers: the arm never moves
    robot = LaserRobot(True, q_arm=Q0)
    res, _, log = _run(model, field, robot, there, laser_map=laser_map, max_duration_s=2.0)
    assert not res.success and "did not finish" in res.reason
    assert res.min_separation_m < protective_distance(SSMParams())
    assert max(np.abs(q - Q0).max() for _, q in log) < 1e-6


def test_fresh_tracker_holds_the_arm_until_warmed_up_then_reaches_the_goal(setup):
    model, field, (there, _) = setup
    robot = FakeRobot(q_arm=Q0)
    res, t0, log = _run(model, field, robot, there)
    assert res.success, res.reason
    np.testing.assert_allclose(robot.arm_state().position, Q1, atol=1e-6)
    warm = SSMParams().warmup_s
    assert robot.now() - t0 >= warm + there.duration - 1e-6  # the warm-up came first
    # the first cycle of the motion sees the arm (almost) at the start: it did not move before
    assert np.abs(log[0][1] - Q0).max() < 0.05
    assert log[0][0] - t0 >= warm - 1e-6


def test_tracker_kept_across_motions_needs_no_second_warm_up(setup):
    model, field, (there, back) = setup
    robot = FakeRobot(q_arm=Q0)
    tracker = PersonTracker(model)
    first, _, _ = _run(model, field, robot, there, tracker)
    assert first.success, first.reason
    res, t0, _ = _run(model, field, robot, back, tracker)
    assert res.success, res.reason
    np.testing.assert_allclose(robot.arm_state().position, Q0, atol=1e-6)
    # no warm-up: the motion ends within its duration plus the last cycle's period
    assert robot.now() - t0 < back.duration + 0.2


def test_known_scene_keeps_objects_and_the_floor_but_not_people_or_outliers() -> None:
    from kittingbot.execution.arm_executor import known_scene

    rng = np.random.default_rng(0)
    box = rng.uniform([0.9, -0.1, 0.7], [1.1, 0.1, 0.9], (400, 3))  # clutter on a table
    person = rng.uniform([0.9, 0.9, 0.0], [1.1, 1.1, 1.7], (800, 3))  # a standing body
    stray = np.array([[0.0, -1.0, 1.5]])  # one flying pixel
    field = known_scene(np.concatenate([box, person, stray]), np.array([-1.5, -1.5, -0.1]),
                        np.array([1.5, 1.5, 2.2]), 0.04)  # fmt: skip
    d, _ = field.query(
        np.array([[1.0, 0.0, 0.8], [1.0, 1.0, 1.0], [0.0, -1.0, 1.5], [0.5, -1.2, 0.0]])
    )
    assert d[0] < 0.03 and d[3] < 0.03  # the box and the floor are known
    assert d[1] > 0.2 and d[2] > 0.2  # the person and the outlier are not


# ------------------------------------------------------- obstacle memory (occlusion by the arm)
def _view(depth: np.ndarray, depth_max: float = 3.0):
    """A DepthView of a camera at the world origin looking along world +z (40 × 30 px)."""
    from kittingbot.core.records import CameraInfo
    from kittingbot.execution.arm_executor import DepthView

    info = CameraInfo(width=40, height=30, fx=40.0, fy=40.0, cx=19.5, cy=14.5)
    return DepthView(depth.astype(np.float32), info, np.eye(4), np.zeros((0, 3)), depth_max)


def test_seen_through_only_where_the_camera_measures_beyond_the_point():
    from kittingbot.execution.arm_executor import SEEN_THROUGH_M, seen_through

    depth = np.full((30, 40), 2.0)  # a wall 2 m ahead
    depth[:, :20] = 0.5  # the arm in front of the left half
    depth[0:5, 30:] = np.nan  # no return there
    pts = np.array(
        [
            [0.3, 0.0, 1.0],  # right half, the wall behind it: seen through
            [-0.5, 0.0, 1.0],  # left half, behind the arm: hidden
            [0.5, 0.0, 2.0],  # on the wall: seen again at its depth
            [0.5, 0.0, 2.0 - 1.5 * SEEN_THROUGH_M],  # just in front of the wall: seen through
            [0.5, 0.0, 2.0 - 0.5 * SEEN_THROUGH_M],  # within the tolerance: not
            [9.0, 0.0, 1.0],  # outside the image
            [0.0, 0.0, -1.0],  # behind the camera
            [0.3, -0.35, 1.0],  # at a pixel without a return
        ]
    )
    got = seen_through(_view(depth), pts)
    np.testing.assert_array_equal(got, [True, False, False, True, False, False, False, False])
    # beyond the camera's range (a wall at 2 m seen with a 1.5 m range): no information
    assert not seen_through(_view(depth, 1.5), pts[3:4] * [1, 1, 0.9]).any()


def test_obstacle_memory_keeps_what_the_arm_hides_and_forgets_what_is_seen_through():
    from kittingbot.execution.arm_executor import ObstacleMemory

    mem = ObstacleMemory(np.zeros(3), 0.04)
    box = np.array([[-0.5, 0.0, 1.0], [-0.45, 0.02, 1.0], [0.3, 0.0, 1.0]])
    open_view = _view(np.full((30, 40), 2.0))
    np.testing.assert_array_equal(mem.update([open_view], box), box)  # first seen
    hidden_left = np.full((30, 40), 2.0)
    hidden_left[:, :20] = 0.5  # the arm now hides the left point: it stays; the right one goes
    kept = mem.update([_view(hidden_left)], np.zeros((0, 3)))
    np.testing.assert_array_equal(kept, box[:2])
    # a second camera that does not see the place does not clear it; one that sees through does
    blind = _view(np.full((30, 40), np.nan))
    kept = mem.update([_view(hidden_left), blind], np.zeros((0, 3)))
    np.testing.assert_array_equal(kept, box[:2])
    assert mem.update([open_view], np.zeros((0, 3))).shape == (0, 3)
    # points are kept one per voxel
    assert mem.update([open_view], np.array([[0.0, 0.0, 1.0], [0.001, 0.0, 1.0]])).shape == (1, 3)


def test_obstacle_memory_occupies_the_same_field_voxels_as_all_its_points():
    """Regression: points kept one per voxel of a grid not aligned with the field's occupied
    fewer field voxels than the sensed points (a box's 332 points became 12), so the field's
    obstacle shrank and the arm, replanned around it, touched the box."""
    from kittingbot.execution.arm_executor import ObstacleMemory

    rng = np.random.default_rng(1)
    pts = rng.uniform([0.2, -0.3, 0.5], [0.5, 0.0, 0.8], (3000, 3))
    lo, hi = np.array([-1.47, -1.53, 0.01]), np.array([1.5, 1.5, 2.2])
    full, kept = DistanceField.around(lo, hi, 0.04), DistanceField.around(lo, hi, 0.04)
    full.add_points(pts)
    mem = ObstacleMemory(kept.origin, kept.resolution)
    p = mem.update([], pts)
    assert p.shape[0] < pts.shape[0] / 5
    kept.add_points(p)
    np.testing.assert_array_equal(kept.occupied, full.occupied)


class BoxBehindArmRobot(FakeRobot):
    """A FakeRobot whose PTSS looks straight down from ``CAM_HEIGHT`` m and sees an
    axis-aligned box (``centre``, ``half`` m; nothing else returns) until ``t_hide``; from then
    on something right in front of the camera (above the field and the clustering) covers the
    box's pixels, as the arm passing between the PTSS and the box does. Only the pixels the
    executor uses are rendered. The arm's configuration is logged every control period."""

    CAM_HEIGHT = 2.5

    def __init__(self, centre, half, t_hide, **kw) -> None:
        super().__init__(**kw)
        self.centre, self.half, self.t_hide = np.asarray(centre), np.asarray(half), t_hide
        self.log: list[np.ndarray] = []

    def wait(self, seconds: float) -> None:
        for _ in range(int(np.ceil(seconds / self._dt - 1e-9))):
            super().wait(self._dt)
            self.log.append(self.arm_state().position)

    def rgbd(self, camera: str):
        from kittingbot.core.records import RGBDFrame
        from kittingbot.execution.arm_executor import PIXEL_STRIDE

        if camera != "ptss_rgbd":
            return super().rgbd(camera)
        info = self.description.cameras[
            [c.name for c in self.description.cameras].index(camera)
        ].info
        T = np.eye(4)
        T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # optical z straight down
        T[:3, 3] = [self.centre[0] - 0.5, self.centre[1], self.CAM_HEIGHT]
        u, v = np.meshgrid(
            np.arange(0, info.width, PIXEL_STRIDE), np.arange(0, info.height, PIXEL_STRIDE)
        )
        ray = np.stack([(u - info.cx) / info.fx, (v - info.cy) / info.fy, np.ones(u.shape)], -1)
        ray_w = ray @ T[:3, :3].T  # world direction per unit depth
        with np.errstate(divide="ignore", invalid="ignore"):  # slab test, t = depth
            t1 = (self.centre - self.half - T[:3, 3]) / ray_w
            t2 = (self.centre + self.half - T[:3, 3]) / ray_w
        near = np.nanmax(np.minimum(t1, t2), axis=-1)
        hit = (near <= np.nanmin(np.maximum(t1, t2), axis=-1)) & (near > 0)
        depth = np.full((info.height, info.width), np.nan, np.float32)
        depth[::PIXEL_STRIDE, ::PIXEL_STRIDE] = np.where(
            hit, 0.25 if self.now() >= self.t_hide else near, np.nan
        )
        color = np.zeros((info.height, info.width, 3), np.uint8)
        return RGBDFrame(color, depth, info, T, self.now(), camera)


def test_a_box_seen_before_the_arm_hides_it_stays_an_obstacle(setup):
    """Regression (replanning suite, seed 0): the live field was rebuilt from the current frame
    alone, so a box on the path vanished from it as soon as the arm stood between the PTSS and
    the box; the arm then ran into it. Seen once, it must stay in the field while it is hidden."""
    from kittingbot.planning import fk_tip
    from kittingbot.planning.kinematics import sphere_centers
    from kittingbot.planning.monitor import sample_many

    model, field, (there, _) = setup
    mid = sample_many(there, np.array([0.55 * there.duration]))[0][0]
    centre, half = fk_tip(model, mid, np.eye(4))[:3, 3], np.full(3, 0.09)

    def depth_into_box(q: np.ndarray) -> float:
        c = sphere_centers(model, q[None], np.eye(4))[0]
        r = model.sphere_radius - model.margin
        gap = np.linalg.norm(np.maximum(np.abs(c - centre) - half, 0.0), axis=1) - r
        return float(-gap.min())

    qs = sample_many(there, np.linspace(0.0, there.duration, 200))[0]
    assert max(depth_into_box(q) for q in qs) > 0.03  # the box is on the initial path
    # seen in the warm-up frames only: hidden from the first cycle of the motion on
    robot = BoxBehindArmRobot(centre, half, t_hide=0.45, q_arm=Q0)
    res = execute_arm_motion(
        robot, model, there, field, np.eye(4), np.random.default_rng(0), max_duration_s=4.0
    )
    assert np.isfinite(res.first_detection_t)  # the hidden box blocked the path
    assert max(depth_into_box(q) for q in robot.log) < 0.0  # and the arm never touched it
    assert res.success or "blocked" in res.reason or "did not finish" in res.reason


class RecordingRobot(FakeRobot):
    """A FakeRobot that keeps the arm trajectories it accepted."""

    def __init__(self, **kw) -> None:
        super().__init__(**kw)
        self.sent: list[JointTrajectory] = []

    def follow_arm_trajectory(self, trajectory: JointTrajectory) -> None:
        super().follow_arm_trajectory(trajectory)
        self.sent.append(trajectory)


def test_a_command_resampled_where_a_joint_turns_back_at_its_limit_is_kept_within_it():
    """Regression (mission seed 2, "the arm refused the motion: arm trajectory leaves the joint
    ranges"): knots within the limits whose Hermite interpolation bulges past one, resampled
    between them, are clipped back; a real excess is still refused."""
    model = arm_model(load_robot())
    hi = model.upper[0]
    q = np.tile(Q0, (3, 1))
    q[:, 0] = [hi - 0.02, hi - 1e-4, hi - 1e-4]
    v = np.zeros((3, 7))
    v[:, 0] = [0.0, 0.2, -0.2]  # joint 0 turns back at its limit between the last two knots
    traj = JointTrajectory(model.joint_names, np.array([0.0, 0.2, 0.25]), q, v)
    mid = tail(traj, 0.225)
    assert mid.positions[0, 0] > hi + 1e-4  # the bulge
    robot = RecordingRobot(q_arm=Q0)
    with pytest.raises(SimulationError, match="joint ranges"):
        robot.follow_arm_trajectory(mid)
    follow_within_limits(robot, model, mid)
    assert robot.sent[-1].positions[0, 0] == hi  # the bulged knot, clipped
    assert model.within_limits(robot.sent[-1].positions)
    far = JointTrajectory(model.joint_names, mid.times, mid.positions + 0.05, mid.velocities)
    with pytest.raises(SimulationError, match="joint ranges"):
        follow_within_limits(robot, model, far)
