"""SMTO behaviour on the test arms (no MuJoCo): valid plans around obstacles, typed failures,
monotone accepted costs, determinism, limits and path constraints along the timed trajectory."""

from __future__ import annotations

import itertools
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from kittingbot.core.transforms import T_from_Rt
from kittingbot.planning.collision import primitive_distances
from kittingbot.planning.distance_field import DistanceField
from kittingbot.planning.kinematics import fk_tip, sphere_centers
from kittingbot.planning.records import (
    EndEffectorConstraint,
    HeldPart,
    JointGoal,
    PlanStatus,
    PoseGoal,
    SMTOConfig,
)
from kittingbot.planning.robot_model import PRIM_BOX, JointLimits, Primitives, load_mjcf
from kittingbot.planning.smto import build_problem, check_trajectory, solve, warm_up
from kittingbot.planning.trajectory import densify

DATA = Path(__file__).parent / "data"
T_WORLD_PEDESTAL = T_from_Rt(np.eye(3), np.array([0.1, -0.2, 0.3]))
Q_A = np.array([1.0, 0.6, 0.0, -1.2, 0.0, 1.0, 0.0])
Q_B = np.array([-1.0, 0.6, 0.0, -1.2, 0.0, 1.0, 0.0])


# iteration limits bound the work; no wall-clock budget, so results do not depend on the load
CFG = SMTOConfig(time_budget_s=60.0)


def _build(*args, **kwargs):
    return build_problem(*args, config=CFG, **kwargs)


@pytest.fixture(scope="module")
def arm7():
    limits = {
        f"j{i}": JointLimits(v, 2 * v)
        for i, v in zip(range(1, 8), np.radians([85, 85, 100, 75, 130, 135, 135]), strict=True)
    }
    m = load_mjcf(DATA / "arm7.xml", "pedestal", "tcp", limits=limits)
    warm_up(m)
    return m


@pytest.fixture(scope="module")
def wall(arm7):
    pa = fk_tip(arm7, Q_A, T_WORLD_PEDESTAL)[:3, 3]
    pb = fk_tip(arm7, Q_B, T_WORLD_PEDESTAL)[:3, 3]
    T = T_from_Rt(np.eye(3), (pa + pb) / 2 + np.array([0.05, 0.0, 0.0]))
    return Primitives(np.array([PRIM_BOX]), T[None], np.array([[0.15, 0.02, 0.25]]), ("wall",))


def _clearance_independent(model, problem, q, obstacles):
    """Smallest sphere clearance to the obstacles and to the robot's static shapes (those the
    model checks each sphere against), computed without the planner's kernel: sphere centres
    from FK, distances from the analytic primitives."""
    T = problem.scene.T_world_root
    c = sphere_centers(model, q, T).reshape(-1, 3)  # (M·S, 3)
    S = model.n_spheres
    r = np.tile(model.sphere_radius, q.shape[0])
    d = primitive_distances(obstacles, c).min(axis=1) - r
    if len(model.static):
        ds = primitive_distances(model.static.transformed(T), c)
        ds = np.where(np.tile(model.static_mask, (q.shape[0], 1)), ds, np.inf)
        d = np.minimum(d, ds.min(axis=1) - r)
    assert d.shape == (q.shape[0] * S,)
    return float(d.min())


def test_plan_around_a_wall_is_collision_free(arm7, wall):
    pb = _build(arm7, Q_A, JointGoal(Q_B), T_world_root=T_WORLD_PEDESTAL, obstacles=wall)
    line = np.linspace(Q_A, Q_B, 50)
    assert _clearance_independent(arm7, pb, line, wall) < -0.05  # the straight line hits it
    res = solve(pb, np.random.default_rng(0))
    assert res.status is PlanStatus.SUCCESS, res.reason
    traj = res.trajectory
    assert traj is not None
    np.testing.assert_allclose(traj.positions[0], Q_A, atol=1e-12)
    np.testing.assert_allclose(traj.positions[-1], Q_B, atol=1e-12)
    _, q = densify(traj, 0.005)
    assert _clearance_independent(arm7, pb, q, wall) >= 0.0
    assert check_trajectory(pb, traj, max_step=0.002).ok
    # velocity and acceleration limits at every knot
    assert np.all(np.abs(traj.velocities) <= arm7.v_max + 1e-9)
    assert np.all(np.abs(traj.accelerations) <= arm7.a_max + 1e-9)
    assert np.all(np.diff(traj.times) > 0)


