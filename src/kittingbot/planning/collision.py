"""Sphere-based collision queries: robot spheres against a distance field, analytic primitives
(obstacles known in the world and the robot's own base, pole and kit storage) and each other.

Everything is packed into a :class:`CollisionScene` of plain arrays read by one numba kernel.
A clearance is a signed distance in m between a sphere's surface and the nearest obstacle
(negative: penetration).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np
from numpy.typing import NDArray

from kittingbot.planning.distance_field import DistanceField, field_value
from kittingbot.planning.kinematics import fk_tip, sphere_centers
from kittingbot.planning.primitives import (
    PRIM_BOX,
    PRIM_CAPSULE,
    PRIM_CYLINDER,
    PRIM_SPHERE,
    Primitives,
    primitive_distances,
    primitive_sdf,
)
from kittingbot.planning.robot_model.model import RobotModel

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]


@nb.njit(cache=True, fastmath=True)
def _far(centers, m, i, j, reach):  # pragma: no cover
    """Whether centres i and j of configuration m are more than ``reach`` apart."""
    dx = centers[m, i, 0] - centers[m, j, 0]
    dy = centers[m, i, 1] - centers[m, j, 1]
    dz = centers[m, i, 2] - centers[m, j, 2]
    return dx * dx + dy * dy + dz * dz > reach * reach


@nb.njit(cache=True, fastmath=True)
def _far_from_prim(centers, m, i, pc, pr, p, reach):  # pragma: no cover
    """Whether centre i is more than ``reach`` + primitive p's bounding radius from its centre."""
    dx = centers[m, i, 0] - pc[p, 0]
    dy = centers[m, i, 1] - pc[p, 1]
    dz = centers[m, i, 2] - pc[p, 2]
    r = reach + pr[p]
    return dx * dx + dy * dy + dz * dz > r * r


