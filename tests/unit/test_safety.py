"""Speed and separation monitoring: ISO 13855 distance, a monotonic speed scale that is zero
inside the protective distance, clustering, and a person standing in the way stopping the arm."""

from __future__ import annotations

import numpy as np
import pytest

from kittingbot.config.robot import load_robot
from kittingbot.planning.kinematics import sphere_centers
from kittingbot.planning.robots import arm_model
from kittingbot.planning.safety import (
    PersonTracker,
    SSMParams,
    cluster_points,
    protective_distance,
    speed_scale,
)

Q = np.array([0.0, 0.5, 0.0, -1.2, 0.0, 1.2, 0.0])


def test_protective_distance_follows_iso_13855():
    # short stopping time: reaching speed 2.0 m/s while S ≤ 0.5 m
    assert protective_distance(SSMParams(stopping_time_s=0.1, intrusion_m=0.1)) == pytest.approx(
        0.3
    )
    # long: walking speed 1.6 m/s
    assert protective_distance(SSMParams(stopping_time_s=0.6, intrusion_m=0.2)) == pytest.approx(
        1.16
    )
    # in between, S never drops below 0.5 m when K switches to 1.6 m/s
    assert protective_distance(SSMParams(stopping_time_s=0.2, intrusion_m=0.15)) == 0.5


def test_speed_scale_monotonic_and_zero_inside_the_protective_distance():
    prm = SSMParams()
    S = protective_distance(prm)
    d = np.linspace(0.0, 4.0, 400)
    for v in (-1.0, 0.0, 0.8, 1.6):
        s = np.array([speed_scale(x, v, prm) for x in d])
        assert np.all(np.diff(s) >= 0)
        assert np.all(s[d <= S] == 0.0)
        assert s[-1] == 1.0
        assert np.all((s >= 0) & (s <= 1))
    # approaching faster never allows more speed
    for x in d:
        assert speed_scale(x, 1.5, prm) <= speed_scale(x, 0.0, prm)
    assert speed_scale(np.inf, 0.0, prm) == 1.0


def test_clusters_separate_objects_and_ignore_the_floor():
    rng = np.random.default_rng(0)
    a = rng.uniform([0, 0, 0.5], [0.2, 0.2, 0.7], (200, 3))
    b = rng.uniform([1.0, 1.0, 0.5], [1.2, 1.2, 0.7], (200, 3))
    floor = np.c_[rng.uniform(-2, 2, (500, 2)), np.zeros(500)]
    cl = cluster_points(np.concatenate([a, b, floor]), SSMParams())
    assert len(cl) == 2
    cents = sorted(c.centroid[0] for c in cl)
    assert cents[0] == pytest.approx(0.1, abs=0.03) and cents[1] == pytest.approx(1.1, abs=0.03)


def _person(x, y, rng, n=600):
    """Points on a standing body: a 0.25 m radius cylinder surface, 0.1–1.8 m high."""
    a = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(0.1, 1.8, n)
    return np.c_[x + 0.25 * np.cos(a), y + 0.25 * np.sin(a), z]


def test_person_in_the_way_stops_and_small_static_object_does_not():
    model = arm_model(load_robot())
    rng = np.random.default_rng(1)
    trk = PersonTracker(model)
    c = sphere_centers(model, Q[None], np.eye(4))[0]
    tip = c[np.argmax(c[:, 0])]
    # a person standing still 0.5 m in front of the arm, observed for 2 s: a stop
    for k in range(30):
        rep = trk.update(_person(tip[0] + 0.75, 0.0, rng), k / 15, Q, np.eye(4))
        assert rep.scale == 0.0
        assert rep.n_people == 1
    pts = _person(tip[0] + 0.75, 0.0, rng)
    d_true = np.min(np.linalg.norm(pts[:, None] - c[None], axis=2) - model.sphere_radius[None])
    # the sensed points' distance, less the allowance for the torso and arms beyond them
    assert rep.separation_m == pytest.approx(d_true - SSMParams().body_margin_m, abs=0.05)
    # a box on a table: not a person, full speed
    trk2 = PersonTracker(model)
    box = rng.uniform([0.6, 0.4, 0.8], [0.8, 0.6, 1.0], (300, 3))
    for k in range(10):
        rep2 = trk2.update(box, k / 15, Q, np.eye(4))
    assert rep2.n_people == 0 and rep2.scale == 1.0
    # a person far away: full speed; walking towards the arm: slower than standing there
    far = PersonTracker(model)
    assert far.update(_person(4.0, 0.0, rng), 0.0, Q, np.eye(4)).scale == 1.0
    # both end ≈ 0.3 m beyond the protective distance, one walking in at 1.5 m/s
    x_end = tip[0] + protective_distance(SSMParams()) + 0.55
    walk, stand = PersonTracker(model), PersonTracker(model)
    for k in range(6):
        r_w = walk.update(_person(x_end + 0.1 * (5 - k), 0.0, rng), k / 15, Q, np.eye(4))
        r_s = stand.update(_person(x_end, 0.0, rng), k / 15, Q, np.eye(4))
    assert r_w.approach_mps > 1.0
    assert 0.0 < r_s.scale < 1.0
    assert r_w.scale < r_s.scale


