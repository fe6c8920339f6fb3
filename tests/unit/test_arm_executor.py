"""Arm executor on the kinematic FakeRobot (nothing sensed): the arm waits at rest while a fresh
person tracker warms up, then follows the plan to its goal; a tracker kept across motions lets
the next motion start at once."""

from __future__ import annotations

import numpy as np
import pytest

from kittingbot.execution.arm_executor import execute_arm_motion
from kittingbot.execution.fake_robot import FakeRobot
from kittingbot.planning import DistanceField, JointGoal, build_problem, solve, warm_up
from kittingbot.planning.robots import kmr_iiwa_arm
from kittingbot.planning.safety import PersonTracker, SSMParams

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


def _run(model, field, robot, traj, tracker=None):
    log: list[tuple[float, np.ndarray]] = []
    t0 = robot.now()
    res = execute_arm_motion(
        robot, model, traj, field, np.eye(4), np.random.default_rng(0), tracker=tracker,
        on_cycle=lambda t: log.append((t, robot.arm_state().position)),
    )  # fmt: skip
    return res, t0, log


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
