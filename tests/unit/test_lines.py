"""Line stage: RANSAC recovers known 3-D lines; validation splits, merges and filters segments."""

from __future__ import annotations

import numpy as np
import pytest

from kittingbot.perception.lines import (
    Line3D,
    LineParams,
    LineSegment,
    SegmentParams,
    detect_lines,
    merge_segments,
    split_line,
    validate_segments,
    voxel_downsample,
)


def _line_points(rng, p0, d, t0, t1, n, sigma):
    t = rng.uniform(t0, t1, n)
    return p0 + t[:, None] * d + rng.normal(0.0, sigma, (n, 3))


@pytest.fixture(scope="module")
def four_lines():
    rng = np.random.default_rng(7)
    truth = []
    pts = []
    for _ in range(4):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        p0 = rng.uniform(-0.3, 0.3, 3)
        truth.append((p0, d))
        pts.append(_line_points(rng, p0, d, -0.2, 0.2, 150, 0.001))
    pts.append(rng.uniform(-0.5, 0.5, (300, 3)))
    return truth, np.concatenate(pts)


def test_ransac_recovers_known_lines(four_lines):
    truth, pts = four_lines
    lines = detect_lines(pts, LineParams(), np.random.default_rng(0))
    assert len(lines) == 4
    for p0, d in truth:
        best = min(lines, key=lambda ln: 1 - abs(ln.direction @ d))
        angle = np.rad2deg(np.arccos(min(abs(best.direction @ d), 1.0)))
        v = best.point - p0
        dist = np.linalg.norm(v - (v @ d) * d)
        print(f"angle {angle:.3f}°, offset {1000 * dist:.2f} mm, {best.inliers.size} inliers")
        assert angle < 0.5
        assert dist < 0.001
        assert 140 <= best.inliers.size <= 155
    # Each point belongs to at most one line.
    all_inl = np.concatenate([ln.inliers for ln in lines])
    assert np.unique(all_inl).size == all_inl.size


def test_ransac_is_deterministic_and_stops_on_noise(four_lines):
    _, pts = four_lines
    a = detect_lines(pts, LineParams(), np.random.default_rng(3))
    b = detect_lines(pts, LineParams(), np.random.default_rng(3))
    assert all(np.array_equal(x.inliers, y.inliers) for x, y in zip(a, b, strict=True))
    noise = np.random.default_rng(1).uniform(-0.5, 0.5, (500, 3))
    assert detect_lines(noise, LineParams(), np.random.default_rng(0)) == ()


def test_split_line_cuts_an_occluded_edge_in_two():
    rng = np.random.default_rng(2)
    d = np.array([1.0, 0.0, 0.0])
    p0 = np.array([0.0, 0.1, 0.8])
    t = np.concatenate(
        [np.linspace(0.0, 0.15, 60), np.linspace(0.23, 0.40, 70), np.linspace(0.45, 0.452, 3)]
    )
    pts = p0 + t[:, None] * d + rng.normal(0, 0.0005, (t.size, 3))
    line = Line3D(point=p0, direction=d, inliers=np.arange(t.size))
    segs = split_line(pts, line, max_gap=0.025, min_inliers=15)
    assert len(segs) == 2  # the 3-point cluster is dropped
    ends = sorted((s.start[0], s.end[0]) for s in segs)
    assert ends[0] == pytest.approx((0.0, 0.15), abs=0.002)
    assert ends[1] == pytest.approx((0.23, 0.40), abs=0.002)
    assert sorted(s.inliers.size for s in segs) == [60, 70]


def test_validate_drops_implausible_lengths():
    d = np.array([0.0, 1.0, 0.0])
    t = np.concatenate(
        [np.linspace(0, 0.05, 20), np.linspace(0.2, 0.5, 80), np.linspace(0.6, 1.3, 200)]
    )
    pts = t[:, None] * d
    line = Line3D(point=np.zeros(3), direction=d, inliers=np.arange(t.size))
    segs = validate_segments(pts, (line,), 0.1, 0.48, SegmentParams())
    assert [round(s.length, 3) for s in segs] == [0.3]


def test_merge_joins_parallel_duplicates_only():
    d = np.array([1.0, 0.0, 0.0])
    t = np.linspace(0.0, 0.3, 50)
    a = t[:, None] * d
    b = t[:, None] * d + [0.0, 0.004, 0.0]
    c = t[:, None] * d + [0.0, 0.025, 0.0]
    pts = np.concatenate([a, b, c])

    def seg(k):
        idx = np.arange(50 * k, 50 * (k + 1))
        return LineSegment(pts[idx[0]], pts[idx[-1]], d, idx, k)

    merged = merge_segments(pts, [seg(0), seg(1), seg(2)], 0.008, 3.0)
    assert sorted(s.inliers.size for s in merged) == [50, 100]


def test_voxel_downsample_keeps_one_point_per_voxel():
    pts = np.array([[0.001, 0.001, 0.0], [0.002, 0.003, 0.001], [0.011, 0.0, 0.0]])
    assert voxel_downsample(pts, 0.01).tolist() == [0, 2]


def test_ransac_on_more_points_than_its_samples_finds_every_line():
    """With more points than the preview and verification samples (the preemptive path), all
    twelve lines of a cloud of 6800 points are found with their inliers, and no noise line."""
    rng = np.random.default_rng(11)
    truth, pts = [], []
    for _ in range(12):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        p0 = rng.uniform(-1.0, 1.0, 3)
        truth.append((p0, d))
        pts.append(_line_points(rng, p0, d, -0.25, 0.25, 400, 0.001))
    pts.append(rng.uniform(-1.5, 1.5, (2000, 3)))
    cloud = np.concatenate(pts)
    params = LineParams()
    assert cloud.shape[0] > params.verify > params.preview
    lines = detect_lines(cloud, params, np.random.default_rng(0))
    assert len(lines) == 12
    for p0, d in truth:
        best = min(lines, key=lambda ln: 1 - abs(ln.direction @ d))
        v = best.point - p0
        assert abs(best.direction @ d) > np.cos(np.deg2rad(0.5))
        assert np.linalg.norm(v - (v @ d) * d) < 0.001
        assert 380 <= best.inliers.size <= 410
