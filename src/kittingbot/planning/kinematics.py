"""Forward kinematics (batched numba kernels), geometric Jacobian and multi-seed DLS IK.

Kernels write into preallocated outputs and allocate nothing. Link poses are stored as (4, 4)
homogeneous matrices; ``Ts_world_link`` has shape (M, n + 1, 4, 4) for M configurations.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba as nb
import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from kittingbot.planning.robot_model.model import RobotModel

F64 = NDArray[np.float64]


@nb.njit(cache=True, fastmath=False)
def fk_links_kernel(q, T_world_root, T_prev, jtype, axis, jpos, qref, out):  # pragma: no cover
    """Link poses ``out`` (M, n+1, 4, 4) in world for configurations ``q`` (M, n)."""
    M, n = q.shape
    for m in range(M):
        for r in range(4):
            for c in range(4):
                out[m, 0, r, c] = T_world_root[r, c]
        for i in range(n):
            P = out[m, i]
            A = T_prev[i]
            C = out[m, i + 1]
            # W = P @ A (rigid, last row 0 0 0 1), stored in C
            for r in range(3):
                for c in range(4):
                    s = P[r, 0] * A[0, c] + P[r, 1] * A[1, c] + P[r, 2] * A[2, c]
                    if c == 3:
                        s += P[r, 3]
                    C[r, c] = s
            C[3, 0] = 0.0
            C[3, 1] = 0.0
            C[3, 2] = 0.0
            C[3, 3] = 1.0
            th = q[m, i] - qref[i]
            ax, ay, az = axis[i, 0], axis[i, 1], axis[i, 2]
            if jtype[i] == 0:
                ct = np.cos(th)
                st = np.sin(th)
                vt = 1.0 - ct
                r00 = ct + ax * ax * vt
                r01 = ax * ay * vt - az * st
                r02 = ax * az * vt + ay * st
                r10 = ay * ax * vt + az * st
                r11 = ct + ay * ay * vt
                r12 = ay * az * vt - ax * st
                r20 = az * ax * vt - ay * st
                r21 = az * ay * vt + ax * st
                r22 = ct + az * az * vt
                px, py, pz = jpos[i, 0], jpos[i, 1], jpos[i, 2]
                tx = px - (r00 * px + r01 * py + r02 * pz)
                ty = py - (r10 * px + r11 * py + r12 * pz)
                tz = pz - (r20 * px + r21 * py + r22 * pz)
                for r in range(3):
                    w0, w1, w2, w3 = C[r, 0], C[r, 1], C[r, 2], C[r, 3]
                    C[r, 0] = w0 * r00 + w1 * r10 + w2 * r20
                    C[r, 1] = w0 * r01 + w1 * r11 + w2 * r21
                    C[r, 2] = w0 * r02 + w1 * r12 + w2 * r22
                    C[r, 3] = w0 * tx + w1 * ty + w2 * tz + w3
            else:
                for r in range(3):
                    C[r, 3] += (C[r, 0] * ax + C[r, 1] * ay + C[r, 2] * az) * th


@nb.njit(cache=True)
def spheres_kernel(Ts, sphere_link, sphere_pos, out):  # pragma: no cover
    """Sphere centres ``out`` (M, S, 3) in world from link poses ``Ts`` (M, n+1, 4, 4)."""
    M = Ts.shape[0]
    S = sphere_link.shape[0]
    for m in range(M):
        for s in range(S):
            T = Ts[m, sphere_link[s]]
            x, y, z = sphere_pos[s, 0], sphere_pos[s, 1], sphere_pos[s, 2]
            for r in range(3):
                out[m, s, r] = T[r, 0] * x + T[r, 1] * y + T[r, 2] * z + T[r, 3]


@nb.njit(cache=True)
def tip_kernel(Ts, T_link_tip, out):  # pragma: no cover
    """Tip poses ``out`` (M, 4, 4) in world from link poses ``Ts`` (M, n+1, 4, 4)."""
    M, L = Ts.shape[0], Ts.shape[1]
    for m in range(M):
        T = Ts[m, L - 1]
        for r in range(3):
            for c in range(4):
                s = (
                    T[r, 0] * T_link_tip[0, c]
                    + T[r, 1] * T_link_tip[1, c]
                    + T[r, 2] * T_link_tip[2, c]
                )
                if c == 3:
                    s += T[r, 3]
                out[m, r, c] = s
        out[m, 3, 0] = 0.0
        out[m, 3, 1] = 0.0
        out[m, 3, 2] = 0.0
        out[m, 3, 3] = 1.0


@nb.njit(cache=True)
def jacobian_kernel(Ts, T_tip, jtype, axis, jpos, out):  # pragma: no cover
    """Geometric Jacobians ``out`` (M, 6, n) of the tip in world: rows (v, ω)."""
    M = Ts.shape[0]
    n = jtype.shape[0]
    for m in range(M):
        px, py, pz = T_tip[m, 0, 3], T_tip[m, 1, 3], T_tip[m, 2, 3]
        for i in range(n):
            T = Ts[m, i + 1]
            zx = T[0, 0] * axis[i, 0] + T[0, 1] * axis[i, 1] + T[0, 2] * axis[i, 2]
            zy = T[1, 0] * axis[i, 0] + T[1, 1] * axis[i, 1] + T[1, 2] * axis[i, 2]
            zz = T[2, 0] * axis[i, 0] + T[2, 1] * axis[i, 1] + T[2, 2] * axis[i, 2]
            if jtype[i] == 0:
                a = jpos[i]
                ox = T[0, 0] * a[0] + T[0, 1] * a[1] + T[0, 2] * a[2] + T[0, 3]
                oy = T[1, 0] * a[0] + T[1, 1] * a[1] + T[1, 2] * a[2] + T[1, 3]
                oz = T[2, 0] * a[0] + T[2, 1] * a[1] + T[2, 2] * a[2] + T[2, 3]
                rx, ry, rz = px - ox, py - oy, pz - oz
                out[m, 0, i] = zy * rz - zz * ry
                out[m, 1, i] = zz * rx - zx * rz
                out[m, 2, i] = zx * ry - zy * rx
                out[m, 3, i] = zx
                out[m, 4, i] = zy
                out[m, 5, i] = zz
            else:
                out[m, 0, i] = zx
                out[m, 1, i] = zy
                out[m, 2, i] = zz
                out[m, 3, i] = 0.0
                out[m, 4, i] = 0.0
                out[m, 5, i] = 0.0


@nb.njit(cache=True)
def _rot_err(Rg, T, out):  # pragma: no cover
    """Rotation vector (3,) in world taking T's rotation to Rg (log map of Rg Rᵀ)."""
    Re = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            Re[i, j] = Rg[i, 0] * T[j, 0] + Rg[i, 1] * T[j, 1] + Rg[i, 2] * T[j, 2]
    vx = 0.5 * (Re[2, 1] - Re[1, 2])
    vy = 0.5 * (Re[0, 2] - Re[2, 0])
    vz = 0.5 * (Re[1, 0] - Re[0, 1])
    c = 0.5 * (Re[0, 0] + Re[1, 1] + Re[2, 2] - 1.0)
    s = np.sqrt(vx * vx + vy * vy + vz * vz)
    th = np.arctan2(s, c)
    if s > 1e-9:
        f = th / s
        out[0], out[1], out[2] = vx * f, vy * f, vz * f
    elif c > 0:
        out[0], out[1], out[2] = vx, vy, vz
    else:
        j = 0
        for k in range(1, 3):
            if Re[k, k] > Re[j, j]:
                j = k
        nrm = 0.0
        for k in range(3):
            a = 0.5 * (Re[k, j] + (1.0 if k == j else 0.0))
            out[k] = a
            nrm += a * a
        nrm = np.sqrt(nrm)
        for k in range(3):
            out[k] *= th / nrm