# fmt: off
@nb.njit(cache=True, fastmath=True)
def clearance_kernel(
    centers, radii, bound_r, group_r, link_groups, group_start, grid, origin, res, offset,
    use_grid, pkind, pT, psize, pc, pr, pmask, link_pairs, lp_start, group_pairs, gp_start,
    pairs, eps, out_env, out_self, out_pen,
):  # pragma: no cover
    """Clearances of M configurations.

    ``centers`` (M, S + L + G, 3): S sphere centres, then the L links' bounding-sphere centres
    (radii ``bound_r``), then the G sphere groups' bounding-sphere centres (radii ``group_r``).
    Link l owns groups ``link_groups[l]:link_groups[l+1]``, group g the spheres
    ``group_start[g]:group_start[g+1]``. Self-collision pairs nest the same way: link pair k
    (``link_pairs``) owns the group pairs ``lp_start[k]:lp_start[k+1]`` of ``group_pairs``,
    group pair h the sphere pairs ``gp_start[h]:gp_start[h+1]`` of ``pairs``.

    Writes the smallest sphere clearance to the environment ``out_env`` (M,) and between
    self-collision pairs ``out_self`` (M,), and the penetration of the ``eps`` safety band summed
    over spheres and pairs ``out_pen`` (M,) m. Bounding spheres ≥ ``eps`` apart skip what they
    hold, so clearances are exact below ``eps`` and otherwise only known to be ≥ ``eps``
    (reported as a lower bound, +inf for self pairs). Primitive p is first tested through its
    bounding sphere (centre ``pc[p]`` in world, radius ``pr[p]``).
    """
    M = centers.shape[0]
    L = bound_r.shape[0]
    S = radii.shape[0]
    P = pkind.shape[0]
    G0 = S + L  # index of the first group centre
    for m in range(M):
        dmin = np.inf
        pen = 0.0
        for li in range(L):
            g0, g1 = link_groups[li], link_groups[li + 1]
            if g0 == g1:
                continue
            if use_grid:
                c = centers[m, S + li]
                dl = field_value(grid, origin, res, offset, c[0], c[1], c[2]) - bound_r[li]
                if dl >= eps:
                    dmin = min(dmin, dl)
                else:
                    for g in range(g0, g1):
                        c = centers[m, G0 + g]
                        dg = field_value(grid, origin, res, offset, c[0], c[1], c[2]) - group_r[g]
                        if dg >= eps:
                            dmin = min(dmin, dg)
                            continue
                        for s in range(group_start[g], group_start[g + 1]):
                            c = centers[m, s]
                            d = field_value(grid, origin, res, offset, c[0], c[1], c[2]) - radii[s]
                            dmin = min(dmin, d)
                            if d < eps:
                                pen += eps - d
            for p in range(P):
                if not pmask[li, p]:
                    continue
                if _far_from_prim(centers, m, S + li, pc, pr, p, bound_r[li] + eps):
                    continue
                for g in range(g0, g1):
                    if _far_from_prim(centers, m, G0 + g, pc, pr, p, group_r[g] + eps):
                        continue
                    c = centers[m, G0 + g]
                    dg = primitive_sdf(pkind[p], pT[p], psize[p], c[0], c[1], c[2]) - group_r[g]
                    if dg >= eps:
                        dmin = min(dmin, dg)
                        continue
                    for s in range(group_start[g], group_start[g + 1]):
                        c = centers[m, s]
                        d = primitive_sdf(pkind[p], pT[p], psize[p], c[0], c[1], c[2]) - radii[s]
                        dmin = min(dmin, d)
                        if d < eps:
                            pen += eps - d
        dself = np.inf
        for k in range(link_pairs.shape[0]):
            la, lb = link_pairs[k, 0], link_pairs[k, 1]
            if _far(centers, m, S + la, S + lb, bound_r[la] + bound_r[lb] + eps):
                continue
            for h in range(lp_start[k], lp_start[k + 1]):
                ga, gb = group_pairs[h, 0], group_pairs[h, 1]
                if _far(centers, m, G0 + ga, G0 + gb, group_r[ga] + group_r[gb] + eps):
                    continue
                for q in range(gp_start[h], gp_start[h + 1]):
                    a, b = pairs[q, 0], pairs[q, 1]
                    rr = radii[a] + radii[b]
                    if _far(centers, m, a, b, rr + eps):
                        continue
                    ca, cb = centers[m, a], centers[m, b]
                    d = np.sqrt((ca[0] - cb[0]) ** 2 + (ca[1] - cb[1]) ** 2
                                + (ca[2] - cb[2]) ** 2) - rr
                    dself = min(dself, d)
                    if d < eps:
                        pen += eps - d
        out_env[m] = dmin
        out_self[m] = dself
        out_pen[m] = pen
# fmt: on


