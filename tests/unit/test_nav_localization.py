"""Localization: scan matching and the EKF recover known offsets and report their uncertainty."""

from __future__ import annotations

import numpy as np

from kittingbot.config.robot import load_robot
from kittingbot.core.records import Odometry
from kittingbot.core.transforms import se2_compose, se2_inverse, wrap_angle
from kittingbot.navigation.docking import segments_from_boxes
from kittingbot.navigation.localization import (
    Localizer,
    build_likelihood_field,
    match_scan,
    scan_points_base,
)
from kittingbot.navigation.records import Footprint
from kittingbot.navigation.synthetic import (
    corner_laser_mounts,
    grid_from_boxes,
    room_boxes,
    synth_scan,
)

ROBOT = load_robot()
MOUNTS = corner_laser_mounts(Footprint.of(ROBOT.base))


def _world() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    c, s, y = room_boxes(8.0, 4.0)
    c = np.vstack([c, [[-2.0, 1.0], [1.5, -1.2], [2.5, 1.3]]])
    s = np.vstack([s, [[1.6, 0.8], [0.8, 0.8], [0.5, 0.5]]])
    y = np.concatenate([y, [0.0, 0.3, 0.0]])
    return c, s, y


def _scans(seg: np.ndarray, pose: np.ndarray, rng: np.random.Generator, stamp: float = 0.0):
    return [synth_scan(seg, pose, T, rng, noise_std=0.01, stamp=stamp) for T in MOUNTS]


def _err(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    return float(np.hypot(*(a[:2] - b[:2]))), float(abs(wrap_angle(a[2] - b[2])))


def test_matcher_recovers_a_known_offset() -> None:
    rng = np.random.default_rng(11)
    c, s, y = _world()
    grid = grid_from_boxes(c, s, y, (8.4, 4.4), 0.025, (-4.2, -2.2))
    field = build_likelihood_field(grid)
    seg = segments_from_boxes(c, s, y)
    truth = np.array([0.3, -0.2, 0.4])
    pts = scan_points_base(_scans(seg, truth, rng))
    assert len(pts) > 600
    for off in ([0.15, -0.10, 4.0], [-0.22, 0.2, -5.5]):
        start = se2_compose(truth, np.array([off[0], off[1], np.deg2rad(off[2])]))
        m = match_scan(field, pts, start, search=True)
        e_xy, e_yaw = _err(m.pose, truth)
        # a 2.5 cm grid cannot place a surface better than ± half a cell
        assert e_xy < 0.02 and e_yaw < np.deg2rad(1.0), (off, e_xy, np.rad2deg(e_yaw))
        assert m.score > 0.5 and m.n_inliers > 300
    # the reported uncertainty is honest: the error lies within 4σ
    sig = np.sqrt(np.diag(m.covariance))
    assert abs(m.pose[0] - truth[0]) < 4 * sig[0] + 0.005
    assert abs(m.pose[1] - truth[1]) < 4 * sig[1] + 0.005
    assert np.all(sig < 0.02)


def test_corridor_reports_large_uncertainty_along_it() -> None:
    rng = np.random.default_rng(5)
    c, s, y = room_boxes(30.0, 1.6)  # a long corridor: the walls' ends are out of range
    grid = grid_from_boxes(c, s, y, (30.4, 2.0), 0.025, (-15.2, -1.0))
    field = build_likelihood_field(grid)
    seg = segments_from_boxes(c, s, y)
    truth = np.array([0.0, 0.1, 0.0])
    scans = [synth_scan(seg, truth, T, rng, noise_std=0.01, range_max=8.0) for T in MOUNTS]
    m = match_scan(field, scan_points_base(scans), truth)
    sig = np.sqrt(np.diag(m.covariance))
    assert sig[0] > 5 * sig[1]
    assert abs(m.pose[1] - truth[1]) < 0.01


def test_filter_tracks_through_drifting_odometry() -> None:
    rng = np.random.default_rng(2)
    c, s, y = _world()
    grid = grid_from_boxes(c, s, y, (8.4, 4.4), 0.025, (-4.2, -2.2))
    seg = segments_from_boxes(c, s, y)
    truth = np.array([-3.0, -1.2, 0.0])
    init = se2_compose(truth, np.array([0.08, 0.06, np.deg2rad(-2.0)]))
    loc = Localizer(grid, init, np.diag([0.1**2, 0.1**2, np.deg2rad(3.0) ** 2]))
    odom = np.array([0.0, 0.0, 0.0])
    dt = 0.1
    twist = np.array([0.5, 0.15, 0.12])  # body frame
    errs, odo_errs = [], []
    odom_T0 = truth.copy()
    for k in range(60):
        # odometry: 3 % scale error and a yaw-rate bias
        step = twist * dt
        odom = se2_compose(odom, np.array([1.03 * step[0], 1.03 * step[1], step[2] + 0.004]))
        truth = se2_compose(truth, step)
        t = (k + 1) * dt
        loc.predict(Odometry(odom.copy(), twist, t))
        est = loc.correct(_scans(seg, truth, rng, t), t)
        errs.append(_err(est.pose, truth))
        odo_errs.append(_err(se2_compose(odom_T0, odom), truth)[0])
    e = np.array(errs)
    assert np.all(e[5:, 0] < 0.02) and np.all(e[5:, 1] < np.deg2rad(1.0)), e.max(axis=0)
    assert odo_errs[-1] > 0.1  # dead reckoning alone would be far off
    sig = loc.estimate.sigma
    assert np.all(sig[:2] < 0.02) and sig[2] < np.deg2rad(1.0)


def test_predict_composes_odometry_increments() -> None:
    c, s, y = _world()
    grid = grid_from_boxes(c, s, y, (8.4, 4.4), 0.025, (-4.2, -2.2))
    loc = Localizer(grid, np.array([1.0, 0.5, np.pi / 2]), np.eye(3) * 1e-4)
    o0 = np.array([5.0, -3.0, 1.0])
    d = np.array([0.3, -0.1, 0.2])
    loc.predict(Odometry(o0, np.zeros(3), 0.0))
    est = loc.predict(Odometry(se2_compose(o0, d), np.zeros(3), 0.1))
    assert np.allclose(est.pose, se2_compose(np.array([1.0, 0.5, np.pi / 2]), d))
    assert np.all(np.diag(est.covariance) > 1e-4)  # the uncertainty grew
    assert np.allclose(se2_inverse(se2_inverse(d)), d)