# fmt: off
@nb.njit(cache=True)
def _dls_kernel(
    q, T0, T_prev, jtype, axis, jpos, qref, T_link_tip, p_goal, R_goal, W, damping, max_iters,
    pos_tol, rot_tol, lower, upper, Ts, tip, J, iters,
):  # pragma: no cover
    """Damped least squares from each row of ``q`` (S, n) (updated in place)."""
    S, n = q.shape
    e = np.empty(6)
    rv = np.empty(3)
    A = np.empty((6, 6))
    dq = np.empty(n)
    for si in range(S):
        err_prev = np.inf
        for it in range(max_iters):
            iters[si] = it + 1
            fk_links_kernel(q[si:si + 1], T0, T_prev, jtype, axis, jpos, qref, Ts)
            tip_kernel(Ts, T_link_tip, tip)
            jacobian_kernel(Ts, tip, jtype, axis, jpos, J)
            for r in range(3):
                e[r] = p_goal[r] - tip[0, r, 3]
            _rot_err(R_goal, tip[0], rv)
            e[3], e[4], e[5] = rv[0], rv[1], rv[2]
            ep = np.sqrt(e[0] ** 2 + e[1] ** 2 + e[2] ** 2)
            er = np.sqrt(e[3] ** 2 + e[4] ** 2 + e[5] ** 2)
            err = 0.0
            for r in range(6):
                err += (W[r] * e[r]) ** 2
            if (ep < pos_tol and er < rot_tol) or abs(err_prev - err) < 1e-18:
                break
            err_prev = err
            for r in range(6):
                for c in range(6):
                    acc = 0.0
                    for k in range(n):
                        acc += J[0, r, k] * J[0, c, k]
                    A[r, c] = W[r] * W[c] * acc + (damping * damping if r == c else 0.0)
                e[r] *= W[r]
            y = np.linalg.solve(A, e)
            for k in range(n):
                d = 0.0
                for r in range(6):
                    d += W[r] * J[0, r, k] * y[r]
                dq[k] = d
            mx = 0.0
            for k in range(n):
                mx = max(mx, abs(dq[k]))
            scale = min(1.0, 0.3 / max(mx, 1e-12))
            for k in range(n):
                q[si, k] = min(max(q[si, k] + scale * dq[k], lower[k]), upper[k])
