"""The free-floating gripper: pose tracking, grip feedback, holding and dropping a support, pipe
grasps from the true centre line, and a small run of the ``grasp`` suite."""

from __future__ import annotations

import numpy as np
import pytest
from rich.console import Console

from kittingbot.assets.parts.cad import PIPE, SUPPORTS
from kittingbot.bench import grasp_suite
from kittingbot.config.robot import load_robot
from kittingbot.core.records import GripperState
from kittingbot.core.transforms import T_from_Rt, rot_x, rot_z
from kittingbot.sim.free_gripper import (
    FreeGripperWorld,
    GripStatus,
    classify_grip,
    pipe_centerline,
    pipe_grasp,
    support_grasp,
)

ROBOT = load_robot()

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def es1_world() -> FreeGripperWorld:
    return FreeGripperWorld.build("es1", seed=1)


def test_build_keeps_the_robot_gripper_names(es1_world: FreeGripperWorld) -> None:
    m = es1_world.model
    assert m.actuator("gripper").trntype == 3  # mjTRN_TENDON: the width tendon
    assert m.tendon("gripper_width").id >= 0 and m.eq("finger_coupling").id >= 0
    assert np.allclose(m.actuator_forcerange[m.actuator("gripper").id], (-80, 80))
    assert es1_world.settle_report.settled
    assert len(es1_world.parts) == 6
    s = es1_world.gripper_state()
    assert s.width == pytest.approx(ROBOT.gripper.stroke_m, abs=1e-6) and not s.commanded_closed


def test_follows_straight_segments_within_tolerance() -> None:
    w = FreeGripperWorld.build("es1", seed=2, count=1)
    T0 = w.T_world_tcp_target()
    goals = [
        T0 @ T_from_Rt(np.eye(3), np.array([0.10, -0.05, 0.0])),
        T0 @ T_from_Rt(rot_z(0.6) @ rot_x(0.3), np.array([0.0, 0.08, -0.05])),
        T0,
    ]
    for T in goals:
        start = w.T_world_tcp_target()[:3, 3].copy()
        r = w.move_tcp_to(T, speed=0.2, angular_speed=1.0)
        assert r.reached, r.reason
        assert r.position_error < 0.003 and r.rotation_error < 0.02
        dist = float(np.linalg.norm(T[:3, 3] - start))
        assert r.duration >= dist / 0.2  # the speed limit holds
        assert np.allclose(w.T_world_tcp_target(), T, atol=1e-9)


def test_classify_grip_from_width_and_force_only() -> None:
    held = classify_grip(GripperState(0.047, 79.0, True, 0.0), 80.0, 0.0, 0.0)
    assert held.status is GripStatus.HELD
    assert classify_grip(GripperState(0.001, 80.0, True, 0.0), 80.0, 0.0, 0.0).status is (
        GripStatus.LOST
    )
    weak = classify_grip(GripperState(0.047, 30.0, True, 0.0), 80.0, 0.0, 0.0)
    assert weak.status is GripStatus.LOST and "force" in weak.reason
    assert classify_grip(GripperState(0.05, 0.0, False, 0.0), 80.0, 0.0, 0.11).status is (
        GripStatus.OPEN
    )
    assert classify_grip(GripperState(0.05, 80.0, True, 0.0), 80.0, -0.3, 0.0).status is (
        GripStatus.MOVING
    )


def test_closing_on_nothing_is_lost() -> None:
    w = FreeGripperWorld.build("es1", seed=3, count=1)
    fb = w.close(40.0)
    assert fb.status is GripStatus.LOST and fb.width < 0.003


