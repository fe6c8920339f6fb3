"""Joining hose pieces across an occluder (end slopes, chain length), the smoothing and
clustering kernels, growing clusters back over left-out pixels, and the wrist view for
container detection — on hand-made height maps and organized clouds."""

from __future__ import annotations

import numpy as np
import pytest

from kittingbot.assets.containers import klt
from kittingbot.assets.parts.cad import PIPE
from kittingbot.config.robot import load_robot
from kittingbot.core.transforms import invert, se2_to_T
from kittingbot.perception.observation import detection_pose, observation_pose
from kittingbot.perception.segmentation import (
    CentreLine,
    HeightMap,
    SegmentationParams,
    hose_pieces,
)
from kittingbot.perception.segmentation.hose_pieces import (
    assign_joins,
    end_slopes,
    join_cost,
    join_costs,
    merge_occluded,
    piece_ends,
)
from kittingbot.perception.segmentation.kernels import (
    _cluster_kernel,
    _grow_kernel,
    _normals_kernel,
    _smooth_kernel,
)
from kittingbot.perception.segmentation.segment import _pixels_by_label, _split_wide

WRIST = load_robot().wrist_camera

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


def line_along_x(
    x0: float, x1: float, y: float = 0.0, z0: float = AXIS_Z, slope: float = 0.0
) -> CentreLine:
    """A straight centre line from x0 to x1 (bins of 2 cm), axis at ``z0`` at x = x0 rising by
    ``slope`` (dz/dx) along x."""
    x = np.linspace(x0, x1, max(round(abs(x1 - x0) / 0.02) + 1, 3))
    pts = np.column_stack([x, np.full_like(x, y), z0 + slope * (x - x0)])
    s = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(x)))])  # along xy, as centre_line
    return CentreLine(pts, s, np.full(len(x), 2 * R), np.zeros(len(x)))


A = np.array([-0.04, 0.0, AXIS_Z])
B = np.array([0.04, 0.0, AXIS_Z])
EAST, WEST = np.array([1.0, 0.0]), np.array([-1.0, 0.0])
OCCLUDED = flat_map(AXIS_Z + R, (-0.035, 0.035), AXIS_Z + 3 * R)  # a hose across the gap
OPEN = flat_map(AXIS_Z - R)  # the gap shows the floor: the hose would have been seen


def test_join_cost_prefers_a_straight_continuation_under_an_occluder() -> None:
    under = join_cost(A, EAST, B, WEST, OCCLUDED, P)
    assert under is not None and under < -3.0  # far likelier one hose than not
    # the same ends over an open gap: the hidden stretch would have been seen
    seen = join_cost(A, EAST, B, WEST, OPEN, P)
    assert seen is not None and seen > under + 3.0
    # a height step, a turn at an end and a longer hidden stretch all cost
    step = join_cost(A, EAST, B + np.array([0.0, 0.0, 0.02]), WEST, OCCLUDED, P)
    bent = join_cost(A, np.array([np.cos(0.5), np.sin(0.5)]), B, WEST, OCCLUDED, P)
    longer = join_cost(A, EAST, B + np.array([0.08, 0.0, 0.0]), WEST, flat_map(AXIS_Z + 3 * R), P)
    # the step's terms (alone, squared, × gap), and the hidden top rising 0.9 dz closer to the
    # occluder at the last sample along the hidden axis
    w, g, dz = P.merge_weights, 0.08, 0.02
    assert step is not None and step == pytest.approx(
        under - (w[2] * dz + w[8] * dz**2 + w[12] * g * dz) + w[6] * 0.9 * dz, abs=0.01
    )
    assert step > under + 1.0
    assert bent is not None and bent > under + 0.5
    assert longer is not None and longer > under + 2.0
    # ends facing away from each other, or too far apart, never join
    assert join_cost(A, WEST, B, EAST, OCCLUDED, P) is None
    far = B + np.array([P.merge_gap, 0.0, 0.0])
    assert join_cost(A, EAST, far, WEST, flat_map(AXIS_Z + 3 * R), P) is None
    # the batched costs are the same, +inf where a gate refuses the join
    bs = np.array([B, B + np.array([0.0, 0.0, 0.02]), far])
    batch = join_costs(
        np.array([A] * 3), np.array([EAST] * 3), bs, np.array([WEST] * 3), OCCLUDED, P
    )
    assert batch[:2] == pytest.approx([under, step]) and np.isinf(batch[2])