# fmt: on


def fk_links(
    model: RobotModel, q: F64, T_world_root: F64 | None = None, out: F64 | None = None
) -> F64:
    """Link poses (M, n+1, 4, 4) in world for configurations ``q`` (M, n); (n,) → (n+1, 4, 4)."""
    q2 = np.ascontiguousarray(np.atleast_2d(q), dtype=np.float64)
    if q2.shape[1] != model.dof:
        raise ValueError(f"q has {q2.shape[1]} columns, the model has {model.dof} joints")
    T0 = np.eye(4) if T_world_root is None else np.ascontiguousarray(T_world_root, np.float64)
    if out is None:
        out = np.empty((q2.shape[0], model.dof + 1, 4, 4))
    fk_links_kernel(
        q2,
        T0,
        model.T_prev_link,
        model.joint_type,
        model.joint_axis,
        model.joint_pos,
        model.q_ref,
        out,
    )
    return out if np.ndim(q) == 2 else out[0]


def fk_tip(model: RobotModel, q: F64, T_world_root: F64 | None = None) -> F64:
    """Tip poses (M, 4, 4) in world for ``q`` (M, n) (or (n,) → (4, 4))."""
    Ts = fk_links(model, np.atleast_2d(q), T_world_root)
    out = np.empty((Ts.shape[0], 4, 4))
    tip_kernel(Ts, model.T_link_tip, out)
    return out if np.ndim(q) == 2 else out[0]


def sphere_centers(model: RobotModel, q: F64, T_world_root: F64 | None = None) -> F64:
    """Collision sphere centres (M, S, 3) in world for ``q`` (M, n)."""
    Ts = fk_links(model, np.atleast_2d(q), T_world_root)
    out = np.empty((Ts.shape[0], model.n_spheres, 3))
    spheres_kernel(Ts, model.sphere_link, model.sphere_pos, out)
    return out


def jacobian(model: RobotModel, q: F64, T_world_root: F64 | None = None) -> F64:
    """Geometric tip Jacobian (M, 6, n) in world (rows: linear, angular) for ``q`` (M, n)."""
    q2 = np.atleast_2d(q)
    Ts = fk_links(model, q2, T_world_root)
    T_tip = np.empty((Ts.shape[0], 4, 4))
    tip_kernel(Ts, model.T_link_tip, T_tip)
    out = np.empty((Ts.shape[0], 6, model.dof))
    jacobian_kernel(Ts, T_tip, model.joint_type, model.joint_axis, model.joint_pos, out)
    return out if np.ndim(q) == 2 else out[0]


