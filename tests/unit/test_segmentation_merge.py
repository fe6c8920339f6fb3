"""Joining hose pieces across an occluder, growing clusters back over left-out pixels, and the
wrist view for container detection — on hand-made height maps and organized clouds."""

from __future__ import annotations

import numpy as np
import pytest

from kittingbot.assets.containers import klt
from kittingbot.assets.parts.cad import PIPE
from kittingbot.assets.robot import WRIST_CAMERA
from kittingbot.core.transforms import invert, se2_to_T
from kittingbot.perception.observation import detection_pose, observation_pose
from kittingbot.perception.segmentation import (
    CentreLine,
    HeightMap,
    SegmentationParams,
    _grow_kernel,
    join_cost,
    merge_occluded,
)

P = SegmentationParams()
R = PIPE.outer_radius
AXIS_Z = -0.12  # box frame: a hose axis on a low layer of the pile
CELL = 0.004


def flat_map(z: float, strip: tuple[float, float] | None = None, strip_z: float = 0.0) -> HeightMap:
    """A 0.4 × 0.3 m height map at height ``z``, optionally with a band x ∈ ``strip`` at
    ``strip_z`` (a hose lying across)."""
    x0, y0 = -0.2, -0.15
    nx, ny = int(0.4 / CELL), int(0.3 / CELL)
    hz = np.full((nx, ny), z, np.float32)
    if strip is not None:
        xs = x0 + (np.arange(nx) + 0.5) * CELL
        hz[(xs >= strip[0]) & (xs <= strip[1])] = strip_z
    return HeightMap(hz, x0, y0, CELL)


def line_along_x(x0: float, x1: float, y: float = 0.0) -> CentreLine:
    x = np.linspace(x0, x1, max(round(abs(x1 - x0) / 0.02) + 1, 3))
    pts = np.column_stack([x, np.full_like(x, y), np.full_like(x, AXIS_Z)])
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    return CentreLine(pts, s, np.full(len(x), 2 * R), np.zeros(len(x)))


A = np.array([-0.04, 0.0, AXIS_Z])
B = np.array([0.04, 0.0, AXIS_Z])
EAST, WEST = np.array([1.0, 0.0]), np.array([-1.0, 0.0])
OCCLUDED = flat_map(AXIS_Z + R, (-0.035, 0.035), AXIS_Z + 3 * R)  # a hose across the gap
OPEN = flat_map(AXIS_Z - R)  # the gap shows the floor: the hose would have been seen


def test_join_cost_prefers_a_straight_continuation_under_an_occluder() -> None:
    under = join_cost(A, EAST, B, WEST, OCCLUDED, P)
    assert under is not None and under < 0.1
    # the same ends over an open gap: the hidden stretch would have been seen
    seen = join_cost(A, EAST, B, WEST, OPEN, P)
    assert seen is not None and seen > under + 0.5 / P.merge_open_scale
    # a sideways offset, a height step and a turn all cost
    offset = join_cost(A, EAST, B + np.array([0.0, 0.03, 0.0]), WEST, OCCLUDED, P)
    step = join_cost(A, EAST, B + np.array([0.0, 0.0, 0.02]), WEST, OCCLUDED, P)
    assert offset is not None and offset > under + 0.5
    assert step is not None and step == pytest.approx(under + 0.02 / P.merge_dz_scale, abs=0.3)
    # ends facing away from each other, or too far apart, never join
    assert join_cost(A, WEST, B, EAST, OCCLUDED, P) is None
    far = B + np.array([P.merge_gap, 0.0, 0.0])
    assert join_cost(A, EAST, far, WEST, flat_map(AXIS_Z + 3 * R), P) is None


def test_merge_joins_the_pieces_of_one_hose_and_keeps_a_neighbour_apart() -> None:
    lines: list[CentreLine | None] = [
        line_along_x(-0.16, -0.04),
        line_along_x(0.04, 0.16),
        line_along_x(-0.16, -0.04, y=0.09),  # a parallel hose that ends where the first does
    ]
    groups = merge_occluded(lines, OCCLUDED, P)
    assert sorted(sorted(g) for g in groups) == [[0, 1], [2]]
    # two hose lengths in a row are not one hose
    long = [line_along_x(-0.2, -0.04), line_along_x(0.04, 0.2)]
    short = SegmentationParams(merge_max_length=0.3 / PIPE.length)
    assert sorted(sorted(g) for g in merge_occluded(long, OCCLUDED, short)) == [[0], [1]]


def test_grow_gives_left_out_pixels_back_without_crossing_a_depth_step() -> None:
    h, w = 40, 60
    pts = np.zeros((h, w, 3), np.float32)
    vv, uu = np.mgrid[0:h, 0:w]
    pts[..., 0], pts[..., 1] = uu * 0.001, vv * 0.001  # 1 mm pixels
    pts[..., 2] = np.where(uu < 30, 0.0, 0.03)  # a 30 mm step at u = 30
    content = np.ones((h, w), np.bool_)
    valid = np.ones((h, w), np.bool_)
    valid[:, 10:12] = False  # a 2 px dropout stripe on the left patch
    seeds = np.full((h, w), -1, np.int32)
    seeds[15:25, 2:8] = 0
    seeds[15:25, 50:56] = 1
    grown = _grow_kernel(pts, content, valid, seeds, 0.006, 100, 3)
    assert np.all(grown[:, :30] == 0) and np.all(grown[:, 30:] == 1)  # never across the step
    # the reach is limited in pixels and through dropouts
    short = _grow_kernel(pts, content, valid, seeds, 0.006, 5, 3)
    assert short[20, 12] == 0 and short[20, 13] == -1 and short[0, 5] == -1
    blind = _grow_kernel(pts, content, valid, seeds, 0.006, 100, 1)
    assert np.all(blind[:, 12:30] == -1) and blind[20, 10] == 0


def test_detection_pose_shows_the_whole_outer_rim() -> None:
    box = klt("RL-KLT 6147")
    T_world_box = se2_to_T(0.3, -0.1, 0.25, 0.78 + box.height)
    info = WRIST_CAMERA.info
    look = detection_pose(T_world_box, box, info, WRIST_CAMERA.depth_max)
    obs = observation_pose(T_world_box, box, info, WRIST_CAMERA.depth_max)
    assert look.full_view and look.height_above_rim > obs.height_above_rim
    assert look.floor_distance <= WRIST_CAMERA.depth_max  # the rim is within range
    hx, hy = box.outer_length / 2, box.outer_width / 2
    rim = np.array([[sx * hx, sy * hy, 0.0, 1.0] for sx in (-1, 1) for sy in (-1, 1)])
    uv = info.project((invert(look.T_world_cam) @ T_world_box @ rim.T).T[:, :3])
    assert np.all((uv >= 0) & (uv <= [info.width - 1, info.height - 1]))
    with pytest.raises(ValueError):
        detection_pose(np.eye(3), box, info, WRIST_CAMERA.depth_max)
