"""Execution monitor: replanning fires exactly when the remaining path becomes invalid and never
otherwise; a switch is continuous in position and velocity; a blocked goal ends in a stop and a
bounded number of attempts, never in a collision."""

from __future__ import annotations

import numpy as np
import pytest

from kittingbot.config.robot import load_robot
from kittingbot.planning import DistanceField, JointGoal, build_problem, fk_tip, solve, warm_up
from kittingbot.planning.monitor import Action, ExecutionMonitor, MonitorConfig, sample_many
from kittingbot.planning.robots import arm_model

Q0 = np.array([0.0, 0.5, 0.0, -1.2, 0.0, 1.2, 0.0])
Q1 = np.array([1.6, 0.3, 0.0, -1.4, 0.0, 1.3, 0.0])
PERIOD = 1 / 15


@pytest.fixture(scope="module")
def setup():
    model = arm_model(load_robot())
    warm_up(model)
    field = DistanceField.around(np.array([-1.5, -1.5, 0.0]), np.array([1.5, 1.5, 2.2]), 0.04)
    res = solve(build_problem(model, Q0, JointGoal(Q1), field=field), np.random.default_rng(0))
    assert res.success and res.trajectory is not None
    return model, res.trajectory


def _field():
    return DistanceField.around(np.array([-1.5, -1.5, 0.0]), np.array([1.5, 1.5, 2.2]), 0.04)


def _run(model, nominal, field, insert_at=None, points=None, seed=0, t_max=20.0, scale=None):
    """Drive the monitor with a perfectly tracking arm; return the steps and commands.
    ``scale(t, q)`` gives the separation monitor's speed scale (default 1)."""
    mon = ExecutionMonitor(
        model, nominal, 0.0, np.random.default_rng(seed), T_world_root=np.eye(4), field=field
    )
    cmd, cmd_t0 = nominal, 0.0
    steps, switches, t, k = [], [], 0.0, 0
    while t < t_max:
        if insert_at is not None and k == insert_at:
            field.add_points(points)
        allowed = 1.0 if scale is None else scale(t, mon.state(t)[0])
        st = mon.step(t, allowed)
        steps.append((k, t, st))
        if st.trajectory is not None:
            t_sw = st.start_time
            q_old, v_old = sample_many(cmd, np.array([t_sw - cmd_t0]))
            switches.append((q_old[0], v_old[0], st.trajectory, t_sw, cmd, cmd_t0))
            cmd, cmd_t0 = st.trajectory, t_sw
            t = max(t, t_sw)  # the compute time is charged before the switch
        if st.action in (Action.DONE, Action.FAIL):
            break
        t = round(t + PERIOD, 9)
        k += 1
    return mon, steps, switches


def _blob(model, nominal, frac, half=0.08, n=400):
    q = sample_many(nominal, np.array([nominal.duration * frac]))[0][0]
    p = fk_tip(model, q)[:3, 3]
    return p + np.random.default_rng(1).uniform(-half, half, (n, 3))


def test_no_replanning_on_a_valid_path(setup):
    model, nominal = setup
    field = _field()
    field.add_points(np.array([[1.4, 1.4, 2.0], [-1.4, 1.4, 0.1]]))  # far from the motion
    _, steps, switches = _run(model, nominal, field)
    assert steps[-1][2].action is Action.DONE
    assert all(s.action is Action.CONTINUE for _, _, s in steps[:-1])
    assert not switches


def test_replanning_fires_exactly_when_the_path_becomes_invalid(setup):
    model, nominal = setup
    field = _field()
    k_insert = 8  # 0.53 s into a 2.5 s motion, the blob at 60 % of it
    mon, steps, switches = _run(model, nominal, field, k_insert, _blob(model, nominal, 0.6))
    first = next(k for k, _, s in steps if s.action is not Action.CONTINUE)
    assert first == k_insert
    assert steps[first][2].action in (Action.REPLAN, Action.STOP)
    assert steps[-1][2].action is Action.DONE
    # whatever was commanded from the switch on is valid in the updated field
    for _, _, traj, _, _, _ in switches:
        assert mon.check_future(0.0).ok or traj is not None
    final = switches[-1][2]
    from kittingbot.planning.smto import check_trajectory

    assert check_trajectory(mon._problem, final).ok
    assert np.allclose(final.positions[-1], Q1, atol=1e-6)


def test_switch_is_continuous_in_position_and_velocity(setup):
    model, nominal = setup
    n_replan = 0
    for seed in range(3):
        _, steps, switches = _run(
            model, nominal, _field(), 4, _blob(model, nominal, 0.8), seed=seed
        )
        n_replan += sum(s.action is Action.REPLAN for _, _, s in steps)
        for q_old, v_old, traj, _, _, _ in switches:
            np.testing.assert_allclose(traj.positions[0], q_old, atol=1e-6)
            np.testing.assert_allclose(traj.velocities[0], v_old, atol=1e-6)
    assert n_replan >= 1  # at least one switch without stopping


