"""Docking: segment matching recovers the pose; the approach converges to mm and sub-degree."""

from __future__ import annotations

import numpy as np
import pytest

from kittingbot.config.robot import load_robot
from kittingbot.core.transforms import se2_compose, se2_inverse, wrap_angle
from kittingbot.navigation.docking import (
    DockingController,
    corner_circles,
    match_segments,
    pose_at_edge,
    raycast_circles,
    raycast_segments,
    segments_from_boxes,
    staging_pose,
)
from kittingbot.navigation.local_planner import footprint_clearance
from kittingbot.navigation.localization import scan_points_base
from kittingbot.navigation.records import CommandMode, Footprint, LocalizationEstimate, MotionLimits
from kittingbot.navigation.synthetic import corner_laser_mounts, room_boxes, synth_scan

ROBOT = load_robot()
MOUNTS = corner_laser_mounts(Footprint.of(ROBOT.base))
FP = Footprint.of(ROBOT.base)


def _world() -> np.ndarray:
    c, s, y = room_boxes(10.0, 5.0)
    c = np.vstack([c, [[0.0, 1.5]]])
    s = np.vstack([s, [[1.6, 0.8]]])  # table: front edge at y = 1.1
    return segments_from_boxes(c, s, np.concatenate([y, [0.0]]))


def _walls_and_legs() -> tuple[np.ndarray, np.ndarray]:
    """The twin's view at scanner height: walls, and the legs (r = 2.5 cm, 6 cm inside the
    corners) of a table whose top (front edge at y = 1.1) is above the scan plane."""
    c, s, y = room_boxes(10.0, 5.0)
    legs = corner_circles(np.array([[0.0, 1.5]]), np.array([[1.6, 0.8]]), np.zeros(1), 0.06, 0.025)
    return segments_from_boxes(c, s, y), legs


def test_segments_and_ray_casting_by_hand() -> None:
    seg = segments_from_boxes(np.array([[1.0, 0.0]]), np.array([[2.0, 1.0]]), np.array([0.0]))
    assert seg.shape == (4, 2, 2)
    r = raycast_segments(
        np.array([-1.0, 0.0]), np.array([0.0, np.pi, np.arctan2(0.5, 1.0)]), seg, 10.0
    )
    assert r[0] == pytest.approx(1.0)  # the box's left edge at x = 0
    assert np.isnan(r[1])
    assert r[2] == pytest.approx(np.hypot(1.0, 0.5))  # its corner (0, 0.5)
    circ = corner_circles(np.array([[0.0, 0.0]]), np.array([[2.0, 1.0]]), np.zeros(1), 0.1, 0.05)
    assert np.allclose(circ[0], [0.9, 0.4, 0.05]) and circ.shape == (4, 3)
    rc = raycast_circles(np.array([0.0, 0.4]), np.array([0.0, np.pi / 2]), circ, 10.0)
    assert rc[0] == pytest.approx(0.85) and np.isnan(rc[1])
    goal = np.array([1.0, 2.0, np.pi / 2])
    st = staging_pose(goal, (0.0, 1.0), 0.3)  # moving left into the goal: start 0.3 m right
    assert np.allclose(st, [1.3, 2.0, np.pi / 2])


def test_segment_matching_recovers_a_known_offset() -> None:
    rng = np.random.default_rng(4)
    seg = _world()
    truth = np.array([0.1, 0.6, 0.05])
    pts = scan_points_base([synth_scan(seg, truth, T, rng, noise_std=0.01) for T in MOUNTS])
    m = match_segments(pts, seg, se2_compose(truth, np.array([0.04, -0.03, np.deg2rad(1.5)])))
    assert np.hypot(*(m.pose[:2] - truth[:2])) < 0.002
    assert abs(wrap_angle(m.pose[2] - truth[2])) < np.deg2rad(0.05)
    sig = np.sqrt(np.diag(m.covariance))
    assert np.all(np.abs(m.pose - truth) < 5 * sig + 1e-4)
    # outliers (a person beside the base) are ignored
    person = segments_from_boxes(np.array([[1.2, 0.3]]), np.array([[0.4, 0.4]]), np.array([0.0]))
    seg_p = np.concatenate([seg, person])
    pts_p = scan_points_base([synth_scan(seg_p, truth, T, rng, noise_std=0.01) for T in MOUNTS])
    m2 = match_segments(pts_p, seg, truth + np.array([0.03, 0.02, 0.01]))
    assert np.hypot(*(m2.pose[:2] - truth[:2])) < 0.003