def test_accepted_iterations_never_raise_the_cost(arm7, wall):
    pb = _build(arm7, Q_A, JointGoal(Q_B), T_world_root=T_WORLD_PEDESTAL, obstacles=wall)
    for seed in range(3):
        res = solve(pb, np.random.default_rng(seed))
        h, ph = np.array(res.cost_history), np.array(res.phase_history)
        assert len(h) == sum(res.iterations) + 1
        # segments of constant phase between restarts: the accepted cost never rises
        cuts = sorted({0, len(h), *res.restarts, *np.flatnonzero(np.diff(ph) != 0) + 1})
        for a, b in itertools.pairwise(cuts):
            assert np.all(np.diff(h[a:b]) <= 0.0)
        assert res.success


def test_same_seed_same_plan(arm7, wall):
    pb = _build(arm7, Q_A, JointGoal(Q_B), T_world_root=T_WORLD_PEDESTAL, obstacles=wall)
    a, b = solve(pb, np.random.default_rng(7)), solve(pb, np.random.default_rng(7))
    c = solve(pb, np.random.default_rng(8))
    np.testing.assert_array_equal(a.keyframes, b.keyframes)
    assert a.cost_history == b.cost_history
    assert not np.array_equal(a.keyframes, c.keyframes)


def test_start_equals_goal_is_trivial(arm7):
    pb = _build(arm7, Q_A, JointGoal(Q_A.copy()), T_world_root=T_WORLD_PEDESTAL)
    res = solve(pb, np.random.default_rng(0))
    assert res.success and res.trajectory is not None
    assert res.trajectory.duration == 0.0 and res.iterations == (0, 0)
    np.testing.assert_array_equal(res.trajectory.positions, Q_A[None])


def test_unreachable_goals_fail_typed_and_fast(arm7, wall):
    rng = np.random.default_rng(0)
    far = T_from_Rt(np.eye(3), np.array([2.5, 0.0, 0.8]))
    t = time.perf_counter()
    res = solve(_build(arm7, Q_A, PoseGoal(far), rng, T_world_root=T_WORLD_PEDESTAL), rng)
    assert res.status is PlanStatus.GOAL_UNREACHABLE and "IK" in res.reason
    assert time.perf_counter() - t < 1.0
    # a goal configuration inside the wall
    inside = wall.T_frame_prim[0][:3, 3]
    T_in = fk_tip(arm7, Q_A, T_WORLD_PEDESTAL)
    T_in[:3, 3] = inside
    res = solve(
        _build(arm7, Q_A, PoseGoal(T_in), rng, T_world_root=T_WORLD_PEDESTAL, obstacles=wall),
        rng,
    )
    assert res.status in (PlanStatus.GOAL_IN_COLLISION, PlanStatus.GOAL_UNREACHABLE)
    assert res.reason and res.trajectory is None
    # a joint goal behind the wall's position, start inside an obstacle
    box = Primitives(
        np.array([PRIM_BOX]),
        fk_tip(arm7, Q_B, T_WORLD_PEDESTAL)[None],
        np.array([[0.1, 0.1, 0.1]]),
        ("b",),
    )
    res = solve(
        _build(arm7, Q_A, JointGoal(Q_B), T_world_root=T_WORLD_PEDESTAL, obstacles=box), rng
    )
    assert res.status is PlanStatus.GOAL_IN_COLLISION
    res = solve(
        _build(arm7, Q_B, JointGoal(Q_A), T_world_root=T_WORLD_PEDESTAL, obstacles=box), rng
    )
    assert res.status is PlanStatus.START_IN_COLLISION
    bad = Q_A.copy()
    bad[1] = 3.0
    res = solve(_build(arm7, bad, JointGoal(Q_B), T_world_root=T_WORLD_PEDESTAL), rng)
    assert res.status is PlanStatus.INVALID_INPUT and "limits" in res.reason