@dataclass(frozen=True)
class CollisionScene:
    """Everything the clearance kernel reads, for one robot at one base pose.

    Spheres (S, sorted by link: the model's plus any attached to the tip, e.g. a held part),
    then one bounding sphere per link (L = n + 1), then one per group of at most
    ``GROUP_SIZE`` neighbouring spheres of a link (G): ``sphere_link`` (S + L + G,) link of
    each, ``sphere_pos`` (S + L + G, 3) m in link frames; radii ``radii`` (S,), ``bound_r``
    (L,), ``group_r`` (G,) m; ``link_groups`` (L + 1,) and ``group_start`` (G + 1,) ranges.
    Self-collision: sphere ``pairs`` (Q, 2) nested in ``group_pairs`` (H, 2) (ranges
    ``gp_start`` (H + 1,)) nested in ``link_pairs`` (K, 2) (ranges ``lp_start`` (K + 1,)).
    Field: ``grid`` (nx, ny, nz) m, ``origin`` (3,) m in world, ``resolution`` m, ``offset`` m,
    ``use_grid``. Primitives in world: ``prim_kind`` (P,), ``T_prim_world`` (P, 4, 4) (inverse
    poses), ``prim_size`` (P, 3), bounding spheres ``prim_center`` (P, 3) m and ``prim_bound``
    (P,) m (inf for a halfspace), ``prim_mask`` (L, P) which link checks which shape.
    ``T_world_root`` (4, 4) the robot's base pose.
    """

    sphere_link: I64
    sphere_pos: F64
    radii: F64
    bound_r: F64
    group_r: F64
    link_groups: I64
    group_start: I64
    pairs: I64
    group_pairs: I64
    gp_start: I64
    link_pairs: I64
    lp_start: I64
    grid: F64
    origin: F64
    resolution: float
    offset: float
    use_grid: bool
    prim_kind: I64
    T_prim_world: F64
    prim_size: F64
    prim_center: F64
    prim_bound: F64
    prim_mask: NDArray[np.bool_]
    T_world_root: F64

    @property
    def n_spheres(self) -> int:
        """Number of collision spheres S (bounding spheres excluded)."""
        return int(self.radii.shape[0])

    def clearances(
        self, centers: F64, eps: float = 0.0, out: tuple[F64, F64, F64] | None = None
    ) -> tuple[F64, F64, F64]:
        """(env, self, penetration) (M,) each for centres (M, S + L + G, 3) in world (see
        :func:`clearance_kernel`); written into ``out`` when given."""
        M = centers.shape[0]
        env, slf, pen = out if out is not None else (np.empty(M), np.empty(M), np.empty(M))
        clearance_kernel(
            np.ascontiguousarray(centers), self.radii, self.bound_r, self.group_r,
            self.link_groups, self.group_start, self.grid, self.origin, self.resolution,
            self.offset, self.use_grid, self.prim_kind, self.T_prim_world, self.prim_size,
            self.prim_center, self.prim_bound, self.prim_mask, self.link_pairs, self.lp_start,
            self.group_pairs, self.gp_start, self.pairs, eps, env, slf, pen,
        )  # fmt: skip
        return env, slf, pen


GROUP_SIZE = 6
"""Spheres per culling group (a group's bounding sphere is tested first)."""


def _bounding_sphere(c: F64, r: F64) -> tuple[F64, float]:
    """A sphere (centre (3,), radius) containing spheres with centres c (k, 3) and radii r (k,)."""
    lo, hi = (c - r[:, None]).min(axis=0), (c + r[:, None]).max(axis=0)
    centre = (lo + hi) / 2
    return centre, float(np.max(np.linalg.norm(c - centre, axis=1) + r))


def _primitive_bounds(prims: Primitives) -> F64:
    """Radius (P,) m of a sphere about each primitive's origin containing it (inf: halfspace)."""
    r = np.full(len(prims), np.inf)
    for k, (kind, sz) in enumerate(zip(prims.kind, prims.size, strict=True)):
        if kind == PRIM_SPHERE:
            r[k] = sz[0]
        elif kind == PRIM_CAPSULE:
            r[k] = sz[0] + sz[1]
        elif kind == PRIM_CYLINDER:
            r[k] = float(np.hypot(sz[0], sz[1]))
        elif kind == PRIM_BOX:
            r[k] = float(np.linalg.norm(sz))
    return r


def _nest(keys: I64) -> tuple[I64, I64]:
    """Unique values of sorted ``keys`` and the start of each run (with the end appended)."""
    uniq, first = np.unique(keys, return_index=True)
    return uniq, np.concatenate([first, [keys.shape[0]]]).astype(np.int64)