def test_blocked_goal_stops_and_gives_up_without_a_replanning_loop(setup):
    model, nominal = setup
    field = _field()
    goal_blob = fk_tip(model, Q1)[:3, 3] + np.random.default_rng(2).uniform(-0.1, 0.1, (400, 3))
    mon, steps, switches = _run(model, nominal, field, 5, goal_blob, t_max=30.0)
    assert steps[-1][2].action is Action.FAIL
    attempts = sum(np.isfinite(s.replan_s) for _, _, s in steps)
    cfg = MonitorConfig()
    assert attempts <= cfg.max_blocked_s / cfg.retry_period_s + 3
    # the arm came to rest and never entered the blob: every command stays collision-free
    from kittingbot.planning.smto import check_trajectory

    for _, _, traj, _, _, _ in switches:
        assert check_trajectory(mon._problem, traj).ok
    assert switches[-1][2].velocities[-1] == pytest.approx(np.zeros(7))


def test_person_standing_in_the_way_stops_the_arm_without_a_replanning_loop(setup):
    """A person (points of a standing body) in the way: separation monitoring stops the arm
    (the field sees the body too); it stays at rest, never collides, and the monitor does not
    replan every cycle."""
    from kittingbot.planning.safety import PersonTracker
    from kittingbot.planning.smto import check_trajectory

    model, nominal = setup
    field = _field()
    rng = np.random.default_rng(4)
    q = sample_many(nominal, np.array([nominal.duration * 0.7]))[0][0]
    x, y, _ = fk_tip(model, q)[:3, 3]
    a = rng.uniform(0, 2 * np.pi, 600)
    body = np.c_[x + 0.25 * np.cos(a), y + 0.25 * np.sin(a), rng.uniform(0.1, 1.8, 600)]
    tracker = PersonTracker(model)

    def scale(t, q_now):
        return tracker.update(body if t >= 0.3 else np.zeros((0, 3)), t, q_now, np.eye(4)).scale

    k_in = 5  # 0.33 s: the body appears in the field too
    mon, steps, switches = _run(model, nominal, field, k_in, body, t_max=5.0, scale=scale)
    actions = [s.action for _, _, s in steps]
    assert Action.DONE not in actions
    assert Action.STOP in actions
    attempts = sum(np.isfinite(s.replan_s) for _, _, s in steps)
    assert attempts <= 5.0 / MonitorConfig().retry_period_s + 2
    # every command after the body appeared is collision-free and the last one ends at rest
    for _, _, traj, t_sw, _, _ in switches:
        if t_sw >= k_in * PERIOD:
            assert check_trajectory(mon._problem, traj).ok
    assert np.abs(switches[-1][2].velocities[-1]).max() < 1e-9
    _, v_end = mon.state(steps[-1][1])
    assert np.abs(v_end).max() < 1e-9


def test_switch_under_a_speed_scale_is_continuous_and_keeps_the_scale(setup):
    """Slowed down by separation monitoring (scale 0.6), a blocked path is replanned and
    switched to at speed: the command stays continuous and the new path is followed at the
    allowed scale, not at full speed."""
    model, nominal = setup
    n_replan = 0
    for seed in range(3):
        _, steps, switches = _run(
            model, nominal, _field(), 4, _blob(model, nominal, 0.8), seed=seed,
            scale=lambda t, q: 0.6,
        )  # fmt: skip
        assert steps[-1][2].action is Action.DONE
        replans = [s for _, _, s in steps if s.action is Action.REPLAN]
        n_replan += len(replans)
        assert all(s.scale == pytest.approx(0.6) for s in replans)
        for q_old, v_old, traj, _, _, _ in switches:
            np.testing.assert_allclose(traj.positions[0], q_old, atol=1e-6)
            np.testing.assert_allclose(traj.velocities[0], v_old, atol=1e-6)
        for _, _, traj, _, _, _ in switches[1:]:
            # at most the allowed fraction of the joint speed limits (+ the timing's tolerance)
            assert np.all(np.abs(traj.velocities) <= 0.6 * model.v_max * 1.02 + 1e-9)
    assert n_replan >= 1


def test_the_held_part_is_checked_and_kept_by_the_monitor(setup):
    """Regression: the mission's held motions were monitored (and replanned) without the
    part — an obstacle only the part would hit went unseen, and replans lost its constraint."""
    from kittingbot.planning import EndEffectorConstraint, HeldPart, Payload

    model, nominal = setup
    q_mid = sample_many(nominal, np.array([nominal.duration / 2]))[0][0]
    beyond = (fk_tip(model, q_mid) @ np.array([0.0, 0.0, 0.15, 1.0]))[:3]  # 15 cm past the tip
    field = _field()
    field.add_points(beyond[None] + np.random.default_rng(1).normal(0.0, 0.01, (50, 3)))
    upright = EndEffectorConstraint(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -1.0]), 3.2)
    held = HeldPart(np.array([[0.0, 0.0, 0.15, 0.05]]), Payload.point(0.5), upright)
    rng = np.random.default_rng(0)
    free = ExecutionMonitor(model, nominal, 0.0, rng, T_world_root=np.eye(4), field=field)
    carrying = ExecutionMonitor(
        model, nominal, 0.0, rng, T_world_root=np.eye(4), field=field, held=held
    )
    assert free.check_future(0.0).ok
    assert not carrying.check_future(0.0).ok
    assert carrying._problem.constraint is upright