def test_end_slopes_follow_the_axis_height_outwards() -> None:
    # a piece draped down towards +x: its +x end descends going out, its −x end rises
    line = line_along_x(-0.1, 0.1, slope=-0.3)
    assert end_slopes(line, 2, P) == pytest.approx([0.3, -0.3])
    assert end_slopes(line_along_x(-0.1, 0.1), 2, P) == pytest.approx([0.0, 0.0])
    # a patch shorter than ``short_piece`` has ends of its own (not the centre line's): level
    patch = line_along_x(-0.02, 0.02, slope=-0.3)
    assert patch.length < P.short_piece
    assert end_slopes(patch, 2, P) == pytest.approx([0.0, 0.0])
    assert end_slopes(None, 2, P).shape == (2,) and end_slopes(line, 1, P) == pytest.approx([0])


def test_join_cost_carries_the_height_along_the_ends_slopes() -> None:
    # a hose draped over another keeps descending under the occluder: 80 mm hidden at a
    # slope of −0.25 drop 20 mm; level ends would read that as a 20 mm step
    hm = flat_map(AXIS_Z + 4 * R)  # everything around is higher: the hidden stretch is covered
    low = B + np.array([0.0, 0.0, -0.02])
    level = join_cost(A, EAST, low, WEST, hm, P)
    draped = join_cost(A, EAST, low, WEST, hm, P, sa=-0.25, sb=0.25)
    same = join_cost(A, EAST, B, WEST, hm, P)
    assert level is not None and draped is not None and same is not None
    # as good as a level hose at one height (only the covering surface's margin differs)
    assert draped == pytest.approx(same, abs=0.05)
    assert level > draped + 1.0
    # slopes that point the other way make the step worse, not better
    wrong = join_cost(A, EAST, low, WEST, hm, P, sa=0.25, sb=-0.25)
    assert wrong is not None and wrong > level + 1.0


def test_merge_keeps_a_chain_longer_than_the_hose_apart() -> None:
    # two collinear pieces under one occluder: 0.16 + 0.08 gap + 0.16 m = 0.40 m > the 0.38 m
    # hose, so they are two hoses; 0.12 + 0.08 + 0.12 m fits one hose and joins
    assert P.merge_max_length * PIPE.length < 0.40
    too_long = [line_along_x(-0.2, -0.04), line_along_x(0.04, 0.2)]
    assert sorted(sorted(g) for g in merge_occluded(too_long, OCCLUDED, P)) == [[0], [1]]
    fits = [line_along_x(-0.16, -0.04), line_along_x(0.04, 0.16)]
    assert sorted(sorted(g) for g in merge_occluded(fits, OCCLUDED, P)) == [[0, 1]]


