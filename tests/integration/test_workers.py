"""Simulated workers walk their paths at their speed and reach into containers."""

from __future__ import annotations

import numpy as np
import pytest

from kittingbot.config.robot import load_robot
from kittingbot.sim.simulation import Simulation
from kittingbot.sim.workers import ARM_LENGTH, Reaction, Workers, _along, speed_factor, walk_gap

ROBOT = load_robot()

pytestmark = pytest.mark.integration


def test_along_polyline_ping_pong() -> None:
    wp = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]])
    p, h = _along(wp, 1.0, loop=False)
    assert np.allclose(p, [1.0, 0.0]) and h == pytest.approx(0.0)
    p, h = _along(wp, 2.5, loop=False)
    assert np.allclose(p, [2.0, 0.5]) and h == pytest.approx(np.pi / 2)
    p, _ = _along(wp, 10.0, loop=False)  # stops at the end
    assert np.allclose(p, [2.0, 1.0])
    p, h = _along(wp, 3.5, loop=True)  # 0.5 m back from the end
    assert np.allclose(p, [2.0, 0.5]) and h == pytest.approx(-np.pi / 2)


def test_walker_moves_at_its_speed(showcase_world) -> None:
    sim = Simulation(showcase_world, seed=0, noise=False)
    plan = next(p for p in showcase_world.workers if p.name == "walker")
    p0 = sim.body_pose("worker_walker")[:3, 3].copy()
    sim.step(2.0)
    p1 = sim.body_pose("worker_walker")[:3, 3]
    assert np.linalg.norm(p1[:2] - p0[:2]) == pytest.approx(plan.speed * 2.0, rel=0.05)


def test_reach_puts_the_hand_in_the_container(showcase_world) -> None:
    plan = next(p for p in showcase_world.workers if p.reach is not None)
    assert plan.reach is not None
    sim = Simulation(showcase_world, seed=0, noise=False)
    workers = Workers(sim.model, [plan], sim.robot.base)
    t_full = plan.reach.start_s + 0.5 * plan.reach.duration_s
    workers.update(sim.data, t_full)
    import mujoco

    mujoco.mj_forward(sim.model, sim.data)
    T = sim.body_pose(f"worker_{plan.name}_arm")
    hand = T[:3, 3] + T[:3, 0] * ARM_LENGTH
    reach = sim.world.scenario.workers[1].reach
    assert reach is not None
    box = showcase_world.container(reach.container).T_world_box
    # the hand is over the container's opening, below its rim
    local = np.linalg.solve(box, np.append(hand, 1.0))[:3]
    assert abs(local[0]) < 0.3 and abs(local[1]) < 0.2 and local[2] < 0.0


def _crossing_world(
    reaction: Reaction | None, path: str = "[[0.1, -1.7], [0.1, 1.7]]", loop: bool = False
):
    """The compact room with one worker walking along y straight through the robot's base."""
    from dataclasses import replace

    from kittingbot.config import apply_overrides, load_scenario
    from kittingbot.sim.world import build_world

    w = f'{{"name": "w", "path_m": {path}, "speed_mps": 1.2, "loop": {str(loop).lower()}}}'
    sc = apply_overrides(
        load_scenario("compact"),
        ["robot.start={x_m: 0.0, y_m: 0.6, yaw_deg: 0.0}", f"workers=[{w}]"],
    )
    world = build_world(sc, seed=0)
    return replace(world, workers=tuple(replace(p, reaction=reaction) for p in world.workers))


def _gap_to_base(sim: Simulation) -> float:
    """Distance (m) from the worker's body centre to the base footprint, minus the body radius."""
    from kittingbot.config import WORKER_RADIUS_M

    p = sim.body_pose("worker_w")[:2, 3]
    x, y, _ = sim.true_base_pose()  # yaw 0
    ex = max(abs(p[0] - x) - ROBOT.base.footprint_m[0] / 2, 0.0)
    ey = max(abs(p[1] - y) - ROBOT.base.footprint_m[1] / 2, 0.0)
    return float(np.hypot(ex, ey)) - WORKER_RADIUS_M


def test_seeing_worker_stops_short_of_a_standing_base_and_blind_one_walks_into_it() -> None:
    sim = Simulation(_crossing_world(Reaction()), seed=0, noise=False)
    gaps = []
    for _ in range(80):  # 4 s: blind, the worker would reach the base after ≈ 1.6 s
        sim.step(0.05)
        gaps.append(_gap_to_base(sim))
        assert not sim.robot_contacts()
    # stopped in front of the base at about the personal distance (never closer), and stays
    r = Reaction()
    stop = r.stop_gap + r.corridor_half_width - 0.25
    assert min(gaps) > stop - 0.01 and gaps[-1] < stop + 0.1
    assert abs(gaps[-1] - gaps[-10]) < 0.01
    lag = sim.workers.lag(0)
    assert lag > 1.0  # behind its blind walk
    blind = Simulation(_crossing_world(None), seed=0, noise=False)
    touched = False
    for _ in range(80):
        blind.step(0.05)
        touched |= bool(blind.robot_contacts())
    assert touched and blind.workers.lag(0) == 0.0