def test_a_pose_goal_keeps_only_the_configurations_its_accept_test_keeps(arm7):
    rng = np.random.default_rng(0)
    T_goal = fk_tip(arm7, Q_B, T_WORLD_PEDESTAL)
    pb = _build(
        arm7, Q_A, PoseGoal(T_goal, accept=lambda q: "" if q[0] > 0 else "joint 1 ≤ 0"), rng,
        T_world_root=T_WORLD_PEDESTAL,
    )  # fmt: skip
    assert pb.goal_status is PlanStatus.SUCCESS and pb.q_goal[0] > 0  # not Q_B itself
    np.testing.assert_allclose(fk_tip(arm7, pb.q_goal, T_WORLD_PEDESTAL), T_goal, atol=1e-3)
    pb = _build(
        arm7, Q_A, PoseGoal(T_goal, accept=lambda q: "no straight line"), rng,
        T_world_root=T_WORLD_PEDESTAL,
    )  # fmt: skip
    assert pb.goal_status is PlanStatus.GOAL_UNREACHABLE and "no straight line" in pb.goal_reason


def test_pose_goal_keeps_the_part_upright_along_the_path(arm7, wall):
    # the tool z axis points down at the start; keep it within 0.25 rad of down all the way
    q0 = np.array([0.9, 0.5, 0.0, -1.4, 0.0, 1.24, 0.0])
    T0 = fk_tip(arm7, q0, T_WORLD_PEDESTAL)
    T_goal = T0.copy()
    T_goal[1, 3] += 0.6
    T_goal[0, 3] -= 0.1
    cons = EndEffectorConstraint(
        axis_tip=np.array([0.0, 0.0, 1.0]), axis_world=T0[:3, 2], max_angle=0.25
    )
    rng = np.random.default_rng(3)
    pb = _build(arm7, q0, PoseGoal(T_goal), rng, T_world_root=T_WORLD_PEDESTAL, constraint=cons)
    assert pb.goal_status is PlanStatus.SUCCESS, pb.goal_reason
    res = solve(pb, rng)
    assert res.success, res.reason
    assert res.trajectory is not None
    _, q = densify(res.trajectory, 0.005)
    z = fk_tip(arm7, q, T_WORLD_PEDESTAL)[:, :3, 2]
    ang = np.arccos(np.clip(z @ T0[:3, 2], -1, 1))
    assert ang.max() <= 0.25 + 1e-6
    np.testing.assert_allclose(
        fk_tip(arm7, q[-1], T_WORLD_PEDESTAL)[:3, 3], T_goal[:3, 3], atol=1e-4
    )


def test_a_six_dof_arm_plans_around_sensed_points():
    m = load_mjcf(DATA / "arm6.xml", "mount", "tcp")
    qa = np.array([0.8, -1.2, 1.5, -1.9, -1.57, 0.0])
    qb = np.array([-0.8, -1.2, 1.5, -1.9, -1.57, 0.0])
    pa, pb_ = fk_tip(m, qa)[:3, 3], fk_tip(m, qb)[:3, 3]
    # a post between the two tip positions, seen as a point cloud
    c = (pa + pb_) / 2
    rng = np.random.default_rng(0)
    zs = rng.uniform(0.0, c[2] + 0.3, 4000)
    ang = rng.uniform(0, 2 * np.pi, 4000)
    pts = np.stack([c[0] + 0.05 * np.cos(ang), c[1] + 0.05 * np.sin(ang), zs], axis=1)
    field = DistanceField.around(c - 1.0, c + 1.0, 0.03, 0.3)
    field.add_points(pts)
    pb = _build(m, qa, JointGoal(qb), field=field)
    res = solve(pb, np.random.default_rng(1))
    assert res.success, res.reason
    _, q = densify(res.trajectory, 0.005)  # type: ignore[arg-type]
    centers = sphere_centers(m, q)
    d, _ = cKDTree(pts).query(centers.reshape(-1, 3))  # exact distance to the sensed points
    assert np.all(d.reshape(centers.shape[:2]) - m.sphere_radius >= 0.0)


def test_planning_time_after_warm_up(arm7, wall):
    """Prints SMTO timings (default config) on a few wall problems after JIT warm-up: wall clock
    and CPU time of this process (the machine may be shared)."""
    rng = np.random.default_rng(11)
    wall_ms, cpu_ms, ok = [], [], 0
    for _ in range(12):
        qa = Q_A + rng.uniform(-0.2, 0.2, 7)
        qb = Q_B + rng.uniform(-0.2, 0.2, 7)
        pb = build_problem(arm7, qa, JointGoal(qb), T_world_root=T_WORLD_PEDESTAL, obstacles=wall)
        res = solve(pb, rng)
        ok += res.success
        wall_ms.append(res.time_total_s * 1e3)
        cpu_ms.append(res.cpu_time_s * 1e3)
    print(
        f"\nSMTO wall problems: {ok}/12 solved; wall median {np.median(wall_ms):.1f} ms, p95 "
        f"{np.percentile(wall_ms, 95):.1f} ms; CPU median {np.median(cpu_ms):.1f} ms, p95 "
        f"{np.percentile(cpu_ms, 95):.1f} ms"
    )
    assert ok >= 11