def test_grasp_lift_hold_and_drop_a_support() -> None:
    w = FreeGripperWorld.build("es1", seed=1)
    part = w.parts[3]
    g = support_grasp(w, part)
    spec = SUPPORTS["es1"]
    assert g.width == pytest.approx(spec.plate_thickness + spec.flange_length)
    w.open(g.width + 0.006)
    pre = g.T_world_tcp.copy()
    pre[:3, 3] -= 0.1 * g.T_world_tcp[:3, 2]
    w.move_tcp_to(pre, speed=0.3, pos_tol=0.01)
    assert w.move_tcp_to(g.T_world_tcp, speed=0.05, pos_tol=0.005).reached
    fb = w.close(ROBOT.gripper.max_force_n)
    assert fb.status is GripStatus.HELD
    assert fb.width == pytest.approx(g.width, abs=0.0015)  # pads on the plate back and flange edge
    assert fb.force == pytest.approx(ROBOT.gripper.max_force_n, rel=0.05)
    assert w.holds(part)
    z0 = w.T_world_body(part.body)[2, 3]
    up = w.T_world_tcp_target()
    up[2, 3] += 0.2
    w.move_tcp_to(up, speed=0.1, pos_tol=0.01)
    w.step(1.0)
    assert w.holds(part) and w.feedback().status is GripStatus.HELD
    assert w.T_world_body(part.body)[2, 3] - z0 == pytest.approx(0.2, abs=0.015)
    w.open(g.width + 0.03)
    w.step(0.5)
    assert not w.holds(part)
    assert w.feedback().status is GripStatus.OPEN
    assert w.T_world_body(part.body)[2, 3] < z0 + 0.1  # it fell back toward the container


def test_pipe_grasp_lies_on_the_true_centre_line() -> None:
    w = FreeGripperWorld.build("pipe", seed=0, count=2)
    pipe = w.pipes[0]
    c = pipe_centerline(w, pipe)
    assert c.shape == (len(pipe.segments) + 1, 3)
    length = float(np.linalg.norm(np.diff(c, axis=0), axis=1).sum())
    assert length == pytest.approx(PIPE.length, rel=0.02)
    g = pipe_grasp(w, pipe, PIPE.length / 2, "middle")
    root = w.T_world_body(pipe.body_name)[:3, 3]  # the pipe frame sits at the arc midpoint
    assert np.linalg.norm(g.T_world_tcp[:3, 3] - root - [0, 0, 0.012]) < 1e-3
    assert g.T_world_tcp[2, 2] == pytest.approx(-1.0)  # approach from the top
    seg = w.T_world_body(g.body)
    p = (seg @ np.append(g.point_in_part, 1.0))[:3]
    assert np.allclose(p, root, atol=1e-3)
    along = seg[:3, 0].copy()  # segment frames run along their capsule
    along[2] = 0.0
    assert abs(float(g.T_world_tcp[:3, 1] @ along)) < 1e-6 * np.linalg.norm(along) + 1e-9
    assert abs(g.T_world_tcp[2, 1]) < 1e-9  # closing horizontally across the hose


def test_small_suite_run_gives_sane_metrics() -> None:
    res = grasp_suite.run(2, seed=0, console=Console(quiet=True))
    m = res.metrics
    assert res.suite == "grasp" and res.n == 2
    for v in grasp_suite.VARIANTS:
        assert 0 <= m[f"support_hold_success_{v}"] <= 2
    for w in grasp_suite.PIPE_SITES:
        assert 0.0 <= m[f"pipe_hold_rate_{w}"] <= 1.0
    assert 0 < m["trial_wall_s_median"] <= m["trial_wall_s_max"] < 30.0
    assert m["support_hold_success_es1"] == 2  # ES1 is held from its slot
    failures = res.details["failures"]
    assert isinstance(failures, dict)
    assert all(f["reason"] and f["failure"] for fs in failures.values() for f in fs)


def test_same_seed_same_trial() -> None:
    a = grasp_suite.support_trial("es1", 4)
    b = grasp_suite.support_trial("es1", 4)
    assert a.held == b.held and a.failure is b.failure
    assert a.drift == b.drift and a.rotation == b.rotation and a.grip_width == b.grip_width
    c = grasp_suite.support_trial("es1", 5)
    assert c.grip_width != a.grip_width or c.drift != a.drift  # the seed changes the scene
