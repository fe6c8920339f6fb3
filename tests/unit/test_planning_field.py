"""Distance field vs analytic distances; incremental updates; analytic primitive distances."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kittingbot.core.transforms import T_from_Rt, rot_x, rot_z
from kittingbot.planning.collision import primitive_distances
from kittingbot.planning.distance_field import DistanceField
from kittingbot.planning.robot_model import (
    PRIM_BOX,
    PRIM_CAPSULE,
    PRIM_CYLINDER,
    PRIM_HALFSPACE,
    PRIM_SPHERE,
    Primitives,
)

RES = 0.02


def _sphere_cloud(rng, c, r, n=20000):
    d = rng.normal(size=(n, 3))
    return c + r * d / np.linalg.norm(d, axis=1, keepdims=True)


def _box_cloud(rng, c, h, n=30000):
    """Points on the surface of an axis-aligned box (centre c, half extents h)."""
    p = rng.uniform(-h, h, (n, 3))
    ax = rng.integers(0, 3, n)
    p[np.arange(n), ax] = np.where(rng.random(n) < 0.5, -h[ax], h[ax])
    return c + p


def _box_surface_distance(x, c, h):
    q = np.abs(x - c) - h
    outside = np.linalg.norm(np.maximum(q, 0), axis=1)
    inside = np.minimum(q.max(axis=1), 0)
    return np.abs(outside + inside)


def _field():
    return DistanceField.around(np.array([-0.5, -0.5, 0.0]), np.array([0.5, 0.5, 1.0]), RES, 0.4)


def test_field_matches_sphere_distances_conservatively():
    rng = np.random.default_rng(0)
    c, r = np.array([0.05, -0.03, 0.5]), 0.15
    f = _field()
    f.add_points(_sphere_cloud(rng, c, r))
    x = rng.uniform([-0.45, -0.45, 0.05], [0.45, 0.45, 0.95], (3000, 3))
    true = np.abs(np.linalg.norm(x - c, axis=1) - r)
    d, _ = f.query(x)
    near = true < 0.35
    err = d[near] - true[near]
    assert np.all(err <= 1e-9)  # never more optimistic than the truth
    assert np.all(err >= -RES * math.sqrt(3) - 1e-9)  # and at most one voxel diagonal pessimistic
    assert np.median(np.abs(err)) < 1.5 * RES  # the occupied shell is about one voxel thick


def test_field_matches_box_distances_and_gradient_points_away():
    rng = np.random.default_rng(1)
    c, h = np.array([0.0, 0.1, 0.4]), np.array([0.2, 0.1, 0.15])
    f = _field()
    f.add_points(_box_cloud(rng, c, h))
    x = rng.uniform([-0.45, -0.45, 0.05], [0.45, 0.45, 0.95], (3000, 3))
    true = _box_surface_distance(x, c, h)
    d, g = f.query(x)
    near = (true < 0.3) & (true > 0.06)
    assert np.all(d[near] <= true[near] + 1e-9)
    assert np.all(d[near] >= true[near] - RES * math.sqrt(3) - 1e-9)
    # outside the box the gradient points away from it (unit length up to interpolation)
    out = near & np.any(np.abs(x - c) > h, axis=1)
    q = np.clip(x[out], c - h, c + h)  # closest box point
    away = (x[out] - q) / np.linalg.norm(x[out] - q, axis=1, keepdims=True)
    cos = np.sum(g[out] * away, axis=1) / np.linalg.norm(g[out], axis=1)
    assert np.median(cos) > 0.95
    assert np.median(np.linalg.norm(g[out], axis=1)) == pytest.approx(1.0, abs=0.1)


def test_incremental_update_equals_batch_build():
    rng = np.random.default_rng(2)
    a = _sphere_cloud(rng, np.array([-0.2, 0.0, 0.3]), 0.1, 5000)
    b = _box_cloud(rng, np.array([0.25, 0.2, 0.7]), np.array([0.05, 0.1, 0.05]), 5000)
    inc, batch = _field(), _field()
    assert inc.add_points(a) > 0
    assert inc.add_points(b) > 0
    assert inc.add_points(a) == 0  # nothing new
    batch.add_points(np.concatenate([a, b]))
    np.testing.assert_allclose(inc.dist, batch.dist, atol=1e-12)
    np.testing.assert_array_equal(inc.occupied, batch.occupied)


def test_outside_the_grid_is_unknown_and_ignored():
    f = _field()
    assert f.add_points(np.array([[5.0, 5.0, 5.0], [np.nan, 0, 0]])) == 0
    d, g = f.query(np.array([[2.0, 0.0, 0.5]]))
    assert np.isinf(d[0]) and np.all(g == 0)
    d, _ = f.query(np.array([[0.0, 0.0, 0.5]]))
    assert d[0] == pytest.approx(0.4 - f.offset)  # empty field: the cap


def test_primitive_distances_analytic():
    T = T_from_Rt(rot_z(0.7) @ rot_x(0.3), np.array([0.3, -0.2, 0.5]))
    prims = Primitives(
        np.array([PRIM_SPHERE, PRIM_BOX, PRIM_CAPSULE, PRIM_CYLINDER, PRIM_HALFSPACE]),
        np.stack([T] * 5),
        np.array([[0.1, 0, 0], [0.1, 0.2, 0.3], [0.05, 0.2, 0], [0.05, 0.2, 0], [0, 0, 0]]),
        tuple("abcde"),
    )
    local = np.array(
        [
            [0.0, 0.0, 0.0],  # centre
            [0.0, 0.0, 0.4],  # above
            [0.1, 0.2, 0.3],  # a box corner (touching)
            [0.3, 0.0, 0.0],  # beside
            [0.2, 0.0, 0.25],  # beside the capsule end / cylinder edge
        ]
    )
    x = local @ T[:3, :3].T + T[:3, 3]
    d = primitive_distances(prims, x)
    expect = np.array(
        [
            [-0.1, -0.1, -0.05, -0.05, 0.0],
            [0.3, 0.1, 0.2 - 0.05, 0.2, 0.4],
            [
                np.linalg.norm([0.1, 0.2, 0.3]) - 0.1,
                0.0,
                np.linalg.norm([0.1, 0.2, 0.1]) - 0.05,
                np.linalg.norm([np.hypot(0.1, 0.2) - 0.05, 0.1]),
                0.3,
            ],
            [0.2, 0.2, 0.25, 0.25, 0.0],
            [
                np.linalg.norm([0.2, 0.25]) - 0.1,
                0.1,
                np.linalg.norm([0.2, 0.05]) - 0.05,
                np.linalg.norm([0.15, 0.05]),
                0.25,
            ],
        ]
    )
    np.testing.assert_allclose(d, expect, atol=1e-12)


def test_robot_points_are_removed_before_they_become_obstacles():
    from pathlib import Path

    from kittingbot.planning.collision import remove_robot_points
    from kittingbot.planning.kinematics import sphere_centers
    from kittingbot.planning.robot_model import load_mjcf

    m = load_mjcf(Path(__file__).parent / "data" / "arm7.xml", "pedestal", "tcp")
    T = T_from_Rt(np.eye(3), np.array([0.1, -0.2, 0.3]))
    q = np.array([0.3, 0.5, 0.0, -1.0, 0.0, 0.8, 0.0])
    rng = np.random.default_rng(3)
    on_arm = sphere_centers(m, q, T)[0] + rng.normal(0, 0.01, (m.n_spheres, 3))
    on_base = T[:3, 3] + np.array([[0.2, 0.1, 0.3], [-0.25, 0.0, 0.0]])  # top face, inside
    elsewhere = np.array([[1.5, 1.5, 0.5], [0.9, -0.8, 1.2]])
    kept = remove_robot_points(m, q, T, np.concatenate([on_arm, on_base, elsewhere]))
    np.testing.assert_allclose(kept, elsewhere)


def test_points_on_a_held_part_are_removed_with_the_robot():
    from pathlib import Path

    from kittingbot.planning.collision import remove_robot_points
    from kittingbot.planning.kinematics import fk_tip
    from kittingbot.planning.robot_model import load_mjcf

    m = load_mjcf(Path(__file__).parent / "data" / "arm7.xml", "pedestal", "tcp")
    T = np.eye(4)
    q = np.array([0.3, 0.5, 0.0, -1.0, 0.0, 0.8, 0.0])
    held = np.array([[0.0, 0.0, 0.10, 0.05]])  # 10 cm beyond the tip, 5 cm radius
    T_tip = fk_tip(m, q, T)
    on_part = (T_tip @ np.array([0.0, 0.02, 0.12, 1.0]))[:3]
    beyond = (T_tip @ np.array([0.0, 0.0, 0.25, 1.0]))[:3]
    pts = np.stack([on_part, beyond])
    np.testing.assert_allclose(remove_robot_points(m, q, T, pts), pts)  # not the robot's own
    kept = remove_robot_points(m, q, T, pts, attached_spheres_tip=held)
    np.testing.assert_allclose(kept, beyond[None])


def test_spheres_along_cylinders_hold_the_whole_cylinder_and_nothing_far_beyond():
    from kittingbot.planning.robot_model import spheres_along

    p0 = np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0]])
    p1 = np.array([[0.2, 0.0, 0.0], [0.3, 0.1, 0.05]])
    r = np.array([0.02, 0.025])
    sph = spheres_along(p0, p1, r, spacing=0.03)
    rng = np.random.default_rng(2)
    for a, b, rc in zip(p0, p1, r, strict=True):  # points inside each cylinder
        u = (b - a) / np.linalg.norm(b - a)
        e1 = np.cross(u, [0.0, 0.0, 1.0] if abs(u[2]) < 0.9 else [1.0, 0.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(u, e1)
        t, ang = rng.uniform(0, 1, 2000), rng.uniform(0, 2 * np.pi, 2000)
        rho = rc * np.sqrt(rng.uniform(0, 1, 2000))
        x = (
            a
            + t[:, None] * (b - a)
            + rho[:, None] * (np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2)
        )
        d = np.linalg.norm(x[:, None] - sph[None, :, :3], axis=2) - sph[None, :, 3]
        assert np.all(d.min(axis=1) <= 1e-12)
    gaps = np.linalg.norm(np.diff(sph[:8, :3], axis=0), axis=1)
    assert np.all(gaps <= 0.03 + 1e-12)
    assert sph[:, 3].max() < 0.025 + 0.015 + 1e-12  # grown by at most half the spacing
    assert spheres_along(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), 0.03).shape == (0, 4)