def rotation_error(R_goal: F64, R: F64) -> F64:
    """Rotation vectors (M, 3) in world taking ``R`` (M, 3, 3) to ``R_goal`` (3, 3) (log map)."""
    Re = R_goal[None] @ np.transpose(R, (0, 2, 1))
    v = 0.5 * np.stack(
        [Re[:, 2, 1] - Re[:, 1, 2], Re[:, 0, 2] - Re[:, 2, 0], Re[:, 1, 0] - Re[:, 0, 1]], axis=1
    )
    c = (np.trace(Re, axis1=1, axis2=2) - 1.0) / 2.0
    s = np.linalg.norm(v, axis=1)
    th = np.arctan2(s, c)
    scale = np.where(s > 1e-9, th / np.maximum(s, 1e-12), 1.0)
    out = v * scale[:, None]
    near_pi = (th > np.pi - 1e-3) & (s < 1e-3)
    if np.any(near_pi):
        # axis from the largest diagonal column of (Re + I) / 2
        for k in np.flatnonzero(near_pi):
            B = (Re[k] + np.eye(3)) / 2
            j = int(np.argmax(np.diag(B)))
            a = B[:, j] / np.sqrt(max(B[j, j], 1e-12))
            out[k] = a / np.linalg.norm(a) * th[k]
    return out


@dataclass(frozen=True)
class IKResult:
    """IK outcome. ``q`` (n,) the best solution found (rad/m); ``position_error`` m and
    ``rotation_error`` rad of the tip at ``q``; ``success`` if both are within tolerance;
    ``solutions`` (m, n) every converged seed, best first."""

    success: bool
    q: F64
    position_error: float
    rotation_error: float
    solutions: F64
    iterations: int


def solve_ik(
    model: RobotModel,
    T_world_tip_goal: F64,
    rng: np.random.Generator,
    *,
    q_seed: F64 | None = None,
    T_world_root: F64 | None = None,
    n_seeds: int = 12,
    max_iters: int = 150,
    damping: float = 0.05,
    pos_tol: float = 1e-4,
    rot_tol: float = 1e-3,
    orientation_weight: float = 0.5,
) -> IKResult:
    """Damped-least-squares IK for a tip pose goal (4, 4) in world, from several seeds at once.

    Seeds: ``q_seed`` (if given), ``q_seed`` swung about the first joint toward the goal, three
    perturbations of these (with ≥ 8 seeds) and uniform samples inside the limits. Steps are
    clamped to the limits and to 0.3 rad. Converged solutions are ranked by the time to reach
    them from ``q_seed`` (or the middle of the limits) at the speed limits, those within 0.1 rad
    of a limit last, so the kept one is the closest.
    """
    n = model.dof
    seeds = rng.uniform(model.lower, model.upper, size=(n_seeds, n))
    if q_seed is not None:
        seeds[0] = model.clip(np.asarray(q_seed, dtype=np.float64))
        k = 1
        if n_seeds > 1 and model.joint_type[0] == 0:
            seeds[1] = _swing_seed(model, seeds[0], T_world_tip_goal[:3, 3], T_world_root)
            k = 2
        # a few seeds near the start keep its arm configuration (elbow and wrist branch)
        n_local = min(3, n_seeds - k) if n_seeds >= 8 else 0
        span = model.upper - model.lower
        for i in range(k, k + n_local):
            seeds[i] = model.clip(seeds[i % k] + rng.normal(0.0, 0.05, n) * span)
    q = seeds.copy()
    p_goal = T_world_tip_goal[:3, 3]
    R_goal = T_world_tip_goal[:3, :3]
    W = np.array([1.0, 1.0, 1.0, orientation_weight, orientation_weight, orientation_weight])
    T0 = np.eye(4) if T_world_root is None else np.ascontiguousarray(T_world_root, np.float64)
    iters = np.zeros(n_seeds, np.int64)
    _dls_kernel(
        q,
        T0,
        model.T_prev_link,
        model.joint_type,
        model.joint_axis,
        model.joint_pos,
        model.q_ref,
        model.T_link_tip,
        np.ascontiguousarray(p_goal),
        np.ascontiguousarray(R_goal),
        W,
        damping,
        max_iters,
        pos_tol,
        rot_tol,
        model.lower,
        model.upper,
        np.empty((1, n + 1, 4, 4)),
        np.empty((1, 4, 4)),
        np.empty((1, 6, n)),
        iters,
    )
    it = int(iters.max())
    T = fk_tip(model, q, T_world_root)
    ep = np.linalg.norm(p_goal[None] - T[:, :3, 3], axis=1)
    er = np.linalg.norm(rotation_error(R_goal, T[:, :3, :3]), axis=1)
    ok = (ep < pos_tol) & (er < rot_tol)
    ref = seeds[0] if q_seed is not None else (model.lower + model.upper) / 2
    if np.any(ok):
        sol = q[ok]
        # rank: time to get there at the speed limits, plus 1 s for a joint within 0.1 rad of a
        # limit (such goals leave the optimizer no room)
        near = np.any((sol < model.lower + 0.1) | (sol > model.upper - 0.1), axis=1)
        order = np.argsort(np.abs((sol - ref) / model.v_max).max(axis=1) + near)
        sol = sol[order]
        k = int(np.flatnonzero(ok)[order[0]])
    else:
        sol = np.zeros((0, n))
        k = int(np.argmin(ep + er))
    return IKResult(bool(np.any(ok)), q[k].copy(), float(ep[k]), float(er[k]), sol, it)