def test_worker_walks_on_when_the_base_leaves_and_rewinds_with_the_clock() -> None:
    sim = Simulation(_crossing_world(Reaction()), seed=0, noise=False)
    sim.step(3.0)
    state = sim.save_state()
    p_stop = sim.body_pose("worker_w")[:2, 3].copy()
    sim.base.set_command(np.array([0.0, 0.0, 0.0]))
    sim.teleport_joints(("base_x",), np.array([2.0]))  # the base is out of the way
    sim.step(2.5)
    p_after = sim.body_pose("worker_w")[:2, 3]
    assert p_after[1] - p_stop[1] > 0.8  # walking again (after the reaction time, accelerating)
    sim.restore_state(state)
    sim.step(0.5)
    # back at t = 3 s with the base in the way: as if the base had never left
    ref = Simulation(_crossing_world(Reaction()), seed=0, noise=False)
    ref.step(3.5)
    p_ref = ref.body_pose("worker_w")[:2, 3]
    assert np.allclose(sim.body_pose("worker_w")[:2, 3], p_ref, atol=1e-4)
    assert np.linalg.norm(p_ref - p_stop) < 0.02


def test_walk_gap_against_a_rectangle() -> None:
    half = (0.5, 0.25)
    # straight at the long side from 2 m: the disc (r 0.3) touches at 2 − 0.25 − 0.3
    assert walk_gap((0.0, 2.0), -np.pi / 2, 0.3, (0.0, 0.0, 0.0), half) == pytest.approx(1.45)
    # walking away, or passing beside with room to spare
    assert walk_gap((0.0, 2.0), np.pi / 2, 0.3, (0.0, 0.0, 0.0), half) == np.inf
    assert walk_gap((0.9, 2.0), -np.pi / 2, 0.3, (0.0, 0.0, 0.0), half) == np.inf
    # grazing a corner: the rounded corner at (0.5, 0.25), disc centre on x = 0.7
    d = walk_gap((0.7, 2.0), -np.pi / 2, 0.3, (0.0, 0.0, 0.0), half)
    assert d == pytest.approx(2.0 - 0.25 - np.sqrt(0.3**2 - 0.2**2))
    # the rectangle turned by 90°: now its short side faces the walker
    assert walk_gap((0.0, 2.0), -np.pi / 2, 0.3, (0.0, 0.0, np.pi / 2), half) == pytest.approx(1.2)
    r = Reaction()
    assert speed_factor(r.slow_gap + 0.1, r) == 1.0 and speed_factor(r.stop_gap, r) == 0.0


def test_worker_turning_back_at_the_end_of_the_path_does_not_walk_into_the_base() -> None:
    """Walking away from the base, then turning back 1 m further on towards it: the person looks
    back before turning and does not walk into the base (blind, they do)."""
    path = "[[0.1, -0.2], [0.1, -1.2], [0.1, 1.0]]"
    for reaction, touches in ((Reaction(), False), (None, True)):
        sim = Simulation(_crossing_world(reaction, path), seed=0, noise=False)
        touched = False
        for _ in range(60):
            sim.step(0.05)
            touched |= bool(sim.robot_contacts())
        assert touched is touches


def test_worker_who_leaves_after_the_reach_walks_back_and_stays(showcase_world) -> None:
    plan = next(p for p in showcase_world.workers if p.reach is not None)
    assert plan.reach is not None and plan.reach.then_leave
    sim = Simulation(showcase_world, seed=0, noise=False)
    try:
        workers = Workers(sim.model, [plan], sim.robot.base)
        length = float(np.sum(np.linalg.norm(np.diff(plan.waypoints, axis=0), axis=1)))
        end = plan.reach.start_s + plan.reach.duration_s
        at_box = np.array(workers.pose(plan, plan.reach.start_s - 0.1)[0])
        np.testing.assert_allclose(at_box, plan.waypoints[-1], atol=1e-9)
        np.testing.assert_allclose(workers.pose(plan, end)[0], plan.waypoints[-1], atol=1e-9)
        # halfway back after half the path's walking time, then at the start for good
        half = np.array(workers.pose(plan, end + 0.5 * length / plan.speed)[0])
        np.testing.assert_allclose(half, plan.waypoints.mean(axis=0), atol=1e-6)
        for dt in (length / plan.speed + 0.1, 100.0):
            np.testing.assert_allclose(
                workers.pose(plan, end + dt)[0], plan.waypoints[0], atol=1e-9
            )
    finally:
        sim.close()