def test_kmr_iiwa_plans_container_to_kit_box_keeping_the_part_upright():
    from kittingbot.config.robot import load_robot
    from kittingbot.core.transforms import rot_x, se2_to_T

    ROBOT_XML = load_robot().model_path
    if not ROBOT_XML.exists():
        pytest.skip("kmr_iiwa.xml does not exist yet")
    from kittingbot.config.robot import load_robot
    from kittingbot.planning.robots import arm_model

    m = arm_model(load_robot())
    T_wb = se2_to_T(1.0, 0.5, 0.3)

    def box(c, h):
        return (T_wb @ T_from_Rt(np.eye(3), np.array(c)))[None], np.array([h], float)

    parts = [box([0.95, 0.0, 0.375], [0.3, 0.6, 0.375])]  # table in front of the robot
    for c, h in (
        ([1.14, 0.1, 0.82], [0.01, 0.15, 0.07]),
        ([0.76, 0.1, 0.82], [0.01, 0.15, 0.07]),
        ([0.95, 0.24, 0.82], [0.2, 0.01, 0.07]),
        ([0.95, -0.04, 0.82], [0.2, 0.01, 0.07]),
    ):
        parts.append(box(c, h))  # a container's walls
    obs = Primitives(
        np.full(5, PRIM_BOX),
        np.concatenate([p[0] for p in parts]),
        np.concatenate([p[1] for p in parts]),
        tuple("tabcd"),
    )
    down = rot_x(np.pi)
    q_obs = np.array([0.0, -0.5, 0.0, 1.7, 0.0, -0.9, 0.0])
    rng = np.random.default_rng(0)
    pre = T_wb @ T_from_Rt(down, np.array([0.95, 0.1, 1.05]))
    r1 = solve(_build(m, q_obs, PoseGoal(pre), rng, T_world_root=T_wb, obstacles=obs), rng)
    assert r1.success, r1.reason
    up = EndEffectorConstraint(
        axis_tip=np.array([0.0, 0.0, 1.0]), axis_world=np.array([0.0, 0.0, -1.0]), max_angle=0.3
    )
    above_kit = T_wb @ T_from_Rt(down, np.array([-0.19, 0.0, 1.08]))
    pb = _build(
        m, r1.q_goal, PoseGoal(above_kit), rng, T_world_root=T_wb, obstacles=obs, constraint=up
    )
    r2 = solve(pb, rng)
    assert r2.success, r2.reason
    for res in (r1, r2):
        _, q = densify(res.trajectory, 0.005)  # type: ignore[arg-type]
        assert _clearance_independent(m, pb, q, obs) >= 0.0
    _, q = densify(r2.trajectory, 0.005)  # type: ignore[arg-type]
    z = fk_tip(m, q, T_wb)[:, :3, 2]
    assert np.arccos(np.clip(z @ np.array([0.0, 0.0, -1.0]), -1, 1)).max() <= 0.3 + 1e-6


def test_held_part_spheres_count_as_robot_geometry(arm7):
    # a box just below the tip at the goal: free for the bare gripper, hit by a held part
    T_goal = fk_tip(arm7, Q_B, T_WORLD_PEDESTAL)
    T_box = T_goal.copy()
    T_box[:3, 3] = T_goal[:3, :3] @ np.array([0.0, 0.0, 0.16]) + T_goal[:3, 3]
    box = Primitives(np.array([PRIM_BOX]), T_box[None], np.array([[0.05, 0.05, 0.05]]), ("b",))
    free = solve(
        _build(arm7, Q_A, JointGoal(Q_B), T_world_root=T_WORLD_PEDESTAL, obstacles=box),
        np.random.default_rng(0),
    )
    assert free.success, free.reason
    held = np.array([[0.0, 0.0, 0.06, 0.05]])  # a part of radius 5 cm held 6 cm past the TCP
    res = solve(
        _build(
            arm7,
            Q_A,
            JointGoal(Q_B),
            T_world_root=T_WORLD_PEDESTAL,
            obstacles=box,
            attached_spheres_tip=held,
        ),
        np.random.default_rng(0),
    )
    assert res.status is PlanStatus.GOAL_IN_COLLISION