@pytest.mark.parametrize("seed", [0, 1])
def test_docking_converges_to_the_picking_pose(seed: int) -> None:
    rng = np.random.default_rng(seed)
    seg, legs = _walls_and_legs()
    goal = np.array([0.2, 1.1 - 0.5 * FP.width - 0.04, 0.0])  # 4 cm from the table top's edge
    start = se2_compose(
        staging_pose(goal, (0.0, 1.0), 0.3),
        np.array([*rng.uniform(-0.03, 0.03, 2), np.deg2rad(rng.uniform(-1, 1))]),
    )
    truth = start.copy()
    est = LocalizationEstimate(
        se2_compose(truth, np.array([0.02, -0.015, np.deg2rad(0.8)])),
        np.diag([0.02**2, 0.02**2, 0.01**2]),
        0.0,
        0,
        0.0,
    )
    dock = DockingController(seg, legs, footprint=FP, limits=MotionLimits.of(ROBOT.base))
    twist = np.zeros(3)
    dt = 0.05
    t = 0.0
    cmd = None
    table = segments_from_boxes(np.array([[0.0, 1.5]]), np.array([[1.6, 0.8]]), np.array([0.0]))
    e = np.linspace(0, 1, 200)[:, None]
    edge_pts = (table[:, None, 0] + e[None] * (table[:, None, 1] - table[:, None, 0])).reshape(
        -1, 2
    )
    min_clear = np.inf
    while t < 15.0:
        pts = scan_points_base(
            [synth_scan(seg, truth, T, rng, noise_std=0.01, circles_world=legs) for T in MOUNTS]
        )
        step = dock.step(est, twist, pts, goal, t, dt)
        cmd = step.command
        if cmd.mode is CommandMode.ARRIVED:
            break
        twist = cmd.twist_base
        # the base executes the command with 3 % slip; odometry believes the command
        truth = se2_compose(truth, twist * dt * (1.0 + 0.03 * rng.standard_normal(3)))
        est = LocalizationEstimate(
            se2_compose(step.estimate.pose, twist * dt), step.estimate.covariance, 0.0, 0, t
        )
        t += dt
        cs, sn = np.cos(truth[2]), np.sin(truth[2])
        qb = (edge_pts - truth[:2]) @ np.array([[cs, -sn], [sn, cs]])
        min_clear = min(min_clear, footprint_clearance(qb, (0.5 * FP.length, 0.5 * FP.width)))
    assert cmd is not None and cmd.mode is CommandMode.ARRIVED, t
    err = se2_compose(se2_inverse(goal), truth)
    print(
        f"\ndocked in {t:.2f} s: error {np.hypot(*err[:2]) * 1e3:.2f} mm, "
        f"{np.rad2deg(abs(err[2])):.3f}°"
    )
    assert np.hypot(*err[:2]) < 0.010 and abs(err[2]) < np.deg2rad(0.5)
    assert min_clear > 0.0


def test_pose_at_a_table_edge() -> None:
    table = segments_from_boxes(np.array([[1.5, 1.5]]), np.array([[1.6, 0.8]]), np.array([0.0]))
    front = table[2]  # (0.7, 1.1) → (2.3, 1.1): the edge facing −y
    pose, approach = pose_at_edge(front, 0.04, along=0.2, footprint=FP)
    assert np.allclose(pose, [1.7, 1.1 - 0.04 - 0.5 * FP.width, 0.0]) and approach == (0.0, 1.0)
    pose, approach = pose_at_edge(front, 0.05, facing="front", footprint=FP)
    assert np.allclose(pose, [1.5, 1.1 - 0.05 - 0.5 * FP.length, np.pi / 2])
    assert approach == (1.0, 0.0)
    # the staging pose backs away from the edge, the picking pose is free of the table
    st = staging_pose(pose, approach, 0.15)
    assert np.allclose(st[:2], [1.5, pose[1] - 0.15])


def test_docking_taken_over_at_speed_brakes_into_the_pose_without_overshoot() -> None:
    """Handed over at 0.3 m/s at the staging pose (as the navigator does), the discrete loop
    (one command per 80 ms scan) brakes within the limits and never passes the goal."""
    rng = np.random.default_rng(3)
    seg, legs = _walls_and_legs()
    goal = np.array([0.2, 1.1 - 0.5 * FP.width - 0.05, np.pi / 2])  # front 5 cm from the edge
    start = staging_pose(goal, (1.0, 0.0), 0.15)
    truth, twist = start.copy(), np.array([0.3, 0.0, 0.0])  # base frame: forward, into the goal
    dock = DockingController(seg, legs, footprint=FP, limits=MotionLimits.of(ROBOT.base))
    est = LocalizationEstimate(truth.copy(), np.eye(3) * 1e-4, 0.0, 0, 0.0)
    dt, t, cmd, past = 0.08, 0.0, None, []
    while t < 5.0:
        pts = scan_points_base(
            [synth_scan(seg, truth, T, rng, noise_std=0.005, circles_world=legs) for T in MOUNTS]
        )
        step = dock.step(est, twist, pts, goal, t, dt)
        cmd = step.command
        if cmd.mode is CommandMode.ARRIVED:
            break
        assert abs(np.hypot(*cmd.twist_base[:2]) - np.hypot(*twist[:2])) <= 0.5 * dt + 1e-9
        twist = cmd.twist_base
        truth = se2_compose(truth, twist * dt)
        est = LocalizationEstimate(
            se2_compose(step.estimate.pose, twist * dt), step.estimate.covariance, 0.0, 0, t
        )
        past.append(float(truth[1] - goal[1]))  # the approach runs along world +y
        t += dt
    assert cmd is not None and cmd.mode is CommandMode.ARRIVED
    assert max(past) < 0.002  # never more than 2 mm past the goal
    assert t < 1.5  # 15 cm from 0.3 m/s: about a second
