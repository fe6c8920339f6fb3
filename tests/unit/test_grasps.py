"""Grasp candidates and ranking on analytic wrist frames (scenes of ``test_segmentation``)."""

from __future__ import annotations

import numpy as np
import pytest
from test_segmentation import (
    _T,
    BOX,
    INSERT,
    T_WORLD_BOX,
    _cuboid,
    container_cuboids,
    pipe_scene,
    pipe_spheres,
    render_scene,
    support_cuboids,
    support_scene,
)

from kittingbot.assets.parts.cad import ES1, ES2, PIPE
from kittingbot.config.robot import load_robot
from kittingbot.core.transforms import invert, rot_z
from kittingbot.perception.grasps import (
    PIPE_GRASP_LIFT,
    SUPPORT_GRASP_DEPTH,
    GraspParams,
    NoGraspReason,
    fingers_blocked,
    paper_grasp,
    plan_grasps,
)
from kittingbot.perception.segmentation import HeightMap, SegmentKind, segment_content

GRASPS = GraspParams(stroke=load_robot().gripper.stroke_m)
"""Grasp settings for the default robot's gripper."""


def _box(T_world: np.ndarray) -> np.ndarray:
    return invert(T_WORLD_BOX) @ T_world


def test_support_grasp_closes_across_the_top_section() -> None:
    frame, _, poses = support_scene((1, 4))
    res = plan_grasps(segment_content(frame, T_WORLD_BOX, BOX, SegmentKind.SUPPORT, INSERT), GRASPS)
    assert res.ok and res.reason is None
    scores = [g.score for g in res.grasps]
    assert scores == sorted(scores, reverse=True)
    g = res.grasps[0]
    T = _box(g.T_world_grasp)
    part = min(poses, key=lambda P: np.linalg.norm(P[:2, 3] - T[:2, 3]))
    # approach down the leaning part (the top section's normal), within 1.5°
    assert T[:3, 2] @ -part[:3, 2] > np.cos(np.deg2rad(1.5))
    assert abs(np.arccos(-T[2, 2]) - np.arccos(part[2, 2])) < np.deg2rad(1.5)
    # closing across the plate: along the part's y (container x for a slot)
    assert abs(T[:3, 1] @ part[:3, 1]) > np.cos(np.deg2rad(2))
    # TCP midway between the plate's back face and the flange edge, below the top edge
    p_part = (invert(part) @ np.append(T[:3, 3], 1.0))[:3]
    assert p_part[1] == pytest.approx(ES1.flange_length / 2, abs=0.004)
    assert p_part[2] == pytest.approx(ES1.plate_height - SUPPORT_GRASP_DEPTH, abs=0.004)
    assert abs(p_part[0]) < 0.01  # ES1: at the middle
    assert g.width == pytest.approx(ES1.plate_thickness + ES1.flange_length, abs=0.004)
    assert g.width < g.opening <= GRASPS.stroke
    # pre-grasp above along −approach, lift straight up
    approach = g.T_world_grasp[:3, 2]
    assert np.allclose(g.T_world_pregrasp[:3, 3] - g.T_world_grasp[:3, 3], -0.1 * approach)
    assert np.allclose(g.T_world_lift[:3, 3] - g.T_world_grasp[:3, 3], [0, 0, 0.2])


def test_es2_is_grasped_off_centre_clear_of_its_boss() -> None:
    frame, _, poses = support_scene((2,), ES2)
    res = plan_grasps(segment_content(frame, T_WORLD_BOX, BOX, SegmentKind.SUPPORT, INSERT), GRASPS)
    assert res.ok
    g = res.grasps[0]
    p_part = (invert(poses[0]) @ np.append(_box(g.T_world_grasp)[:3, 3], 1.0))[:3]
    assert abs(p_part[0]) == pytest.approx(0.035, abs=0.01)
    # no candidate at the middle: the fingers would hit the boss
    for c in res.grasps:
        q = (invert(poses[0]) @ np.append(_box(c.T_world_grasp)[:3, 3], 1.0))[:3]
        assert abs(q[0]) > ES2.bosses[0].diameter / 2


def test_pipe_grasp_prefers_the_middle_over_the_bends() -> None:
    r = PIPE.outer_radius
    T_box_pipe = _T(0.0, 0.0, BOX.floor_z + r, rot_z(0.3))
    frame, _ = render_scene(
        [pipe_spheres(T_box_pipe)], container_cuboids(None), np.random.default_rng(2)
    )
    seg = segment_content(frame, T_WORLD_BOX, BOX, SegmentKind.PIPE)
    res = plan_grasps(seg, GRASPS)
    assert res.ok
    best = _box(res.grasps[0].T_world_grasp)[:3, 3]
    # arc-length position of a grasp: nearest centre-line station
    c = PIPE.centerline(381) @ T_box_pipe[:3, :3].T + T_box_pipe[:3, 3]

    def arc(p: np.ndarray) -> float:
        return float(np.argmin(np.linalg.norm(c[:, :2] - p[:2], axis=1))) / 1000.0

    assert abs(arc(best) - PIPE.length / 2) < 0.03
    assert best[2] == pytest.approx(T_box_pipe[2, 3] + PIPE_GRASP_LIFT, abs=0.004)
    bends = [
        g for g in res.grasps if abs(arc(_box(g.T_world_grasp)[:3, 3]) - PIPE.length / 4) < 0.02
    ]
    assert bends and max(g.score for g in bends) < res.grasps[0].score
    # closing across the hose: perpendicular to the local tangent
    k = int(np.argmin(np.linalg.norm(c[:, :2] - best[:2], axis=1)))
    tangent = c[min(k + 5, 380)] - c[max(k - 5, 0)]
    y = _box(res.grasps[0].T_world_grasp)[:3, 1]
    assert abs(y @ tangent / np.linalg.norm(tangent)) < np.sin(np.deg2rad(10))