def build_scene(
    model: RobotModel,
    T_world_root: F64,
    *,
    field: DistanceField | None = None,
    obstacles: Primitives | None = None,
    attached_spheres_tip: F64 | None = None,
) -> CollisionScene:
    """Pack a scene: the model's spheres (plus ``attached_spheres_tip`` (A, 4) (x, y, z, r) in the
    tip frame, part of link n), the field (read live: later ``add_points`` are seen), world
    ``obstacles`` and the robot's own static shapes placed by ``T_world_root`` (checked only by
    the links the model allows)."""
    n = model.dof
    L = n + 1
    link = model.sphere_link
    pos = model.sphere_pos.copy()
    rad = model.sphere_radius.copy()
    pairs = model.self_pairs
    # a link is checked against a static shape if any of its spheres is
    lmask = np.zeros((L, len(model.static)), bool)
    for li in range(L):
        sel = link == li
        if np.any(sel):
            lmask[li] = model.static_mask[sel].any(axis=0)
    if attached_spheres_tip is not None and len(attached_spheres_tip):
        att = np.asarray(attached_spheres_tip, dtype=np.float64).reshape(-1, 4)
        S0, A = rad.shape[0], att.shape[0]
        p_link = att[:, :3] @ model.T_link_tip[:3, :3].T + model.T_link_tip[:3, 3]
        link = np.concatenate([link, np.full(A, n, np.int64)])
        pos = np.concatenate([pos, p_link])
        rad = np.concatenate([rad, att[:, 3] + model.margin])
        far = np.flatnonzero(model.sphere_link <= n - 2)
        extra = np.array([(s, S0 + a) for a in range(A) for s in far], np.int64).reshape(-1, 2)
        pairs = np.concatenate([pairs, extra])
    if np.any(np.diff(link) < 0):
        raise ValueError("collision spheres must be sorted by link")
    remap = np.arange(rad.shape[0])
    group_of = np.zeros(rad.shape[0], np.int64)
    link_start = np.searchsorted(link, np.arange(L + 1)).astype(np.int64)
    bpos, brad = np.zeros((L, 3)), np.zeros(L)
    g_start, g_pos, g_rad, link_groups = [0], [], [], [0]
    for li in range(L):
        s0, s1 = link_start[li], link_start[li + 1]
        if s1 > s0:
            bpos[li], brad[li] = _bounding_sphere(pos[s0:s1], rad[s0:s1])
            # groups of neighbouring spheres along the link's principal direction
            order = np.arange(s0, s1)
            if s1 - s0 > GROUP_SIZE:
                X = pos[s0:s1] - pos[s0:s1].mean(axis=0)
                axis = np.linalg.svd(X, full_matrices=False)[2][0]
                order = s0 + np.argsort(X @ axis, kind="stable")
            for c0 in range(0, s1 - s0, GROUP_SIZE):
                idx = order[c0 : c0 + GROUP_SIZE]
                c, r = _bounding_sphere(pos[idx], rad[idx])
                g_pos.append(c)
                g_rad.append(r)
                group_of[s0 + c0 : s0 + c0 + idx.shape[0]] = len(g_rad) - 1
                g_start.append(g_start[-1] + idx.shape[0])
            # spheres reordered so that each group is contiguous (pairs remapped below)
            pos[s0:s1], rad[s0:s1] = pos[order].copy(), rad[order].copy()
            remap[order] = np.arange(s0, s1)
        link_groups.append(len(g_rad))
    # pairs: (lower, higher) link first, sorted by link pair, then group pair
    pairs = remap[pairs]
    swap = link[pairs[:, 0]] > link[pairs[:, 1]]
    pairs = np.where(swap[:, None], pairs[:, ::-1], pairs)
    la, lb = link[pairs[:, 0]], link[pairs[:, 1]]
    ga, gb = group_of[pairs[:, 0]], group_of[pairs[:, 1]]
    order = np.lexsort((gb, ga, lb, la))
    pairs, la, lb, ga, gb = pairs[order], la[order], lb[order], ga[order], gb[order]
    G = len(g_rad)
    gkey, gp_start = _nest(ga * G + gb)
    group_pairs = np.stack([gkey // G, gkey % G], axis=1).astype(np.int64).reshape(-1, 2)
    glink = link[np.asarray(g_start[:-1], np.int64)] if G else np.zeros(0, np.int64)
    lkey, lp_start = _nest(glink[group_pairs[:, 0]] * L + glink[group_pairs[:, 1]])
    link_pairs = np.stack([lkey // L, lkey % L], axis=1).astype(np.int64).reshape(-1, 2)
    own = model.static.transformed(T_world_root)
    obs = obstacles if obstacles is not None else Primitives.empty()
    prims = own.concat(obs)
    mask = np.concatenate([lmask, np.ones((L, len(obs)), bool)], axis=1)
    T_inv = np.array([np.linalg.inv(T) for T in prims.T_frame_prim]).reshape(-1, 4, 4)
    if field is None:
        grid, origin, res, off, use = np.zeros((2, 2, 2)), np.zeros(3), 1.0, 0.0, False
    else:
        grid, origin, res, off = field.dist, field.origin, field.resolution, field.offset
        use = True
    return CollisionScene(
        sphere_link=np.concatenate([link, np.arange(L), glink]).astype(np.int64),
        sphere_pos=np.ascontiguousarray(np.concatenate([pos, bpos, np.reshape(g_pos, (G, 3))])),
        radii=np.ascontiguousarray(rad),
        bound_r=brad,
        group_r=np.array(g_rad),
        link_groups=np.array(link_groups, np.int64),
        group_start=np.array(g_start, np.int64),
        pairs=np.ascontiguousarray(pairs, dtype=np.int64),
        group_pairs=group_pairs,
        gp_start=gp_start,
        link_pairs=link_pairs,
        lp_start=lp_start,
        grid=grid,
        origin=origin,
        resolution=res,
        offset=off,
        use_grid=use,
        prim_kind=np.ascontiguousarray(prims.kind, dtype=np.int64),
        T_prim_world=T_inv,
        prim_size=np.ascontiguousarray(prims.size),
        prim_center=np.ascontiguousarray(prims.T_frame_prim[:, :3, 3]).reshape(-1, 3),
        prim_bound=_primitive_bounds(prims),
        prim_mask=np.ascontiguousarray(mask),
        T_world_root=np.asarray(T_world_root, dtype=np.float64),
    )


def remove_robot_points(
    model: RobotModel,
    q: F64,
    T_world_root: F64,
    points_world: F64,
    padding: float = 0.03,
    attached_spheres_tip: F64 | None = None,
) -> F64:
    """Points (m, 3) in world with those on the robot itself removed: inside a collision sphere
    of the arm at configuration ``q`` (n,), one of ``attached_spheres_tip`` (A, 4: x, y, z, r
    m in the tip frame — a held part) or one of its static shapes (base, pole, kit boxes), each
    grown by ``padding`` m. Sensor clouds see the robot; the planner knows it already (spheres
    and analytic shapes), so it must not become an obstacle in the field."""
    p = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
    if p.shape[0] == 0:
        return p.copy()
    q = np.asarray(q, float)
    c = sphere_centers(model, q[None], T_world_root)[0]
    r = model.sphere_radius
    if attached_spheres_tip is not None and len(attached_spheres_tip):
        att = np.asarray(attached_spheres_tip, dtype=np.float64).reshape(-1, 4)
        T_tip = fk_tip(model, q, T_world_root)
        c = np.vstack([c, att[:, :3] @ T_tip[:3, :3].T + T_tip[:3, 3]])
        r = np.r_[r, att[:, 3]]
    keep = np.ones(p.shape[0], bool)
    r2 = (r + padding) ** 2
    for k in range(0, p.shape[0], 20000):  # bounded memory: (chunk, S)
        d2 = ((p[k : k + 20000, None] - c[None]) ** 2).sum(axis=2)
        keep[k : k + 20000] = ~(d2 <= r2).any(axis=1)
    if len(model.static):
        d = primitive_distances(model.static.transformed(T_world_root), p[keep])
        idx = np.flatnonzero(keep)
        keep[idx[(d <= padding).any(axis=1)]] = False
    return p[keep]
