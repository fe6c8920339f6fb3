"""Collision spheres that cover analytic primitives (capsules, cylinders, boxes, spheres)."""

from __future__ import annotations

import math

import numpy as np

from kittingbot.core.errors import InputError
from kittingbot.planning.primitives import PRIM_BOX, PRIM_CAPSULE, PRIM_CYLINDER, PRIM_SPHERE
from kittingbot.planning.robot_model.model import F64


def spheres_along(p0: F64, p1: F64, radius: F64, spacing: float) -> F64:
    """Spheres along the axes ``p0`` → ``p1`` (k, 3) of cylinders of ``radius`` (k,) m.

    Returns (A, 4): x, y, z, r m in the points' frame, at most ``spacing`` m apart on each axis
    (both ends included) — e.g. a held pipe's collision model from its fitted cylinders. Each
    sphere's radius is grown so that consecutive spheres hold the whole cylinder between them:
    √(radius² + (gap / 2)²) for the actual gap. No cylinders: no spheres.
    """
    out = []
    ends = zip(np.reshape(p0, (-1, 3)), np.reshape(p1, (-1, 3)), np.ravel(radius), strict=True)
    for a, b, r in ends:
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        gap = np.linalg.norm(b - a) / n
        c = a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)
        out.append(np.column_stack([c, np.full(n + 1, np.hypot(r, gap / 2))]))
    return np.concatenate(out) if out else np.zeros((0, 4))


def spheres_from_primitive(kind: int, T_frame_prim: F64, size: F64, margin: float) -> F64:
    """Spheres (m, 4) as (x, y, z, r) in the frame that cover the primitive, inflated by margin.

    Capsules and cylinders get spheres along the axis spaced by about their radius; boxes a grid
    of at most 4 cells per axis, each covered by the sphere through its corners.
    """
    if kind == PRIM_SPHERE:
        local = np.array([[0.0, 0.0, 0.0, size[0]]])
    elif kind == PRIM_CAPSULE:
        r, h = size[0], size[1]
        local = spheres_along(np.array([0.0, 0.0, -h]), np.array([0.0, 0.0, h]), np.array(r), r)
    elif kind == PRIM_CYLINDER:
        r, h = size[0], size[1]
        n = max(1, math.ceil(2 * h / r))
        s = 2 * h / n
        z = -h + s * (np.arange(n) + 0.5)
        R = math.sqrt(r * r + (s / 2) ** 2)
        local = np.stack([np.zeros(n), np.zeros(n), z, np.full(n, R)], axis=1)
    elif kind == PRIM_BOX:
        half = np.asarray(size, dtype=float)
        cell = max(float(half.min()), float(half.max()) / 4)
        counts = np.clip(np.ceil(half / cell), 1, 4).astype(int)
        e = half / counts
        axes = [-half[i] + e[i] * (2 * np.arange(counts[i]) + 1) for i in range(3)]
        g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        local = np.concatenate([g, np.full((g.shape[0], 1), float(np.linalg.norm(e)))], axis=1)
    else:
        raise InputError("a plane cannot be a robot collision geom")
    return transform_spheres(local, T_frame_prim, margin)


def transform_spheres(local: F64, T_frame_local: F64, margin: float = 0.0) -> F64:
    """Spheres (m, 4) given in a local frame, expressed in the frame, radii grown by margin m."""
    out = np.array(local, dtype=np.float64).reshape(-1, 4)
    out[:, :3] = out[:, :3] @ T_frame_local[:3, :3].T + T_frame_local[:3, 3]
    out[:, 3] += margin
    return out
