"""The whole navigation stack on a kinematic base with drifting odometry and a walking person.

The world is seen as in the twin: the scanners (0.2 m high) see the walls and the table legs,
not the table tops; the planner gets the tops as keep-out zones.
"""

from __future__ import annotations

import numpy as np

from kittingbot.config.robot import load_robot
from kittingbot.core.records import Odometry
from kittingbot.core.transforms import se2_compose, se2_inverse
from kittingbot.navigation.docking import corner_circles, segments_from_boxes
from kittingbot.navigation.grid import mark_boxes
from kittingbot.navigation.local_planner import footprint_clearance
from kittingbot.navigation.navigator import Navigator, NavState
from kittingbot.navigation.records import Footprint, MotionLimits
from kittingbot.navigation.synthetic import (
    corner_laser_mounts,
    grid_from_boxes,
    room_boxes,
    synth_scan,
)

ROBOT = load_robot()
MOUNTS = corner_laser_mounts(Footprint.of(ROBOT.base))
FP = Footprint.of(ROBOT.base)
TOPS_C = np.array([[1.5, 1.5], [-2.0, -1.3]])
TOPS_S = np.array([[1.6, 0.8], [1.6, 0.8]])
LEG_INSET, LEG_R = 0.06, 0.025


def _world(res: float):
    """Wall segments, leg circles, the map (walls + legs), the planning map (+ table tops) and
    points on every outline the base must not touch."""
    c, s, y = room_boxes(10.0, 5.0)
    walls = segments_from_boxes(c, s, y)
    legs = corner_circles(TOPS_C, TOPS_S, np.zeros(2), LEG_INSET, LEG_R)
    leg_sq = np.full((len(legs), 2), 2 * LEG_R)
    grid = grid_from_boxes(
        np.vstack([c, legs[:, :2]]),
        np.vstack([s, leg_sq]),
        np.zeros(4 + len(legs)),
        (10.4, 5.4),
        res,
        (-5.2, -2.7),
    )
    planning = mark_boxes(grid, TOPS_C, TOPS_S, np.zeros(2))
    outline = np.concatenate([walls, segments_from_boxes(TOPS_C, TOPS_S, np.zeros(2))])
    return walls, legs, grid, planning, outline


def _edge_points(seg: np.ndarray) -> np.ndarray:
    e = np.linspace(0, 1, 80)[:, None]
    return (seg[:, None, 0] + e[None] * (seg[:, None, 1] - seg[:, None, 0])).reshape(-1, 2)


def _clearance(outline_pts: np.ndarray, pose: np.ndarray) -> float:
    cs, sn = np.cos(pose[2]), np.sin(pose[2])
    qb = (outline_pts - pose[:2]) @ np.array([[cs, -sn], [sn, cs]])
    return footprint_clearance(qb, (0.5 * FP.length, 0.5 * FP.width))


