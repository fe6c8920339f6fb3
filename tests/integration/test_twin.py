"""The twin against truth: cameras reproject, determinism, NaN commands, state round-trips."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from kittingbot.config import list_builtin_scenarios, load_scenario
from kittingbot.config.robot import load_robot
from kittingbot.core.errors import SimulationError
from kittingbot.core.records import JointTrajectory
from kittingbot.core.transforms import invert, transform_points
from kittingbot.sim.simulation import Simulation
from kittingbot.sim.world import build_world

CAMERAS = tuple(c.name for c in load_robot().cameras)

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("name", list_builtin_scenarios())
def test_every_scenario_builds_steps_and_renders(name: str) -> None:
    world = build_world(load_scenario(name), seed=1)
    assert all(r.settled for r in world.settle_reports), world.settle_reports
    sim = Simulation(world, seed=1)
    sim.step(0.5)
    for cam in CAMERAS:
        frame = sim.rgbd(cam)
        assert frame.color.shape == (480, 640, 3)
        # the wrist camera (D405, 7–100 cm) sees little from the home pose; the PTSS sees the room
        assert np.isfinite(frame.depth).mean() > (0.3 if cam == "ptss_rgbd" else 0.01)
    scans = sim.laser_scans()
    assert len(scans) == 2 and all(np.isfinite(s.ranges).mean() > 0.5 for s in scans)
    sim.close()


def test_depth_matches_ray_casting(showcase_world) -> None:
    """Rendered depth at pixel (u, v) equals a ray cast through that pixel's centre (< 2 mm)."""
    sim = Simulation(showcase_world, seed=0, noise=False)
    sim.ptu.set_target(np.array([0.0, np.deg2rad(20.0)]))
    sim.step(1.0)
    for cam in CAMERAS:
        frame = sim.rgbd(cam)
        info = frame.info
        rng = np.random.default_rng(0)
        checked = 0
        for _ in range(3000):
            u, v = int(rng.integers(5, info.width - 5)), int(rng.integers(5, info.height - 5))
            z = frame.depth[v, u]
            patch = frame.depth[v - 2 : v + 3, u - 2 : u + 3]
            if not np.isfinite(z) or np.nanmax(patch) - np.nanmin(patch) > 0.01:
                continue  # skip holes and depth edges
            d_cam = np.array([(u - info.cx) / info.fx, (v - info.cy) / info.fy, 1.0])
            d_world = frame.T_world_cam[:3, :3] @ (d_cam / np.linalg.norm(d_cam))
            geomid = np.zeros(1, np.int32)
            cam_body = int(sim.model.cam_bodyid[sim.model.camera(cam).id])
            dist = mujoco.mj_ray(
                sim.model,
                sim.data,
                frame.T_world_cam[:3, 3],
                d_world,
                np.array([1, 1, 1, 0, 0, 0], np.uint8),
                1,
                cam_body,
                geomid,
            )
            assert dist > 0
            z_ray = dist / np.linalg.norm(d_cam)
            assert abs(z_ray - z) < 0.002 + 0.002 * z, (cam, u, v, z, z_ray)
            checked += 1
            if checked == 100:
                break
        assert checked >= 30, (cam, checked)
    sim.close()


def test_point_reprojects_within_a_pixel(showcase_world) -> None:
    """A sphere's centre projects onto the centroid of its rendered silhouette (≤ 1 px).

    The PTSS pans until the walking worker's head is in view."""
    sim = Simulation(showcase_world, seed=0, noise=False)
    head = sim.model.geom("worker_walker_head")
    for _ in range(30):  # track the head with the pan axis until it is well inside the image
        frame = sim.rgbd("ptss_rgbd")
        p_world = sim.data.geom_xpos[head.id].copy()
        p_cam = transform_points(invert(frame.T_world_cam), p_world[None])[0]
        uv = frame.info.project(p_cam[None])[0]
        if p_cam[2] > 0 and 100 < uv[0] < 540 and 20 < uv[1] < 460:
            break
        bearing = np.arctan2(p_cam[0], p_cam[2])  # + = right of the optical axis
        sim.ptu.set_target(np.array([sim.ptu.target[0] - bearing, 0.0]))
        sim.step(0.2)
    else:
        pytest.fail("the walker's head never came into the PTSS view")
    ids = sim.render_clean("ptss_rgbd", segmentation=True).object_id
    assert ids is not None
    vs, us = np.nonzero(ids == head.id)
    assert us.size > 20
    assert np.hypot(us.mean() - uv[0], vs.mean() - uv[1]) <= 1.0
    sim.close()


def test_same_seed_same_frames(showcase_world) -> None:
    frames = []
    for _ in range(2):
        sim = Simulation(showcase_world, seed=7)
        sim.step(0.3)
        frames.append((sim.rgbd("ptss_rgbd"), sim.laser_scans()[0], sim.odometry()))
        sim.close()
    (a, sa, oa), (b, sb, ob) = frames
    assert np.array_equal(a.color, b.color)
    assert np.array_equal(a.depth, b.depth, equal_nan=True)
    assert np.array_equal(sa.ranges, sb.ranges, equal_nan=True)
    assert np.array_equal(oa.pose, ob.pose)
    other = Simulation(showcase_world, seed=8)
    other.step(0.3)
    assert not np.array_equal(other.rgbd("ptss_rgbd").depth, a.depth, equal_nan=True)
    other.close()