def test_pipe_pile_top_hose_and_paper_rule() -> None:
    frame, _, poses = pipe_scene()
    seg = segment_content(frame, T_WORLD_BOX, BOX, SegmentKind.PIPE)
    res = plan_grasps(seg, GRASPS)
    assert res.ok
    assert res.grasps[0].kind is SegmentKind.PIPE
    rule = paper_grasp(seg, GRASPS)
    assert rule.ok and len(rule.grasps) == 1
    g = rule.grasps[0]
    # the paper grasps the highest cylinder: on the hose lying across the other
    assert _box(g.T_world_grasp)[2, 3] == pytest.approx(poses[2][2, 3] + PIPE_GRASP_LIFT, abs=0.005)


def test_fingers_blocked_by_content_and_walls() -> None:
    p = GRASPS
    z = np.full((100, 100), -np.inf, np.float32)
    hm = HeightMap(z, -0.1, -0.1, 0.002)
    centre = np.array([0.0, 0.0, 0.0])
    y = np.array([0.0, 1.0, 0.0])
    assert not fingers_blocked(hm, BOX, centre, y, 0.05, -0.02, p)
    z[48:52, 60:66] = 0.0  # a post at y ≈ 0.02…0.032, in the finger at opening 0.05
    assert fingers_blocked(hm, BOX, centre, y, 0.05, -0.02, p)
    assert not fingers_blocked(hm, BOX, centre, y, 0.08, -0.02, p)  # fingers beyond it
    assert not fingers_blocked(hm, BOX, centre, y, 0.05, 0.01, p)  # pads above it
    near_wall = np.array([0.0, BOX.inner_width / 2 - 0.02, 0.0])
    assert fingers_blocked(hm, BOX, near_wall, y, 0.05, -0.05, p)


def test_nothing_to_grasp_has_a_reason() -> None:
    frame, _ = render_scene([], container_cuboids(INSERT), np.random.default_rng(0))
    res = plan_grasps(segment_content(frame, T_WORLD_BOX, BOX, SegmentKind.SUPPORT, INSERT), GRASPS)
    assert not res.ok and res.reason is NoGraspReason.EMPTY_CONTAINER and res.detail
    cube = [_cuboid(_T(0.0, 0.0, BOX.floor_z + 0.04), [0.04, 0.04, 0.04])]
    frame, _ = render_scene([cube], container_cuboids(None), np.random.default_rng(0))
    seg = segment_content(frame, T_WORLD_BOX, BOX, SegmentKind.PIPE)
    for res in (plan_grasps(seg, GRASPS), paper_grasp(seg, GRASPS)):
        assert not res.ok and res.reason is NoGraspReason.ONLY_UNKNOWN
    blind = type(frame)(
        frame.color, np.full_like(frame.depth, np.nan), frame.info, frame.T_world_cam, 0.0
    )
    res = plan_grasps(segment_content(blind, T_WORLD_BOX, BOX, SegmentKind.PIPE), GRASPS)
    assert res.reason is NoGraspReason.NO_VALID_DEPTH


def test_support_without_finger_room_gives_no_room() -> None:
    T = INSERT.T_box_slots(BOX)[2]
    # thin walls 9–15 mm off both faces of the top section, reaching 15 mm below its top: a
    # separate (unknown) cluster that leaves no clearance for the fingers
    t, fl, H = ES1.plate_thickness / 2, ES1.flange_length, ES1.plate_height
    walls = [
        _cuboid(T @ _T(0.0, -t - 0.012, H - 0.035), [0.09, 0.003, 0.02]),
        _cuboid(T @ _T(0.0, t + fl + 0.012, H - 0.035), [0.09, 0.003, 0.02]),
    ]
    frame, _ = render_scene(
        [support_cuboids(ES1, T), walls], container_cuboids(INSERT), np.random.default_rng(0)
    )
    seg = segment_content(frame, T_WORLD_BOX, BOX, SegmentKind.SUPPORT, INSERT)
    assert len(seg.segments) == 1 and seg.unknown
    res = plan_grasps(seg, GRASPS)
    assert not res.ok and res.reason is NoGraspReason.NO_ROOM
