"""Arm executor on the kinematic FakeRobot (nothing sensed): the arm waits at rest while a fresh
person tracker warms up, then follows the plan to its goal; a tracker kept across motions lets
the next motion start at once. With laser returns: a person standing still, seen only by the
laser scanners, keeps the arm at rest when the static map explains everything else."""

from __future__ import annotations

import numpy as np
import pytest

from kittingbot.core.records import LaserScan
from kittingbot.execution.arm_executor import MAP_EXPLAINED_M, execute_arm_motion, unmapped
from kittingbot.execution.fake_robot import FakeRobot
from kittingbot.navigation.localization import build_likelihood_field
from kittingbot.navigation.records import OccupancyGrid
from kittingbot.planning import DistanceField, JointGoal, build_problem, solve, warm_up
from kittingbot.planning.robots import kmr_iiwa_arm
from kittingbot.planning.safety import PersonTracker, SSMParams, protective_distance

Q0 = np.array([0.0, 0.5, 0.0, -1.2, 0.0, 1.2, 0.0])
Q1 = np.array([1.6, 0.3, 0.0, -1.4, 0.0, 1.3, 0.0])


@pytest.fixture(scope="module")
def setup():
    model = kmr_iiwa_arm()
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