def test_nan_commands_raise(showcase_world) -> None:
    sim = Simulation(showcase_world, seed=0)
    with pytest.raises(SimulationError):
        sim.base.set_command(np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(SimulationError):
        sim.arm.hold(np.full(7, np.nan))
    with pytest.raises(SimulationError):
        sim.gripper.set_target(np.array([np.inf]))
    n = 5
    traj = JointTrajectory(
        sim.arm.joints, np.linspace(0, 1, n), np.full((n, 7), np.nan), np.zeros((n, 7))
    )
    with pytest.raises(SimulationError):
        sim.arm.follow(traj, sim.time)


def test_state_round_trip(showcase_world) -> None:
    sim = Simulation(showcase_world, seed=0, noise=False)
    sim.base.set_command(np.array([0.2, 0.1, 0.0]))
    sim.step(0.2)
    state = sim.save_state()
    sim.step(0.3)
    after = sim.data.qpos.copy()
    sim.restore_state(state)
    sim.step(0.3)
    assert np.allclose(sim.data.qpos, after, atol=1e-9)


def test_base_tracks_velocity_within_limits(showcase_world) -> None:
    sim = Simulation(showcase_world, seed=0, noise=False)
    start = sim.true_base_pose()
    sim.base.set_command(np.array([0.5, 0.0, 0.0]))  # forward in the body frame
    sim.step(0.2)
    accel = sim.base.base.max_accel_mps2
    assert np.linalg.norm(sim.base.twist[:2]) == pytest.approx(accel * 0.2, abs=1e-9)
    sim.step(2.0)
    end = sim.true_base_pose()
    heading = np.array([np.cos(start[2]), np.sin(start[2])])
    travelled = float((end[:2] - start[:2]) @ heading)
    assert 0.7 < travelled < 1.2  # ≈ 0.5 m/s for 2.2 s minus the ramp
    assert abs(end[2] - start[2]) < 0.01


def test_sim_robot_is_a_robot_interface(showcase_world) -> None:
    from kittingbot.execution import RobotInterface
    from kittingbot.execution.sim_robot import SimRobot

    robot = SimRobot(Simulation(showcase_world, seed=0))
    assert isinstance(robot, RobotInterface)
    robot.command_gripper(0.0, force=40.0)
    robot.wait(0.5)
    assert robot.now() == pytest.approx(0.5)
    assert robot.gripper_state().width < 0.01  # nothing between the fingers: closes fully
    with pytest.raises(SimulationError):
        robot.command_gripper(0.05, force=500.0)


def test_the_gripper_starts_open(showcase_world) -> None:
    """Regression: the fingers used to start closed (width 0) until the first control tick."""

    sim = Simulation(showcase_world, seed=0, noise=False)
    assert sim.gripper_state().width == pytest.approx(sim.robot.gripper.stroke_m, abs=1e-3)
    sim.step(0.5)
    assert sim.gripper_state().width == pytest.approx(sim.robot.gripper.stroke_m, abs=1e-3)


def test_sim_robot_frames_carry_the_robots_estimate_not_the_truth(showcase_world) -> None:
    """Frames from the RobotInterface are posed by odometry + kinematics: after driving with
    drifting odometry their T_world_cam is off from the truth by exactly the odometry error."""
    from kittingbot.core.transforms import invert, se2_to_T
    from kittingbot.execution.sim_robot import SimRobot

    sim = Simulation(showcase_world, seed=3, noise=True)
    robot = SimRobot(sim)
    robot.command_base_velocity(np.array([0.4, 0.1, 0.2]))
    robot.wait(3.0)
    robot.command_base_velocity(np.zeros(3))
    robot.wait(1.0)
    frame = robot.rgbd("ptss_rgbd")
    T_true = sim.T_world_camera("ptss_rgbd")
    T_err = se2_to_T(*robot.odometry().pose) @ invert(sim.T_world_base())
    assert np.linalg.norm(T_err[:3, 3]) > 1e-4  # odometry really drifted
    assert np.allclose(frame.T_world_cam, T_err @ T_true, atol=1e-9)


def test_a_dropped_renderer_does_not_corrupt_another(showcase_world) -> None:
    """Regression: an unclosed Simulation's GL context freed by the garbage collector while
    another renderer's context was current broke that other renderer's images."""
    import gc

    other = build_world(load_scenario("compact"), seed=0)  # another model: other GL objects
    keep = Simulation(other, seed=0, noise=False)
    before = keep.rgbd("ptss_rgbd").color
    dropped = Simulation(showcase_world, seed=1, noise=False)
    dropped.rgbd("wrist_rgbd")
    keep.rgbd("ptss_rgbd")  # make the kept renderer's context current
    del dropped
    gc.collect()
    assert np.array_equal(keep.rgbd("ptss_rgbd").color, before)
    keep.close()