def test_occlusion_of_a_static_object_is_not_motion():
    """A box whose visible half changes every frame (the arm passing in front of it) has a
    centroid jumping 0.1 m per frame (1.5 m/s); it is still no person."""
    model = arm_model(load_robot())
    rng = np.random.default_rng(5)
    box = rng.uniform([0.6, 0.4, 0.8], [0.8, 0.6, 1.0], (600, 3))
    trk = PersonTracker(model)
    for k in range(20):
        half = box[box[:, 1] < 0.5] if k % 2 else box[box[:, 1] >= 0.5]
        rep = trk.update(half, k / 15, Q, np.eye(4))
        assert rep.n_people == 0 and rep.scale == 1.0


def test_tracker_is_warmed_up_only_after_continuous_observation():
    model = arm_model(load_robot())
    trk = PersonTracker(model)
    prm = trk.params
    empty = np.zeros((0, 3))
    assert not trk.warmed_up(0.0)
    n = int(np.ceil(prm.warmup_s * 15))
    for k in range(n):
        trk.update(empty, k / 15, Q, np.eye(4))
        assert not trk.warmed_up(k / 15)
    trk.update(empty, n / 15, Q, np.eye(4))
    assert trk.warmed_up(n / 15)
    # a gap longer than forget_s: stale until observed for warmup_s again
    t_back = n / 15 + prm.forget_s + 0.1
    assert not trk.warmed_up(t_back)
    trk.update(empty, t_back, Q, np.eye(4))
    assert not trk.warmed_up(t_back)


def _legs(x, y, rng, n=40, z=0.2):
    """Laser returns on two legs (0.07 m radius, 0.2 m apart) at the scanners' height."""
    a = rng.uniform(0, 2 * np.pi, n)
    side = np.where(np.arange(n) % 2 == 0, 0.1, -0.1)
    return np.c_[x + 0.07 * np.cos(a), y + side + 0.07 * np.sin(a), np.full(n, z)]


def test_person_standing_still_seen_only_by_the_lasers_is_a_person():
    """Legs in the laser plane that the static map does not explain: a person from the first
    frame, though they never move; a long unmapped laser wall is not; the same legs passed
    without the map's say (mixed with the other points) are not (the old limitation)."""
    model = arm_model(load_robot())
    rng = np.random.default_rng(2)
    c = sphere_centers(model, Q[None], np.eye(4))[0]
    tip = c[np.argmax(c[:, 0])]
    x = tip[0] + 0.8
    trk = PersonTracker(model)
    for k in range(10):
        rep = trk.update(np.zeros((0, 3)), k / 15, Q, np.eye(4), laser_world=_legs(x, 0, rng))
        assert rep.n_people == 1 and rep.scale == 0.0
    # measured up to head height from the legs, less the body margin
    assert rep.separation_m < 0.8 - 0.07
    wall = np.c_[np.full(200, x), np.linspace(-1.5, 1.5, 200), np.full(200, 0.2)]
    trk_w = PersonTracker(model)
    for k in range(10):
        rep_w = trk_w.update(np.zeros((0, 3)), k / 15, Q, np.eye(4), laser_world=wall)
    assert rep_w.n_people == 0 and rep_w.scale == 1.0
    trk_old = PersonTracker(model)
    for k in range(10):
        rep_old = trk_old.update(_legs(x, 0, rng), k / 15, Q, np.eye(4))
    assert rep_old.n_people == 0
    # legs that the PTSS also sees, with nothing above them: a low object, not a person
    low = rng.uniform([x - 0.1, -0.1, 0.1], [x + 0.1, 0.1, 0.3], (100, 3))
    trk_low = PersonTracker(model)
    for k in range(10):
        rep_low = trk_low.update(low, k / 15, Q, np.eye(4), laser_world=_legs(x, 0, rng))
    assert rep_low.n_people == 0