def test_a_held_part_packs_its_spheres_payload_and_constraint(arm7):
    from kittingbot.planning.dynamics import Payload

    spheres, payload = np.array([[0.0, 0.0, 0.06, 0.05]]), Payload.point(0.6)
    up = EndEffectorConstraint(axis_tip=np.array([0.0, 0.0, 1.0]),
                               axis_world=np.array([0.0, 0.0, -1.0]), max_angle=0.5)  # fmt: skip
    one = build_problem(arm7, Q_A, JointGoal(Q_B), held=HeldPart(spheres, payload, up))
    three = build_problem(
        arm7, Q_A, JointGoal(Q_B), constraint=up, payload=payload, attached_spheres_tip=spheres
    )
    assert one.constraint is up and three.constraint is up
    np.testing.assert_array_equal(one.scene.radii, three.scene.radii)
    np.testing.assert_array_equal(one.scene.sphere_pos, three.scene.sphere_pos)
    np.testing.assert_array_equal(one.inertia.mass, three.inertia.mass)
    assert one.scene.radii.size > build_problem(arm7, Q_A, JointGoal(Q_B)).scene.radii.size
    with pytest.raises(ValueError, match="not both"):
        build_problem(arm7, Q_A, JointGoal(Q_B), held=HeldPart(spheres, payload), payload=payload)


def test_new_sensor_points_invalidate_a_plan_through_them(arm7):
    field = DistanceField.around(np.array([-1.0, -1.5, 0.0]), np.array([1.0, 1.0, 2.0]), 0.03)
    pb = _build(arm7, Q_A, JointGoal(Q_B), T_world_root=T_WORLD_PEDESTAL, field=field)
    res = solve(pb, np.random.default_rng(0))
    assert res.success and res.trajectory is not None
    assert check_trajectory(pb, res.trajectory).ok
    # a person's arm appears across the path: the same problem (same field) now rejects it
    mid = fk_tip(arm7, res.trajectory.sample(res.trajectory.duration / 2)[0], T_WORLD_PEDESTAL)
    pts = mid[:3, 3] + np.random.default_rng(1).normal(0.0, 0.04, (500, 3))
    assert field.add_points(pts) > 0
    rep = check_trajectory(pb, res.trajectory)
    assert not rep.ok and "collision" in rep.reason


def test_every_cost_component_is_normalized(arm7, wall):
    from kittingbot.planning.smto import _Evaluator, make_costs
    from kittingbot.planning.trajectory import spline_operators

    cons = EndEffectorConstraint(
        axis_tip=np.array([0.0, 0.0, 1.0]), axis_world=np.array([0.0, 0.0, -1.0]), max_angle=0.2
    )
    pb = _build(
        arm7, Q_A, JointGoal(Q_B), T_world_root=T_WORLD_PEDESTAL, obstacles=wall, constraint=cons
    )
    rng = np.random.default_rng(0)
    # from the straight line to far off it (0.02 … 1 rad of noise)
    sigma = np.geomspace(0.02, 1.0, 20)[:, None, None]
    theta = np.linspace(Q_A, Q_B, CFG.n_keyframes)[None] + sigma * rng.normal(
        size=(20, CFG.n_keyframes, 7)
    )
    theta[:, [0, -1]] = Q_A, Q_B
    _, B, _, _ = spline_operators(CFG.n_keyframes, CFG.samples_per_segment)
    batch = _Evaluator(pb, 2000).rollouts(theta, B, CFG.samples_per_segment)
    _, full = make_costs(pb)
    assert {t.name for t in full} == {
        "obstacle",
        "joint_limits",
        "constraint",
        "duration",
        "torque",
    }
    for term in full:
        c = term(batch)
        assert c.shape == (20, CFG.n_keyframes - 1)
        assert np.all((c >= 0.0) & (c <= 1.0)), term.name
        assert np.ptp(c) > 0, term.name  # informative on these random rollouts