def test_merge_follows_a_hose_draped_down_under_an_occluder(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # the left piece descends towards the gap at a slope of −0.4 and continues 32 mm lower
    # beyond it (piece 1); beside that continuation lies a hose at the left end's height
    # (piece 2). Carried along its slope the left end meets piece 1; read level it meets 2.
    z = AXIS_Z + 0.01
    left = line_along_x(-0.16, -0.04, z0=z + 0.12 * 0.4, slope=-0.4)
    lower = line_along_x(0.04, 0.16, z0=z - 0.08 * 0.4, slope=-0.4)
    beside = line_along_x(0.04, 0.16, y=0.035, z0=z)
    hm = flat_map(AXIS_Z + 4 * R)  # the hidden stretch is covered
    groups = merge_occluded([left, lower, beside], hm, P)
    assert sorted(sorted(g) for g in groups) == [[0, 1], [2]]
    monkeypatch.setattr(hose_pieces, "end_slopes", lambda line, n, p: np.zeros(n))
    level = merge_occluded([left, lower, beside], hm, P)
    assert sorted(sorted(g) for g in level) == [[0, 2], [1]]


def test_assign_joins_uses_each_end_once_without_cycles() -> None:
    # pieces 0, 1, 2 (0.1 m each); cost, gap, piece i, its end, piece j, its end
    pairs = [
        (-5.0, 0.05, 0, 1, 1, 0),
        (-4.0, 0.05, 0, 1, 2, 0),  # shares end 0.1 with the first: −5 − 3 beats −4 alone
        (-3.0, 0.05, 1, 1, 2, 0),
        (-2.0, 0.05, 2, 1, 0, 0),  # would close the chain 0-1-2 into a ring
    ]
    assert assign_joins(pairs, [0.1, 0.1, 0.1], 1.0) == [pairs[0], pairs[2]]
    # the chain may not grow longer than allowed: 0.25 m after the first join, 0.4 m after more
    assert assign_joins(pairs, [0.1, 0.1, 0.1], 0.3) == [pairs[0]]
    assert assign_joins([], [0.1], 1.0) == []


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


def hose_patch(
    heading: float, s0: float, s1: float, rng: np.random.Generator, n: int = 3000
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Top surface points (n, 3) and noisy unit normals (n, 3) of a hose lying along ``heading``
    (rad, box xy) between arc lengths ``s0`` … ``s1`` from the origin, axis at ``AXIS_Z``; and
    the axis direction (2,)."""
    t = np.array([np.cos(heading), np.sin(heading)])
    side = np.array([-t[1], t[0], 0.0])
    s = rng.uniform(s0, s1, n)
    phi = rng.uniform(0.25, np.pi - 0.25, n)
    nrm = np.cos(phi)[:, None] * side + np.sin(phi)[:, None] * np.array([0.0, 0.0, 1.0])
    pts = np.column_stack([s * t[0], s * t[1], np.full(n, AXIS_Z)]) + R * nrm
    nrm = nrm + rng.normal(0.0, 0.15, nrm.shape)
    return pts, nrm / np.linalg.norm(nrm, axis=1, keepdims=True), t


def test_piece_ends_of_a_short_patch_follow_the_hose_not_its_outline() -> None:
    # a 20 mm stretch of a 35 mm hose: wider than long, its principal axis runs across it
    rng = np.random.default_rng(0)
    pts, nrm, t = hose_patch(0.5, -0.01, 0.01, rng)
    line = line_along_x(-0.01, 0.01)  # a (wrong) centre line across the hose
    ends = piece_ends(line, pts, nrm, P)
    assert len(ends) == 2
    for q, tan in ends:
        assert abs(float(tan @ t)) > np.cos(np.deg2rad(8.0))  # along the hose
        assert abs(float(q[:2] @ t)) == pytest.approx(0.01, abs=0.003)  # at the patch ends
        assert q[2] == pytest.approx(AXIS_Z, abs=0.003)  # on the axis, one radius below the top
    assert float(ends[0][1] @ ends[1][1]) < -0.99  # pointing outwards, opposite ways
    # without normals there is nothing better than the centre line
    blind = piece_ends(line, pts, np.full_like(nrm, np.nan), P)
    assert np.allclose(blind[1][1], [1.0, 0.0])


def test_piece_ends_of_a_long_piece_reach_its_last_visible_point() -> None:
    rng = np.random.default_rng(1)
    pts, nrm, t = hose_patch(0.0, -0.1, 0.1, rng)
    line = line_along_x(-0.09, 0.09)  # bin centres stop short of the ends
    ends = piece_ends(line, pts, nrm, P)
    assert [q[0] for q, _ in ends] == pytest.approx([-0.1, 0.1], abs=0.004)
    assert all(abs(float(tan @ t)) > np.cos(np.deg2rad(3.0)) for _, tan in ends)


def test_merge_uses_the_given_piece_ends() -> None:
    # two pieces whose centre lines point away from each other join when their ends (as
    # :func:`piece_ends` gives them) face each other across the occluder
    lines: list[CentreLine | None] = [line_along_x(-0.16, -0.04), line_along_x(0.04, 0.16)]
    facing = [[(A, EAST)], [(B, WEST)]]
    assert sorted(sorted(g) for g in merge_occluded(lines, OCCLUDED, P, facing)) == [[0, 1]]
    away = [[(A, WEST)], [(B, EAST)]]
    assert sorted(sorted(g) for g in merge_occluded(lines, OCCLUDED, P, away)) == [[0], [1]]


def pressed_hoses(gap: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Organized top surface (h, w, 3) of two hoses along y, side by side with their axes
    ``gap`` closer than touching (pressed together: a shallow groove between them), its content
    mask, normals, and the x (w,) of each pixel column; 0.7 × 1 mm pixels."""
    h, w = 60, 120
    vv, uu = np.mgrid[0:h, 0:w]
    x, y = uu * 0.0007, vv * 0.001
    c1 = 0.02 + R
    c2 = c1 + 2 * R - gap
    z = np.maximum(
        np.sqrt(np.maximum(R**2 - (x - c1) ** 2, 0)), np.sqrt(np.maximum(R**2 - (x - c2) ** 2, 0))
    )
    pts = np.stack([x, y, z], -1).astype(np.float32)
    content = z > 0
    normals = np.empty_like(pts)
    _normals_kernel(pts, content, P.normal_px, np.array([0.05, 0.03, 0.5]), normals)
    return pts, content, normals, x[0]


def test_split_wide_separates_two_hoses_pressed_together() -> None:
    pts, content, normals, x = pressed_hoses(0.008)
    labels = np.empty(content.shape, np.int32)
    n = _cluster_kernel(pts, content, normals, P.pipe_window_px, P.pipe_link, P.concave_tol, labels)
    counts = np.bincount(labels[labels >= 0])
    big = int(np.argmax(counts))
    assert counts[big] > 0.9 * content.sum()  # the groove is too shallow: one cluster
    was = labels == big
    core = _pixels_by_label(labels.ravel(), n)
    m = _split_wide(pts, normals, labels, core, [big], n, P)
    assert m == n + 1
    left = labels[was & (x[None, :] < 0.02 + R)]
    right = labels[was & (x[None, :] > 0.02 + 2 * R)]
    lv, rv = np.unique(left[left >= 0]), np.unique(right[right >= 0])
    assert len(lv) == 1 and len(rv) == 1 and lv[0] != rv[0]  # one hose each side of the groove
    # a lone hose is not split
    one = content & (x[None, :] < 0.02 + R + 0.012)
    labels1 = np.empty(content.shape, np.int32)
    n1 = _cluster_kernel(pts, one, normals, P.pipe_window_px, P.pipe_link, P.concave_tol, labels1)
    core1 = _pixels_by_label(labels1.ravel(), n1)
    biggest = [int(np.argmax([len(c) for c in core1]))]
    assert _split_wide(pts, normals, labels1, core1, biggest, n1, P) == n1


def step_cloud() -> tuple[np.ndarray, np.ndarray]:
    """Organized cloud (40, 60, 3) of two noisy flat patches 30 mm apart in height (step at
    u = 30, 1 mm pixels) with a column of flying pixels halfway up the step, and its mask."""
    rng = np.random.default_rng(3)
    h, w = 40, 60
    pts = np.zeros((h, w, 3), np.float32)
    vv, uu = np.mgrid[0:h, 0:w]
    pts[..., 0], pts[..., 1] = uu * 0.001, vv * 0.001
    pts[..., 2] = np.where(uu < 30, 0.0, 0.03) + rng.normal(0.0, 0.002, (h, w))
    pts[:, 30, 2] = 0.015  # flying pixels between the two surfaces
    content = np.ones((h, w), np.bool_)
    content[5:9, 10:14] = False  # a hole
    return pts, content


def test_smoothing_counts_alone_give_the_same_support() -> None:
    pts, content = step_cloud()
    S = np.empty_like(pts)
    full = np.empty(content.shape, np.float32)
    _smooth_kernel(pts, content, P.smooth_px, P.smooth_band, True, S, full)
    counts = np.empty(content.shape, np.float32)
    dummy = np.zeros((1, 1, 3), np.float32)
    _smooth_kernel(pts, content, P.smooth_px, P.smooth_band, False, dummy, counts)
    assert np.array_equal(full, counts) and np.all(dummy == 0.0)
    assert np.all(full[:, 30] < P.min_support)  # the flying pixels lose their support
    assert np.all(full[:, 20] == 1.0) and np.all(full[~content] == 0.0)
    # the smoothed points stay on their own surface
    assert np.all(np.abs(S[:, 25, 2]) < 0.004) and np.all(np.abs(S[:, 35, 2] - 0.03) < 0.004)


def test_clustering_without_a_concavity_test_does_not_need_normals() -> None:
    pts, content = step_cloud()
    content[:, 30] = False
    nan_normals = np.full_like(pts, np.nan)
    labels = np.empty(content.shape, np.int32)
    n = _cluster_kernel(pts, content, nan_normals, P.support_window_px, P.support_link, 0.0, labels)
    labels1 = np.empty(content.shape, np.int32)
    dummy = np.full((1, 1, 3), np.nan, np.float32)
    n1 = _cluster_kernel(pts, content, dummy, P.support_window_px, P.support_link, 0.0, labels1)
    assert n == n1 == 2 and np.array_equal(labels, labels1)  # one cluster each side of the step
    assert np.all(labels[~content] == -1)
    left, right = labels[:, :30][content[:, :30]], labels[:, 31:][content[:, 31:]]
    assert len(np.unique(left)) == 1 and len(np.unique(right)) == 1 and left[0] != right[0]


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
    info = WRIST.info
    look = detection_pose(T_world_box, box, info, WRIST.depth_max_m)
    obs = observation_pose(T_world_box, box, info, WRIST.depth_max_m)
    assert look.full_view and look.height_above_rim > obs.height_above_rim
    assert look.floor_distance <= WRIST.depth_max_m  # the rim is within range
    hx, hy = box.outer_length / 2, box.outer_width / 2
    rim = np.array([[sx * hx, sy * hy, 0.0, 1.0] for sx in (-1, 1) for sy in (-1, 1)])
    uv = info.project((invert(look.T_world_cam) @ T_world_box @ rim.T).T[:, :3])
    assert np.all((uv >= 0) & (uv <= [info.width - 1, info.height - 1]))
    with pytest.raises(ValueError):
        detection_pose(np.eye(3), box, info, WRIST.depth_max_m)
