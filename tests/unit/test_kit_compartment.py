"""The post-place look into a kit compartment, on synthetic point clouds of a KLT 3147."""

import numpy as np
import pytest

from kittingbot.core.transforms import T_from_Rt, rot_z, transform_points
from kittingbot.perception.kit_compartment import look_into_compartment

INNER = (0.243, 0.162)
DEPTH = 0.135
T_WORLD_SLOT = T_from_Rt(rot_z(0.4), np.array([1.0, -0.5, 0.71]))


def _grid(lo, hi, z, step=0.005):
    u, v = np.meshgrid(np.arange(lo[0], hi[0], step), np.arange(lo[1], hi[1], step))
    return np.c_[u.ravel(), v.ravel(), np.full(u.size, z)]


def _empty_box():
    """Floor and the four inner walls, slot frame."""
    hl, hw = INNER[0] / 2, INNER[1] / 2
    floor = _grid((-hl, -hw), (hl, hw), 0.0)
    zs = np.arange(0.0, DEPTH, 0.005)
    ys = np.arange(-hw, hw, 0.005)
    xs = np.arange(-hl, hl, 0.005)
    walls = [np.c_[np.full(ys.size, s * hl), ys, np.full(ys.size, z)] for s in (-1, 1) for z in zs]
    walls += [np.c_[xs, np.full(xs.size, s * hw), np.full(xs.size, z)] for s in (-1, 1) for z in zs]
    return np.vstack([floor, *walls])


def _world(p_slot, noise=0.0015, seed=0):
    rng = np.random.default_rng(seed)
    return transform_points(T_WORLD_SLOT, p_slot + rng.normal(0.0, noise, p_slot.shape))


def test_an_empty_compartment_is_seen_empty():
    view = look_into_compartment(_world(_empty_box()), T_WORLD_SLOT, INNER, DEPTH)
    assert view.in_view and not view.occupied
    assert view.content < 10  # the walls' own points stay out


def test_a_part_on_the_floor_makes_it_occupied():
    part = _grid((-0.05, -0.02), (0.05, 0.02), 0.04)
    view = look_into_compartment(
        _world(np.vstack([_empty_box(), part])), T_WORLD_SLOT, INNER, DEPTH
    )
    assert view.occupied
    assert view.top_m == pytest.approx(0.04, abs=0.01)


def test_a_pipe_resting_on_the_rims_counts():
    pipe = _grid((-0.14, -0.01), (0.14, 0.01), DEPTH + 0.02)
    cloud = _world(np.vstack([_empty_box(), pipe]))
    view = look_into_compartment(cloud, T_WORLD_SLOT, INNER, DEPTH)
    assert view.occupied


def test_a_part_outside_the_compartment_does_not_count():
    beside = _grid((0.0, 0.10), (0.05, 0.15), 0.04)  # on the neighbour's side of the wall
    high = _grid((-0.05, -0.02), (0.05, 0.02), DEPTH + 0.20)  # the gripper above the rim
    view = look_into_compartment(
        _world(np.vstack([_empty_box(), beside, high])), T_WORLD_SLOT, INNER, DEPTH
    )
    assert view.in_view and not view.occupied


def test_no_verdict_when_the_compartment_is_not_in_view():
    elsewhere = _empty_box() + np.array([0.6, 0.0, 0.0])
    view = look_into_compartment(_world(elsewhere), T_WORLD_SLOT, INNER, DEPTH)
    assert not view.in_view and not view.occupied


def test_the_fingers_above_the_ceiling_do_not_count():
    fingers = _grid((-0.01, -0.03), (0.01, 0.03), 0.20)
    cloud = _world(np.vstack([_empty_box(), fingers]))
    assert look_into_compartment(cloud, T_WORLD_SLOT, INNER, DEPTH).occupied  # rim + 8 cm
    assert not look_into_compartment(cloud, T_WORLD_SLOT, INNER, DEPTH, ceiling=0.18).occupied
