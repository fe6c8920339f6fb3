"""Batched evaluation of configurations, paths and rollouts on a planning problem.

FK, sphere centres, clearances (and tip poses) with preallocated buffers; validity of one
configuration and of a path. Shared by SMTO, its sampling fallback and the baselines.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from kittingbot.planning.costs import (
    RolloutBatch,
    constraint_slack,
    constraint_violation,
    keyframe_motion,
    transition_durations,
)
from kittingbot.planning.dynamics import inverse_dynamics
from kittingbot.planning.kinematics import fk_links_kernel, spheres_kernel, tip_kernel
from kittingbot.planning.records import PlanningProblem

F64 = NDArray[np.float64]


class Evaluator:
    """Batched FK → spheres → clearances (and tip poses) with preallocated buffers."""

    def __init__(self, problem: PlanningProblem, max_configs: int) -> None:
        self.p = problem
        self.need_tip = problem.constraint is not None
        self._alloc(max_configs)
        self.n = problem.model.dof
        self.eps = problem.config.safety_distance

    def _alloc(self, M: int) -> None:
        m, sc = self.p.model, self.p.scene
        self.cap = M
        self.Ts = np.empty((M, m.dof + 1, 4, 4))
        self.centers = np.empty((M, sc.sphere_link.shape[0], 3))
        self.tips = np.empty((M, 4, 4))
        self.env = np.empty(M)
        self.slf = np.empty(M)
        self.pen = np.empty(M)

    def configs(self, q: F64) -> tuple[F64, F64, F64 | None]:
        """Clearance (M,), penetration (M,) and tip poses (M, 4, 4) (or None) for q (M, n)."""
        M = q.shape[0]
        if self.cap < M:
            self._alloc(M)
        m, sc = self.p.model, self.p.scene
        Ts, C = self.Ts[:M], self.centers[:M]
        fk_links_kernel(
            np.ascontiguousarray(q),
            sc.T_world_root,
            m.T_prev_link,
            m.joint_type,
            m.joint_axis,
            m.joint_pos,
            m.q_ref,
            Ts,
        )
        spheres_kernel(Ts, sc.sphere_link, sc.sphere_pos, C)
        sc.clearances(C, self.eps, (self.env[:M], self.slf[:M], self.pen[:M]))
        tips = None
        if self.need_tip:
            tip_kernel(Ts, m.T_link_tip, self.tips[:M])
            tips = self.tips[:M].copy()
        return np.minimum(self.env[:M], self.slf[:M]), self.pen[:M].copy(), tips

    def rollouts(self, theta: F64, B: F64, per_segment: int) -> RolloutBatch:
        """Evaluate keyframes (K, N, n) on the spline points ``B`` (D, N)."""
        K, _, n = theta.shape
        dense = B[None] @ theta  # (K, D, n)
        clear, pen, tips = self.configs(dense.reshape(-1, n))
        D = B.shape[0]
        return RolloutBatch(
            theta=theta,
            dense=dense,
            per_segment=per_segment,
            clearance=clear.reshape(K, D),
            penetration=pen.reshape(K, D),
            T_world_tip=None if tips is None else tips.reshape(K, D, 4, 4),
            dt=transition_durations(dense, per_segment, self.p.model.v_max),
            torque_fn=self._torques,
        )

    def _torques(self, theta: F64, dt: F64) -> F64:
        m = self.p.model
        qd, qdd = keyframe_motion(theta, dt, m.a_max)
        K, N, n = theta.shape
        tau = inverse_dynamics(
            m,
            theta.reshape(-1, n),
            qd.reshape(-1, n),
            qdd.reshape(-1, n),
            gravity_root=self.p.gravity_root,
            params=self.p.inertia,
        )
        return tau.reshape(K, N, n)


def config_ok(problem: PlanningProblem, ev: Evaluator, q: F64) -> tuple[bool, float, str]:
    """Whether one configuration is collision-free, inside the limits and meets the constraint."""
    m = problem.model
    clear, _, tips = ev.configs(q[None])
    if not m.within_limits(q):
        return False, float(clear[0]), "outside the joint limits"
    if clear[0] < 0:
        return False, float(clear[0]), f"in collision (clearance {clear[0]:.3f} m)"
    if problem.constraint is not None and tips is not None:
        ang, dist = constraint_violation(problem.constraint, tips)
        if ang[0] > 1e-6 or dist[0] > 1e-6:
            return (
                False,
                float(clear[0]),
                (
                    f"outside the path constraint (angle excess "
                    f"{ang[0]:.3f} rad, box distance {dist[0]:.3f} m)"
                ),
            )
    return True, float(clear[0]), ""


def path_check(
    problem: PlanningProblem, ev: Evaluator, q: F64, with_margin: bool = False
) -> tuple[bool, float, int, str]:
    """Validity of configurations (M, n) along a path: (ok, min clearance, first bad, reason).

    ``with_margin`` (the planner's own acceptance test) asks the interior points for a sphere
    clearance of ``config.validity_margin`` m and a constraint slack of
    ``config.constraint_margin`` (both lowered to what the start and goal have), so that the
    final, denser check does not fail on what lies between the points checked here.
    """
    m, cfg = problem.model, problem.config
    clear, _, tips = ev.configs(q)
    slack = (
        constraint_slack(problem.constraint, tips)
        if problem.constraint is not None and tips is not None
        else np.full(len(q), np.inf)
    )
    need_c = np.zeros(len(q))
    need_s = np.full(len(q), -1e-6)
    if with_margin and len(q) > 2:
        need_c[1:-1] = max(0.0, min(cfg.validity_margin, clear[0], clear[-1]))
        need_s[1:-1] = max(0.0, min(cfg.constraint_margin, slack[0], slack[-1]))
    bad = clear < need_c
    lim = np.any((q < m.lower - 1e-9) | (q > m.upper + 1e-9), axis=1)
    cons = slack < need_s
    allbad = bad | lim | cons
    if not np.any(allbad):
        return True, float(clear.min()), -1, ""
    i = int(np.argmax(allbad))
    if lim[i]:
        reason = "joint limit exceeded"
    elif cons[i]:
        reason = f"path constraint violated (slack {slack[i]:.4f})"
    else:
        reason = f"sphere collision (clearance {clear[i]:.4f} m)"
    return False, float(clear.min()), i, reason
