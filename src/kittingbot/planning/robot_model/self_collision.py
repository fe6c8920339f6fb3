"""Which collision spheres are checked against each other and against the robot's static shapes.

Like MoveIt Setup Assistant: pairs on the same or adjacent links are never checked; with
sampling rules, neither are links on either side of a spherical hub, pairs in contact in nearly
every sampled configuration ("always") and, when asked, pairs never in contact in many sampled
configurations ("never"); named body pairs (an SRDF's ``disable_collisions``, an MJCF's
``<exclude>``) are removed at sphere level.
"""

from __future__ import annotations

from collections.abc import Iterable

import numba as nb
import numpy as np
from numpy.typing import NDArray
from scipy.stats import qmc

from kittingbot.planning.kinematics import fk_links, sphere_centers
from kittingbot.planning.primitives import primitive_distances
from kittingbot.planning.robot_model.model import F64, HINGE, RobotModel

CHUNK = 512
"""configurations per batch of the sphere-overlap sampling (bounded memory)."""


@nb.njit(cache=True)
def _pair_contacts(c, r, link, L, out):  # pragma: no cover
    """Add to ``out`` (L, L) the configurations of ``c`` (M, S, 3) in which some sphere of
    link a overlaps some sphere of link b (radii r (S,), links ``link`` (S,))."""
    M, S = c.shape[0], c.shape[1]
    seen = np.zeros((L, L), np.bool_)
    for m in range(M):
        seen[:] = False
        for i in range(S):
            for j in range(i + 1, S):
                a, b = link[i], link[j]
                if a == b or seen[a, b]:
                    continue
                rr = r[i] + r[j]
                d2 = ((c[m, i, 0] - c[m, j, 0]) ** 2 + (c[m, i, 1] - c[m, j, 1]) ** 2
                      + (c[m, i, 2] - c[m, j, 2]) ** 2)  # fmt: skip
                if d2 < rr * rr:
                    seen[a, b] = True
                    seen[b, a] = True
        for a in range(L):
            for b in range(L):
                if seen[a, b]:
                    out[a, b] += 1.0


def _link_contact_fraction(model: RobotModel, q: F64) -> tuple[F64, F64]:
    """Fraction of configurations q (M, n) in which each link pair's spheres overlap (L, L),
    and in which each link's spheres touch each static shape (L, P)."""
    L = model.dof + 1
    r, lk = model.sphere_radius, model.sphere_link
    onehot = np.eye(L)[lk]  # (S, L)
    link_hit = np.zeros((L, L))
    static_hit = np.zeros((L, len(model.static)))
    for k in range(0, q.shape[0], CHUNK):
        c = sphere_centers(model, q[k : k + CHUNK])  # (M, S, 3) root frame
        _pair_contacts(c, r, lk, L, link_hit)
        if len(model.static):
            M = c.shape[0]
            ds = primitive_distances(model.static, c.reshape(-1, 3)).reshape(M, len(r), -1)
            touch = (ds - r[None, :, None] < 0).astype(np.float64)  # (M, S, P)
            static_hit += (np.einsum("msp,sa->map", touch, onehot) > 0).sum(axis=0)
    return link_hit / q.shape[0], static_hit / q.shape[0]


def _hub_pairs(model: RobotModel) -> list[tuple[int, int]]:
    """Link pairs (i, i + 2) around a hub link whose two hinge axes intersect (a spherical
    shoulder or wrist: the joint design keeps them apart)."""
    out = []
    Ts0 = fk_links(model, np.asarray(model.q_ref))
    for i in range(model.dof - 1):  # hub link i + 1 carries joints i and i + 1 (0-based)
        if model.joint_type[i] != HINGE or model.joint_type[i + 1] != HINGE:
            continue
        p0 = Ts0[i + 1, :3, :3] @ model.joint_pos[i] + Ts0[i + 1, :3, 3]
        p1 = Ts0[i + 2, :3, :3] @ model.joint_pos[i + 1] + Ts0[i + 2, :3, 3]
        z0 = Ts0[i + 1, :3, :3] @ model.joint_axis[i]
        z1 = Ts0[i + 2, :3, :3] @ model.joint_axis[i + 1]
        nrm = np.cross(z0, z1)
        if np.linalg.norm(nrm) > 1e-6 and abs((p1 - p0) @ nrm) / np.linalg.norm(nrm) < 1e-6:
            out.append((i, i + 2))
    return out


def with_collision_pairs(
    model: RobotModel,
    n_samples: int = 256,
    always_fraction: float = 0.95,
    excluded: Iterable[tuple[str, str]] = (),
    sample_rules: bool = True,
    never_samples: int = 0,
) -> RobotModel:
    """The model with its self-collision pairs and static-shape mask set (see the module doc).

    Sampling rules (``sample_rules``): hubs, and pairs whose spheres overlap in at least
    ``always_fraction`` of ``n_samples`` quasi-random (Halton) configurations; the same rule
    disables a link against a static shape. ``never_samples`` > 0 also disables pairs (and link
    – static shape pairs) that never overlap in that many Halton configurations. ``excluded``
    names body pairs (URDF links) never checked; names without collision geometry are ignored.
    Link 0 (fixed to the root) is never checked against the static shapes.
    """
    n = model.dof
    L = n + 1
    lk = model.sphere_link
    a, b = np.meshgrid(np.arange(L), np.arange(L), indexing="ij")
    allowed = np.abs(a - b) >= 2
    static_ok = np.ones((L, len(model.static)), bool)
    static_ok[0] = False
    span = model.upper - model.lower
    if sample_rules:
        u = qmc.Halton(d=n, scramble=False).random(n_samples)
        frac, sfrac = _link_contact_fraction(model, model.lower + span * u)
        allowed &= frac < always_fraction
        static_ok &= sfrac < always_fraction
        for i, j in _hub_pairs(model):
            allowed[i, j] = allowed[j, i] = False
    if never_samples > 0:
        u = qmc.Halton(d=n, scramble=False).random(never_samples)
        frac, sfrac = _link_contact_fraction(model, model.lower + span * u)
        allowed &= frac > 0
        static_ok &= sfrac > 0
    si, sj = np.triu_indices(model.n_spheres, k=1)
    keep = allowed[lk[si], lk[sj]]
    mask = static_ok[lk]  # (S, P)
    ex = {frozenset(p) for p in excluded}
    if ex and len(model.sphere_body) == model.n_spheres:
        names = model.body_names
        nb = len(names)
        bad = np.zeros((nb, nb), bool)
        for x in range(nb):
            for y in range(nb):
                bad[x, y] = frozenset((names[x], names[y])) in ex
        keep &= ~bad[model.sphere_body[si], model.sphere_body[sj]]
        if len(model.static) and len(model.static_body) == len(model.static):
            mask &= ~bad[model.sphere_body][:, model.static_body]
    pairs = np.stack([si[keep], sj[keep]], axis=1).astype(np.int64)
    return RobotModel(**{**model.__dict__, "self_pairs": pairs, "static_mask": mask})


def excluded_link_pairs(model: RobotModel) -> NDArray[np.bool_]:
    """(L, L): which link pairs have no sphere pair checked (for inspection and tests)."""
    L = model.dof + 1
    out = np.ones((L, L), bool)
    la, lb = model.sphere_link[model.self_pairs[:, 0]], model.sphere_link[model.self_pairs[:, 1]]
    out[la, lb] = out[lb, la] = False
    return out