def test_navigate_and_dock_at_a_table_with_a_person_crossing() -> None:
    rng = np.random.default_rng(21)
    # a 1.25 cm map: localization at full resolution, planning on it downsampled to 2.5 cm
    walls, legs, grid, planning, outline = _world(0.0125)
    truth = np.array([-3.5, 0.6, 0.0])
    nav = Navigator(
        grid,
        se2_compose(truth, np.array([0.05, -0.04, np.deg2rad(2.0)])),
        np.diag([0.1**2, 0.1**2, 0.05**2]),
        segments_world=walls,
        circles_world=legs,
        footprint=FP,
        limits=MotionLimits.of(ROBOT.base),
        planning_grid=planning,
    )
    assert nav.static_costmap.resolution == 0.025
    goal = np.array([1.5, 1.1 - 0.5 * FP.width - 0.04, 0.0])  # 4 cm from the table top's edge
    r = nav.set_goal(goal, dock=True, approach_base=(0.0, 1.0))
    assert r.ok, r.reason
    odom, twist, dt, t = np.zeros(3), np.zeros(3), 0.1, 0.0
    min_clear, loc_err = np.inf, []
    step = None
    while t < 40.0:
        pc = np.array([[-1.0, 0.9]]) if 2.0 <= t < 5.0 else np.zeros((0, 2))  # a person
        person = segments_from_boxes(pc, np.full((len(pc), 2), 0.4), np.zeros(len(pc)))
        seg = np.concatenate([walls, person])
        scans = [
            synth_scan(seg, truth, T, rng, noise_std=0.01, n_beams=181, stamp=t, circles_world=legs)
            for T in MOUNTS
        ]
        step = nav.step(Odometry(odom.copy(), twist.copy(), t), scans, t, dt)
        loc_err.append(np.hypot(*(step.estimate.pose[:2] - truth[:2])))
        if step.state in (NavState.SUCCEEDED, NavState.FAILED):
            break
        twist = step.command.twist_base
        # the base slips 2 %; odometry integrates the wheel speeds with a 2 % scale error
        truth = se2_compose(truth, twist * dt * (1.0 + 0.02 * rng.standard_normal(3)))
        odom = se2_compose(odom, twist * dt * np.array([1.02, 1.02, 1.0]))
        t += dt
        min_clear = min(
            min_clear, _clearance(_edge_points(np.concatenate([outline, person])), truth)
        )
    assert step is not None and step.state is NavState.SUCCEEDED, (step and step.reason, t)
    err = se2_compose(se2_inverse(goal), truth)
    ratio = t / (r.length / 0.8)
    print(
        f"\nnavigated {r.length:.2f} m + docked in {t:.1f} s (ratio {ratio:.2f} to the path at "
        f"full speed), final error {np.hypot(*err[:2]) * 1e3:.1f} mm / "
        f"{np.rad2deg(abs(err[2])):.2f}°, localization error median "
        f"{np.median(loc_err) * 1e3:.1f} mm, min clearance {min_clear * 1e3:.0f} mm"
    )
    assert np.hypot(*err[:2]) < 0.010 and abs(err[2]) < np.deg2rad(0.5)
    assert min_clear > 0.0
    assert np.median(loc_err) < 0.015


def test_two_picking_poses_in_a_row_backs_out_of_the_first() -> None:
    rng = np.random.default_rng(5)
    walls, legs, grid, planning, outline = _world(0.025)
    truth = np.array([-3.5, 0.6, 0.0])
    nav = Navigator(
        grid,
        truth,
        np.diag([0.02**2, 0.02**2, 0.01**2]),
        segments_world=walls,
        circles_world=legs,
        footprint=FP,
        limits=MotionLimits.of(ROBOT.base),
        planning_grid=planning,
    )
    # 2 cm from the table tops: closer than the padded footprint, so leaving needs undocking
    goals = [
        (np.array([1.5, 1.1 - 0.5 * FP.width - 0.02, 0.0]), (0.0, 1.0)),
        (np.array([-2.0, -0.9 + 0.5 * FP.width + 0.02, np.pi]), (0.0, 1.0)),
    ]
    odom, twist, dt, t = np.zeros(3), np.zeros(3), 0.1, 0.0
    states, min_clear = [], np.inf
    out_pts = _edge_points(outline)
    for goal, approach in goals:
        r = nav.set_goal(goal, dock=True, approach_base=approach)
        assert r.ok, r.reason
        step = None
        t_end = t + 40.0
        while t < t_end:
            scans = [
                synth_scan(
                    walls, truth, T, rng, noise_std=0.01, n_beams=181, stamp=t, circles_world=legs
                )
                for T in MOUNTS
            ]
            step = nav.step(Odometry(odom.copy(), twist.copy(), t), scans, t, dt)
            states.append(step.state)
            if step.state in (NavState.SUCCEEDED, NavState.FAILED):
                break
            twist = step.command.twist_base
            truth = se2_compose(truth, twist * dt * (1.0 + 0.02 * rng.standard_normal(3)))
            odom = se2_compose(odom, twist * dt * np.array([1.02, 1.02, 1.0]))
            t += dt
            min_clear = min(min_clear, _clearance(out_pts, truth))
        assert step is not None and step.state is NavState.SUCCEEDED, step and step.reason
        err = se2_compose(se2_inverse(goal), truth)
        assert np.hypot(*err[:2]) < 0.010 and abs(err[2]) < np.deg2rad(0.5)
    assert NavState.UNDOCKING in states
    assert min_clear > 0.0
