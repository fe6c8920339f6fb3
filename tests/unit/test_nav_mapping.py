"""Online mapping with drifting odometry: the map matches the truth, the pose does not drift."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_edt

from kittingbot.config.robot import load_robot
from kittingbot.core.records import Odometry
from kittingbot.core.transforms import se2_compose, wrap_angle
from kittingbot.navigation.docking import segments_from_boxes
from kittingbot.navigation.grid import LogOddsMapper
from kittingbot.navigation.mapping import OnlineMapper
from kittingbot.navigation.records import Footprint
from kittingbot.navigation.synthetic import (
    corner_laser_mounts,
    grid_from_boxes,
    room_boxes,
    synth_scan,
)

ROBOT = load_robot()
MOUNTS = corner_laser_mounts(Footprint.of(ROBOT.base))


def test_online_mapping_against_truth() -> None:
    rng = np.random.default_rng(8)
    c, s, y = room_boxes(8.0, 4.0)
    c = np.vstack([c, [[-2.0, 1.0], [1.5, -1.2], [2.5, 1.3]]])
    s = np.vstack([s, [[1.6, 0.8], [0.8, 0.8], [0.5, 0.5]]])
    y = np.concatenate([y, [0.0, 0.3, 0.0]])
    seg = segments_from_boxes(c, s, y)
    size, res, origin = (8.4, 4.4), 0.025, (-4.2, -2.2)
    truth_occ = grid_from_boxes(c, s, y, size, res, origin).data == 100
    truth = np.array([-3.0, -0.2, 0.0])
    online = OnlineMapper(size, res, origin, truth)
    dead = LogOddsMapper(size, res, origin)
    odom = np.zeros(3)
    odom_start = truth.copy()
    dt = 0.2
    twist = np.array([0.4, 0.0, 0.04])
    for k in range(75):
        scans = [synth_scan(seg, truth, T, rng, noise_std=0.01, stamp=k * dt) for T in MOUNTS]
        est = online.update(scans, Odometry(odom.copy(), twist, k * dt))
        dr = se2_compose(odom_start, odom)
        for sc in scans:
            dead.update(sc, dr)
        step = twist * dt
        odom = se2_compose(odom, np.array([1.03 * step[0], step[1], step[2] + 0.003]))
        truth = se2_compose(truth, step)
    e_xy = np.hypot(*(est.pose[:2] - se2_compose(truth, -twist * dt)[:2]))
    e_dead = np.hypot(*(dr[:2] - se2_compose(truth, -twist * dt)[:2]))
    assert e_xy < 0.03, e_xy
    assert abs(wrap_angle(est.pose[2] - (truth[2] - twist[2] * dt))) < np.deg2rad(1.0)
    assert e_dead > 0.1  # dead reckoning would have drifted

    def precision(occ: np.ndarray) -> float:
        d = distance_transform_edt(~truth_occ) * res
        return float((d[occ] <= 2 * res).mean())

    m_online = online.to_grid().occupied()
    m_dead = dead.to_grid().occupied()
    print(
        f"\nonline mapping: pose error {e_xy * 1e3:.1f} mm (dead reckoning {e_dead * 1e3:.0f} mm), "
        f"map precision {precision(m_online):.3f} (dead reckoning {precision(m_dead):.3f})"
    )
    assert m_online.sum() > 1500
    assert precision(m_online) > 0.95
    assert precision(m_dead) < precision(m_online) - 0.1
    # the cells the base drove through are free
    g = online.to_grid()
    row = g.world_to_cell(np.array([[x, -0.2] for x in np.arange(-2.8, 0.0, 0.2)]))
    assert np.all((g.data[row[:, 1], row[:, 0]] >= 0) & (g.data[row[:, 1], row[:, 0]] < 30))