def _swing_seed(model: RobotModel, q: F64, p_goal_world: F64, T_world_root: F64 | None) -> F64:
    """``q`` with the first (hinge) joint turned by the azimuth from the current tip to the goal
    about that joint's axis (kept inside its limits)."""
    Ts = fk_links(model, q, T_world_root)
    T1 = Ts[1]
    z = T1[:3, :3] @ model.joint_axis[0]
    o = T1[:3, :3] @ model.joint_pos[0] + T1[:3, 3]
    tip = fk_tip(model, q, T_world_root)[:3, 3]

    def flat(p: F64) -> F64:
        d = p - o
        return d - z * (d @ z)

    a, b = flat(tip), flat(np.asarray(p_goal_world, float))
    if np.linalg.norm(a) < 1e-6 or np.linalg.norm(b) < 1e-6:
        return q.copy()
    dth = float(np.arctan2(np.cross(a, b) @ z, a @ b))
    out = q.copy()
    for cand in (q[0] + dth, q[0] + dth - 2 * np.pi, q[0] + dth + 2 * np.pi):
        if model.lower[0] <= cand <= model.upper[0]:
            out[0] = cand
            break
    else:
        out[0] = float(np.clip(q[0] + dth, model.lower[0], model.upper[0]))
    return out


def project_tool_axis(
    model: RobotModel,
    q: F64,
    axis_tip: F64,
    axis_world: F64,
    max_angle: float,
    T_world_root: F64 | None = None,
    iters: int = 30,
    damping: float = 0.05,
) -> F64:
    """Configurations (M, n) moved (damped least squares, smallest joint motion) until the tip
    direction ``axis_tip`` (3,) (tip frame) is within ``max_angle`` rad of ``axis_world`` (3,);
    clipped to the limits. Rows that do not get there are returned as far as they got."""
    qq = np.array(np.atleast_2d(q), dtype=np.float64)
    a_tip = np.asarray(axis_tip, float) / np.linalg.norm(axis_tip)
    b = np.asarray(axis_world, float) / np.linalg.norm(axis_world)
    target = 0.8 * max_angle
    for _ in range(iters):
        J = jacobian(model, qq, T_world_root)[:, 3:]  # (M, 3, n)
        a = fk_tip(model, qq, T_world_root)[:, :3, :3] @ a_tip  # (M, 3)
        ang = np.arccos(np.clip(a @ b, -1.0, 1.0))
        bad = ang > max_angle
        if not np.any(bad):
            break
        axis = np.cross(a, b)
        nrm = np.linalg.norm(axis, axis=1, keepdims=True)
        axis = np.where(nrm > 1e-9, axis / np.maximum(nrm, 1e-12), np.cross(a, [1.0, 0.0, 0.0]))
        w = axis * (ang - target)[:, None] * bad[:, None]  # rotate a toward b
        JJt = J @ np.transpose(J, (0, 2, 1)) + damping**2 * np.eye(3)
        dq = np.einsum("kji,kj->ki", J, np.linalg.solve(JJt, w[..., None])[..., 0])
        dq *= np.minimum(1.0, 0.3 / np.maximum(np.abs(dq).max(axis=1, keepdims=True), 1e-12))
        qq = model.clip(qq + dq)
    return qq


