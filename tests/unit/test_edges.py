"""Edge stage: points found by each detector lie on the true edges of an analytic scene."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic_rgbd import (
    BOX_COLOR,
    box_on_table,
    clutter,
    cuboid_edges,
    distance_to_segments,
    look_at,
    make_frame,
    table,
)

from kittingbot.core.records import RGBDFrame
from kittingbot.core.transforms import invert, transform_points
from kittingbot.perception.edges import (
    EdgeKind,
    EdgeParams,
    crease_edges,
    detect_edges,
    occluding_edges,
    smoothed_points,
)

PARAMS = EdgeParams()


@pytest.fixture(scope="module")
def scene():
    box = box_on_table(0.02, -0.03, 0.35)
    extra = [clutter(0.45, 0.25, 0.2, 0.1, 0.15, 0.08)]
    T_world_cam = look_at(np.array([0.6, -0.7, 1.9]), box.T_world_top[:3, 3])
    frame = make_frame([box], T_world_cam, extra=extra)
    truth = cuboid_edges([table(), *box.cuboids(BOX_COLOR), *extra])
    return box, frame, truth, detect_edges(frame, PARAMS)


def _px_size(frame: RGBDFrame, p_world: np.ndarray) -> np.ndarray:
    """Footprint (m) of one pixel at the depth of each point."""
    p_cam = (p_world - frame.T_world_cam[:3, 3]) @ frame.T_world_cam[:3, :3]
    return p_cam[:, 2] / frame.info.fx


def test_colour_and_occluding_points_lie_on_true_edges(scene):
    _, frame, truth, edges = scene
    for kind in (EdgeKind.COLOR, EdgeKind.OCCLUDING):
        p = edges.points_world[edges.of_kind(kind)]
        assert p.shape[0] > 300, kind
        d = distance_to_segments(p, truth)
        tol = 1.5 * _px_size(frame, p) + 0.002
        share = np.mean(d < tol)
        print(f"{kind.name}: {p.shape[0]} points, {100 * share:.1f} % within 1.5 px of a true edge")
        assert share > 0.95, kind


def test_crease_points_lie_near_true_edges_and_have_the_right_sign(scene):
    box, frame, truth, edges = scene
    r = PARAMS.crease_stride * (PARAMS.curvature_radius + PARAMS.smooth_radius) + 1
    for kind in (EdgeKind.CONVEX, EdgeKind.CONCAVE):
        p = edges.points_world[edges.of_kind(kind)]
        assert p.shape[0] > 40, kind  # creases are evaluated on a stride-2 grid
        d = distance_to_segments(p, truth)
        assert np.mean(d < r * _px_size(frame, p)) > 0.95, kind
    # Where the box stands on the table the crease is concave; the rim's outer top edge is convex.
    rim_outer = box.rim_segments()[:4]
    bottom = rim_outer - box.height * box.T_world_top[:3, 2]
    cvx = edges.points_world[edges.of_kind(EdgeKind.CONVEX)]
    ccv = edges.points_world[edges.of_kind(EdgeKind.CONCAVE)]
    near = 0.012
    n_cvx_rim = np.sum(distance_to_segments(cvx, rim_outer) < near)
    n_ccv_rim = np.sum(distance_to_segments(ccv, rim_outer) < near)
    n_cvx_bot = np.sum(distance_to_segments(cvx, bottom) < near)
    n_ccv_bot = np.sum(distance_to_segments(ccv, bottom) < near)
    assert n_cvx_rim > 5 * max(n_ccv_rim, 1)
    assert n_ccv_bot > 5 * max(n_cvx_bot, 1)


def test_rim_is_covered_by_edge_points(scene):
    box, _, _, edges = scene
    rim = box.rim_segments()
    s = np.linspace(0.05, 0.95, 40)
    samples = np.concatenate([a + s[:, None] * (b - a) for a, b in rim])
    from scipy.spatial import cKDTree

    d, _ = cKDTree(edges.points_world).query(samples)
    assert np.mean(d < 0.005) > 0.9


def test_occluding_edge_keeps_the_nearer_side():
    depth = np.full((20, 30), 2.0, np.float32)
    depth[:, :12] = 1.0
    depth[5, 20] = np.nan
    near, touch = occluding_edges(depth, PARAMS)
    assert np.array_equal(np.nonzero(near.any(axis=0))[0], [11])
    assert near[:, 11].all()
    assert touch[:, 11].all() and touch[:, 12].all()
    assert touch.sum() == 2 * 20


def test_flat_noisy_plane_has_no_creases():
    from synthetic_rgbd import KINECT_640, add_noise, render

    T_world_cam = look_at(np.array([0.0, -1.0, 2.2]), np.array([0.0, 0.0, 0.75]))
    _, depth = render([table()], KINECT_640, T_world_cam)
    _, depth = add_noise(np.zeros((*depth.shape, 3), np.uint8), depth, np.random.default_rng(3))
    convex, concave = crease_edges(depth.astype(np.float64), KINECT_640, PARAMS)
    assert (convex | concave).mean() < 0.002


def test_all_nan_depth_gives_no_points(scene):
    _, frame, _, _ = scene
    empty = RGBDFrame(
        frame.color, np.full_like(frame.depth, np.nan), frame.info, frame.T_world_cam, 0.0
    )
    assert detect_edges(empty, PARAMS).points_world.shape == (0, 3)


def test_smoothed_points_cut_depth_noise_without_mixing_in_the_background():
    """At 1.9 m with Kinect noise, the plane fit over each point's own surface brings the depth
    of edge points much closer to the noise-free depth at their pixel, moving them only along
    their viewing ray, and never by as much as a depth discontinuity (no background mixed in)."""
    box = box_on_table(0.0, 0.0, 0.2)
    T_world_cam = look_at(np.array([0.3, -1.6, 1.8]), box.T_world_top[:3, 3])
    clean = make_frame([box], T_world_cam)
    frame = make_frame([box], T_world_cam, rng=np.random.default_rng(5))
    edges = detect_edges(frame, PARAMS)
    idx = np.nonzero(edges.of_kind(EdgeKind.OCCLUDING))[0]
    raw = edges.points_world[idx]
    smooth = smoothed_points(frame, edges, idx, PARAMS)
    assert smooth.shape == raw.shape
    cam = T_world_cam[:3, 3]
    rays = (raw - cam) / np.linalg.norm(raw - cam, axis=1)[:, None]
    moved = smooth - raw
    assert np.allclose(moved - (moved * rays).sum(axis=1)[:, None] * rays, 0.0, atol=1e-9)
    u, v = edges.pixels[idx].T
    z_true = clean.depth[v, u].astype(float)
    z_raw = transform_points(invert(T_world_cam), raw)[:, 2]
    z_smooth = transform_points(invert(T_world_cam), smooth)[:, 2]
    same = np.abs(z_raw - z_true) < 0.05  # the noisy pixel saw the clean pixel's surface
    e_raw = np.median(np.abs(z_raw - z_true)[same])
    e_smooth = np.median(np.abs(z_smooth - z_true)[same])
    print(
        f"median depth error of occluding edge points: raw {1e3 * e_raw:.1f} mm, "
        f"smoothed {1e3 * e_smooth:.1f} mm"
    )
    assert same.mean() > 0.9 and e_smooth < 0.5 * e_raw
    z = np.linalg.norm(raw - cam, axis=1)
    assert np.all(np.linalg.norm(moved, axis=1) < PARAMS.jump_abs + PARAMS.jump_quad * z**2)
