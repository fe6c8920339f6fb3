"""Records of the planning robot model: joint limits and the serial arm with its spheres.

The chain runs from a root body (e.g. ``base``; its own joints are outside the chain) to a tip
(a site or a body, e.g. ``tcp``). Links are numbered 0..n: link 0 is what sits between the root
and the first joint (e.g. ``iiwa_link_0``), link i (i ≥ 1) is the body carrying joint i plus every
body fixed to it (a gripper, fingers with their joints held at given values). Everything else in
the root's subtree (base, pole, kit boxes) becomes static primitives in the root frame.

FK convention (MJCF and URDF both map to it): ``T_root_link[i] = T_root_link[i-1] @
T_prev_link[i] @ M_i(q_i - q_ref_i)`` with ``M_i`` the rotation about ``joint_axis[i]`` through
``joint_pos[i]`` (hinge) or the translation along it (slide), both in link i's frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from kittingbot.planning.primitives import Primitives

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

HINGE = 0
SLIDE = 1


@dataclass(frozen=True)
class JointLimits:
    """Limits of one joint beyond its position range."""

    velocity: float
    """Largest speed, rad/s (hinge) or m/s (slide)."""
    acceleration: float
    """Largest acceleration, rad/s² or m/s²."""
    effort: float = math.inf
    """Largest torque or force, N·m or N (inf: take the file's)."""


def _no_index() -> I64:
    return np.zeros(0, np.int64)


@dataclass(frozen=True)
class RobotModel:
    """Kinematics, limits, inertia and collision spheres of a serial arm with n joints.

    Chain (link frames 0..n, see the module doc; link 0's frame is the root frame):
    ``T_prev_link`` (n, 4, 4) (entry 0 is link 0 → link 1); ``joint_type`` (n,)
    ``HINGE``/``SLIDE``; ``joint_axis`` (n, 3) unit, ``joint_pos`` (n, 3) m, both in the joint's
    link frame; ``q_ref`` (n,) the joint value of the zero-transform configuration;
    ``T_link_tip`` (4, 4) the tip in link n.
    Limits (n,): ``lower``, ``upper`` rad/m; ``v_max``, ``a_max``, ``tau_max``.
    Inertia per link 1..n (fixed descendants merged): ``mass`` (n,) kg, ``com`` (n, 3) m in the
    link frame, ``inertia`` (n, 3, 3) kg·m² about the COM in the link frame; ``armature`` and
    ``damping`` (n,) as MuJoCo adds them to the joint torque.
    Collision: ``sphere_link`` (S,) link index 0..n, ``sphere_pos`` (S, 3) m in that link's frame,
    ``sphere_radius`` (S,) m (geometry + ``margin``); ``self_pairs`` (P, 2) sphere indices that may
    collide; ``static`` the root-subtree shapes off the chain in the root frame and
    ``static_mask`` (S, len(static)) which sphere is checked against which of them.
    ``gravity_root`` (3,) m/s² in the root frame. ``body_names`` the file's bodies (URDF links)
    that carry collision geometry, ``sphere_body`` (S,) and ``static_body`` (len(static),) index
    it (an SRDF names these bodies).
    """

    name: str
    root: str
    tip: str
    joint_names: tuple[str, ...]
    link_names: tuple[str, ...]
    T_prev_link: F64
    joint_type: I64
    joint_axis: F64
    joint_pos: F64
    q_ref: F64
    T_link_tip: F64
    lower: F64
    upper: F64
    v_max: F64
    a_max: F64
    tau_max: F64
    mass: F64
    com: F64
    inertia: F64
    armature: F64
    damping: F64
    sphere_link: I64
    sphere_pos: F64
    sphere_radius: F64
    self_pairs: I64
    static: Primitives
    static_mask: NDArray[np.bool_]
    gravity_root: F64
    margin: float
    body_names: tuple[str, ...] = ()
    sphere_body: I64 = field(default_factory=_no_index)
    static_body: I64 = field(default_factory=_no_index)

    @property
    def dof(self) -> int:
        """Number of joints n."""
        return len(self.joint_names)

    @property
    def n_spheres(self) -> int:
        """Number of collision spheres S."""
        return int(self.sphere_radius.shape[0])

    def clip(self, q: F64) -> F64:
        """Configurations (..., n) clipped to the position limits."""
        return np.clip(q, self.lower, self.upper)

    def within_limits(self, q: F64, tol: float = 1e-9) -> bool:
        """Whether all configurations (..., n) are inside the position limits."""
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))