def swing_poses(
    model: RobotModel, q_start: F64, T_world_tip_goal: F64, n: int, T_world_root: F64 | None = None
) -> F64:
    """Tip poses (n, 4, 4) from the tip at ``q_start`` to the goal, interpolated in cylindrical
    coordinates about the first joint's axis (azimuth, radius and height linearly; orientation
    turned with the azimuth, the rest slerped): the way an arm swings, not through itself. The
    azimuth goes the way the first joint can turn within its limits."""
    from scipy.spatial.transform import Rotation, Slerp

    T1 = fk_links(model, q_start, T_world_root)[1]
    z = T1[:3, :3] @ model.joint_axis[0]
    o = T1[:3, :3] @ model.joint_pos[0] + T1[:3, 3]
    T_a = fk_tip(model, q_start, T_world_root)
    T_b = np.asarray(T_world_tip_goal, dtype=np.float64)
    x = np.cross(z, [1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)

    def cyl(p: F64) -> tuple[float, float, float]:
        d = p - o
        return float(np.arctan2(d @ y, d @ x)), float(np.hypot(d @ x, d @ y)), float(d @ z)

    (fa, ra, ha), (fb, rb, hb) = cyl(T_a[:3, 3]), cyl(T_b[:3, 3])
    dphi = float((fb - fa + np.pi) % (2 * np.pi) - np.pi)
    if model.joint_type[0] == 0:  # swing the way the first joint can go (it turns about z)
        for d in sorted((dphi, dphi - 2 * np.pi, dphi + 2 * np.pi), key=abs):
            if model.lower[0] <= q_start[0] + d <= model.upper[0]:
                dphi = d
                break
    s = np.linspace(0.0, 1.0, n)
    turn = Rotation.from_rotvec(np.outer(s * dphi, z))
    R_b0 = Rotation.from_rotvec(-dphi * z) * Rotation.from_matrix(T_b[:3, :3])
    residual = Slerp([0.0, 1.0], Rotation.concatenate([Rotation.from_matrix(T_a[:3, :3]), R_b0]))
    R = (turn * residual(s)).as_matrix()
    phi, r, h = fa + s * dphi, ra + s * (rb - ra), ha + s * (hb - ha)
    p = o + np.outer(r * np.cos(phi), x) + np.outer(r * np.sin(phi), y) + np.outer(h, z)
    out = np.tile(np.eye(4), (n, 1, 1))
    out[:, :3, :3] = R
    out[:, :3, 3] = p
    out[-1] = T_b
    return out


def track_poses(
    model: RobotModel,
    q_start: F64,
    T_world_tips: F64,
    T_world_root: F64 | None = None,
    iters: int = 40,
    damping: float = 0.05,
    pos_tol: float = 1e-4,
    rot_tol: float = 1e-3,
) -> tuple[F64, F64, F64]:
    """Configurations (m, n) following tip poses (m, 4, 4) by DLS, each step seeded with the
    previous solution (so the arm keeps its configuration branch); and the position (m,) m and
    rotation (m,) rad errors left."""
    n = model.dof
    T0 = np.eye(4) if T_world_root is None else np.ascontiguousarray(T_world_root, np.float64)
    W = np.ones(6)
    Q = np.empty((T_world_tips.shape[0], n))
    q = np.ascontiguousarray(np.asarray(q_start, dtype=np.float64)[None].copy())
    buf = (np.empty((1, n + 1, 4, 4)), np.empty((1, 4, 4)), np.empty((1, 6, n)))
    iters_out = np.zeros(1, np.int64)
    for k, T in enumerate(T_world_tips):
        _dls_kernel(
            q,
            T0,
            model.T_prev_link,
            model.joint_type,
            model.joint_axis,
            model.joint_pos,
            model.q_ref,
            model.T_link_tip,
            np.ascontiguousarray(T[:3, 3]),
            np.ascontiguousarray(T[:3, :3]),
            W,
            damping,
            iters,
            pos_tol,
            rot_tol,
            model.lower,
            model.upper,
            *buf,
            iters_out,
        )
        Q[k] = q[0]
    T_reached = fk_tip(model, Q, T_world_root)
    ep = np.linalg.norm(T_world_tips[:, :3, 3] - T_reached[:, :3, 3], axis=1)
    er = np.linalg.norm(rotation_error_batch(T_world_tips[:, :3, :3], T_reached[:, :3, :3]), axis=1)
    return Q, ep, er


def rotation_error_batch(R_goal: F64, R: F64) -> F64:
    """Rotation vectors (M, 3) taking each ``R[k]`` to ``R_goal[k]`` (both (M, 3, 3))."""
    return np.stack([rotation_error(Rg, Rk[None])[0] for Rg, Rk in zip(R_goal, R, strict=True)])
