"""Segmentation and grasps on rendered, noisy wrist frames of the twin, executed in physics; the
box pose comes from the container detector on a wrist frame, as on the robot."""

from __future__ import annotations

import numpy as np
import pytest
from rich.console import Console

from kittingbot.bench import segmentation_suite as suite
from kittingbot.config.robot import load_robot
from kittingbot.core.rng import make_rng
from kittingbot.core.transforms import invert
from kittingbot.perception.grasps import GraspParams, paper_grasp, plan_grasps
from kittingbot.perception.observation import T_TCP_WRIST_CAM
from kittingbot.perception.segmentation import SegmentKind, segment_content
from kittingbot.sim.free_gripper import FreeGripperWorld, showcase_insert
from kittingbot.sim.wrist_views import WristCamera, place_tcp

GRASPS = GraspParams(stroke=load_robot().gripper.stroke_m)
"""Grasp settings for the default robot's gripper."""

pytestmark = pytest.mark.integration


def test_wrist_camera_offset_matches_the_mjcf() -> None:
    world = FreeGripperWorld.build("es1", seed=0, count=1)
    T = world.T_world_box @ np.diag([1.0, -1.0, -1.0, 1.0])
    T[2, 3] += 0.3
    with WristCamera(world) as camera:
        view = camera.capture(T, make_rng(0))
        assert np.allclose(world.T_world_tcp(), T, atol=1e-9)  # placed at rest, exactly
        assert np.allclose(invert(T) @ camera.T_world_cam(), T_TCP_WRIST_CAM, atol=1e-6)
    assert np.allclose(view.frame.T_world_cam, T @ T_TCP_WRIST_CAM, atol=1e-6)
    assert set(view.masks) == {p.body for p in world.parts}
    place_tcp(world, world.T_world_tcp())  # idempotent
    assert np.allclose(world.T_world_tcp(), T, atol=1e-9)


def _observe(world: FreeGripperWorld, seed: int) -> suite.Observation:
    with WristCamera(world) as camera:
        ob = suite.observe(world, camera, make_rng(seed))
    assert not ob.failure, ob.failure
    # the detected box pose, not the truth, and close to it
    assert ob.position_error < 0.003 and ob.rotation_error < np.deg2rad(0.5)
    return ob


@pytest.mark.parametrize("kind, seed, count", [("es1", 3, 4), ("es2", 4, 5)])
def test_supports_segmented_and_held(kind: str, seed: int, count: int) -> None:
    world = FreeGripperWorld.build(kind, seed, count=count)
    ob = _observe(world, seed)
    seg = segment_content(
        ob.view.frame, ob.T_world_box, world.container, SegmentKind.SUPPORT, showcase_insert(kind)
    )
    visible, found, fp, owners = suite.score_segments(seg, ob.view.masks)
    assert visible == count and found == count and fp == 0
    plan = plan_grasps(seg, GRASPS)
    assert plan.ok
    trial = suite.execute(world, plan.grasps[0], owners[plan.grasps[0].segment], seed)
    assert trial is not None and trial.held, trial


def test_pipe_pile_top_grasp_held() -> None:
    world = FreeGripperWorld.build("pipe", 5, count=3)
    ob = _observe(world, 5)
    seg = segment_content(ob.view.frame, ob.T_world_box, world.container, SegmentKind.PIPE)
    visible, found, fp, owners = suite.score_segments(seg, ob.view.masks)
    assert found == visible >= 2 and fp == 0
    plan = plan_grasps(seg, GRASPS)
    assert plan.ok and paper_grasp(seg, GRASPS).ok
    trial = suite.execute(world, plan.grasps[0], owners[plan.grasps[0].segment], 5)
    assert trial is not None and trial.held, trial


@pytest.mark.slow
def test_suite_small_run() -> None:
    result = suite.run(3, 0, Console(quiet=True))
    m = result.metrics
    assert result.suite == "segmentation" and result.n == 3
    for key in (
        "segmentation_precision",
        "segmentation_recall",
        "support_grasp_success_rate",
        "pipe_grasp_success_rate",
        "pipe_grasp_success_rate_top1_unranked",
    ):
        assert 0.0 <= m[key] <= 1.0
    assert m["time_ms_median"] > 0 and m["box_detected_rate"] == 1.0
    assert m["box_position_error_mm_max"] < 3.0


def test_prior_box_pose_is_off_by_at_most_the_stated_error() -> None:
    T_true = FreeGripperWorld.build("es1", seed=2, count=1).T_world_box
    for k in range(20):
        T = suite.prior_box_pose(T_true, make_rng(k))
        assert np.all(np.abs(T[:2, 3] - T_true[:2, 3]) <= suite.PRIOR_POSITION_ERROR + 1e-12)
        assert T[2, 3] == pytest.approx(T_true[2, 3])
        yaw = np.arctan2(T[1, 0], T[0, 0]) - np.arctan2(T_true[1, 0], T_true[0, 0])
        assert abs(yaw) <= suite.PRIOR_YAW_ERROR + 1e-12
    assert np.array_equal(suite.prior_box_pose(T_true, make_rng(19)), T)  # seeded
    assert not np.allclose(suite.prior_box_pose(T_true, make_rng(4)), T_true)
