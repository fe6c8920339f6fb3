"""A serial-arm model for planning, parsed from MJCF (``xml.etree``; no MuJoCo) or URDF.

The chain runs from a root body (e.g. ``base``; its own joints are outside the chain) to a tip
site (e.g. ``tcp``). Links are numbered 0..n: link 0 is what sits between the root and the first
joint (e.g. ``iiwa_link_0``), link i (i ≥ 1) is the body carrying joint i plus every body fixed
to it (a gripper, fingers with their joints frozen at the reference). Everything else in the
root's subtree (base, pole, kit boxes) becomes static primitives in the root frame.

FK convention (both MJCF and URDF map to it): ``T_root_link[i] = T_root_link[i-1] @ T_prev_link[i]
@ M_i(q_i - q_ref_i)`` with ``M_i`` the rotation about ``joint_axis[i]`` through
``joint_pos[i]`` (hinge) or the translation along it (slide), both in link i's frame.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.stats import qmc

from kittingbot.core.errors import InputError
from kittingbot.core.transforms import R_to_quat, T_from_Rt, quat_to_R

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

HINGE = 0
SLIDE = 1

PRIM_SPHERE = 0
PRIM_CAPSULE = 1
PRIM_BOX = 2
PRIM_CYLINDER = 3
PRIM_HALFSPACE = 4
_PRIM_CODES = {
    "sphere": PRIM_SPHERE,
    "capsule": PRIM_CAPSULE,
    "box": PRIM_BOX,
    "cylinder": PRIM_CYLINDER,
    "plane": PRIM_HALFSPACE,
}


@dataclass(frozen=True)
class JointLimits:
    """Limits of one joint beyond its position range: velocity (rad/s or m/s), acceleration
    (rad/s² or m/s²), effort (N·m or N)."""

    velocity: float
    acceleration: float
    effort: float = math.inf


@dataclass(frozen=True)
class Primitives:
    """Analytic shapes (P of them) in one frame.

    kind (P,) int codes ``PRIM_*``; ``T_frame_prim`` (P, 4, 4) their poses; size (P, 3): sphere
    (r, 0, 0), capsule and cylinder (r, half-length along local z, 0), box half-extents, halfspace
    (unused; the solid side is local z < 0). ``names`` (P,) identify them.
    """

    kind: I64
    T_frame_prim: F64
    size: F64
    names: tuple[str, ...]

    @staticmethod
    def empty() -> Primitives:
        """No primitives."""
        return Primitives(np.zeros(0, np.int64), np.zeros((0, 4, 4)), np.zeros((0, 3)), ())

    def __len__(self) -> int:
        return int(self.kind.shape[0])

    def concat(self, other: Primitives) -> Primitives:
        """Both sets in one (they must be in the same frame)."""
        return Primitives(
            np.concatenate([self.kind, other.kind]),
            np.concatenate([self.T_frame_prim, other.T_frame_prim]),
            np.concatenate([self.size, other.size]),
            self.names + other.names,
        )

    def transformed(self, T_new_frame: F64) -> Primitives:
        """The same shapes expressed in another frame."""
        return Primitives(
            self.kind.copy(), T_new_frame @ self.T_frame_prim, self.size.copy(), self.names
        )


@dataclass(frozen=True)
class RobotModel:
    """Kinematics, limits, inertia and collision spheres of a serial arm with n joints.

    Chain (link frames 0..n, see module doc; link 0's frame is the root frame): ``T_prev_link``
    (n, 4, 4) (entry 0 is link 0 → link 1); ``joint_type`` (n,) ``HINGE``/``SLIDE``;
    ``joint_axis`` (n, 3) unit, ``joint_pos`` (n, 3) m, both in the joint's link frame;
    ``q_ref`` (n,) the joint value of the zero-transform configuration; ``T_link_tip`` (4, 4)
    the tip site in link n.
    Limits (n,): ``lower``, ``upper`` rad/m; ``v_max``, ``a_max``, ``tau_max``.
    Inertia per link 1..n (fixed descendants merged): ``mass`` (n,) kg, ``com`` (n, 3) m in the
    link frame, ``inertia`` (n, 3, 3) kg·m² about the COM in the link frame; ``armature`` and
    ``damping`` (n,) as MuJoCo adds them to the joint torque.
    Collision: ``sphere_link`` (S,) link index 0..n, ``sphere_pos`` (S, 3) m in that link's frame,
    ``sphere_radius`` (S,) m (geometry + ``margin``); ``self_pairs`` (P, 2) sphere indices that may
    collide; ``static`` the root-subtree shapes off the chain in the root frame and
    ``static_mask`` (S, len(static)) which sphere is checked against which of them.
    ``gravity_root`` (3,) m/s² in the root frame.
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


# --------------------------------------------------------------------------------------------
# MJCF parsing
# --------------------------------------------------------------------------------------------


def _floats(s: str | None, n: int | None = None) -> F64 | None:
    if s is None:
        return None
    v = np.array([float(x) for x in s.split()], dtype=np.float64)
    if n is not None and v.shape[0] != n:
        raise InputError(f"expected {n} numbers, got {s!r}")
    return v


def _axis_angle_R(axis: F64, angle: float) -> F64:
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)


class _Mjcf:
    """Attribute resolution (defaults, classes, angle units) of one MJCF file."""

    def __init__(self, path: Path, root: ET.Element | None = None) -> None:
        self.path = path
        if root is not None:
            self.root = root
        else:
            try:
                self.root = ET.parse(path).getroot()
            except (ET.ParseError, OSError) as e:
                raise InputError(f"{path}: cannot read MJCF ({e})") from e
        comp = self.root.find("compiler")
        self.degree = comp is None or comp.get("angle", "degree") == "degree"
        self.eulerseq = "xyz" if comp is None else comp.get("eulerseq", "xyz")
        self.classes: dict[str, dict[str, dict[str, str]]] = {}
        for d in self.root.findall("default"):
            self._read_default(d, {})
        opt = self.root.find("option")
        g = _floats(opt.get("gravity")) if opt is not None else None
        self.gravity = g if g is not None else np.array([0.0, 0.0, -9.81])

    def _read_default(self, d: ET.Element, parent: dict[str, dict[str, str]]) -> None:
        name = d.get("class", "main")
        own = {k: dict(v) for k, v in parent.items()}
        for child in d:
            if child.tag != "default":
                own.setdefault(child.tag, {}).update(child.attrib)
        self.classes[name] = own
        for child in d.findall("default"):
            self._read_default(child, own)

    def attrs(self, el: ET.Element, childclass: str) -> dict[str, str]:
        cls = el.get("class", childclass)
        if cls not in self.classes and cls != "main":
            raise InputError(f"{self.path}: unknown default class {cls!r} on <{el.tag}>")
        out = dict(self.classes.get(cls, {}).get(el.tag, {}))
        out.update(el.attrib)
        return out

    def angle(self, x: float) -> float:
        return math.radians(x) if self.degree else x

    def rotation(self, a: Mapping[str, str]) -> F64:
        if "quat" in a:
            return quat_to_R(_floats(a["quat"], 4))  # type: ignore[arg-type]
        if "axisangle" in a:
            v = _floats(a["axisangle"], 4)
            assert v is not None
            return _axis_angle_R(v[:3], self.angle(v[3]))
        if "euler" in a:
            v = _floats(a["euler"], 3)
            assert v is not None
            R = np.eye(3)
            for ax, ang in zip(self.eulerseq, v, strict=True):
                unit = np.eye(3)["xyz".index(ax.lower())]
                Ri = _axis_angle_R(unit, self.angle(ang))
                # lower case: rotations about the moving (intrinsic) axes, upper case: fixed axes
                R = R @ Ri if ax.islower() else Ri @ R
            return R
        if "xyaxes" in a:
            v = _floats(a["xyaxes"], 6)
            assert v is not None
            x = v[:3] / np.linalg.norm(v[:3])
            y = v[3:] - x * (x @ v[3:])
            y /= np.linalg.norm(y)
            return np.stack([x, y, np.cross(x, y)], axis=1)
        if "zaxis" in a:
            z = _floats(a["zaxis"], 3)
            assert z is not None
            z = z / np.linalg.norm(z)
            ez = np.array([0.0, 0.0, 1.0])
            c = float(ez @ z)
            axis = np.cross(ez, z)
            if np.linalg.norm(axis) < 1e-12:
                return np.eye(3) if c > 0 else _axis_angle_R(np.array([1.0, 0, 0]), math.pi)
            return _axis_angle_R(axis, math.atan2(float(np.linalg.norm(axis)), c))
        return np.eye(3)

    def frame(self, a: Mapping[str, str]) -> F64:
        p = _floats(a.get("pos"), 3)
        return T_from_Rt(self.rotation(a), p if p is not None else np.zeros(3))


@dataclass
class _Geom:
    name: str
    kind: int
    T_body_geom: F64
    size: F64


@dataclass
class _Body:
    name: str
    el: ET.Element
    childclass: str
    parent: _Body | None
    T_parent_body: F64
    joints: list[dict[str, str]]
    children: list[_Body]


def _geom(m: _Mjcf, a: Mapping[str, str], where: str) -> _Geom | None:
    gtype = a.get("type", "sphere")
    name = a.get("name", "")
    if gtype not in _PRIM_CODES:
        raise InputError(
            f"{m.path}: collision geom {name or '?'} in body {where} has type "
            f"{gtype!r}; planning supports sphere, capsule, box, cylinder, plane"
        )
    size = np.zeros(3)
    s = _floats(a.get("size")) if a.get("size") else np.zeros(0)
    assert s is not None
    size[: min(3, s.shape[0])] = s[:3]
    T = m.frame(a)
    if "fromto" in a and gtype in ("capsule", "cylinder", "box"):
        ft = _floats(a["fromto"], 6)
        assert ft is not None
        p0, p1 = ft[:3], ft[3:]
        T = T_from_Rt(m.rotation({"zaxis": " ".join(map(str, p1 - p0))}), (p0 + p1) / 2)
        if gtype == "box":
            size[2] = np.linalg.norm(p1 - p0) / 2
            size[1] = size[0]
        else:
            size[1] = np.linalg.norm(p1 - p0) / 2
    return _Geom(name, _PRIM_CODES[gtype], T, size)


def _parse_bodies(m: _Mjcf) -> _Body:
    wb = m.root.find("worldbody")
    if wb is None:
        raise InputError(f"{m.path}: no <worldbody>")

    def rec(el: ET.Element, parent: _Body | None, childclass: str) -> _Body:
        a = m.attrs(el, childclass) if el.tag == "body" else {}
        cc = el.get("childclass", childclass)
        b = _Body(
            el.get("name", "world"),
            el,
            cc,
            parent,
            m.frame(a) if el.tag == "body" else np.eye(4),
            [],
            [],
        )
        for j in el:
            if j.tag == "joint":
                b.joints.append(m.attrs(j, cc))
            elif j.tag == "freejoint":
                b.joints.append({"type": "free", "name": j.get("name", "")})
        b.children = [rec(c, b, cc) for c in el.findall("body")]
        return b

    return rec(wb, None, "main")


def _find(b: _Body, name: str) -> _Body | None:
    if b.name == name:
        return b
    for c in b.children:
        r = _find(c, name)
        if r is not None:
            return r
    return None


def _find_site(m: _Mjcf, b: _Body, name: str) -> tuple[_Body, F64] | None:
    for s in b.el.findall("site"):
        if s.get("name") == name:
            return b, m.frame(m.attrs(s, b.childclass))
    for c in b.children:
        r = _find_site(m, c, name)
        if r is not None:
            return r
    return None


def _body_and_site(m: _Mjcf, body: str, site: str) -> tuple[_Body, _Body, F64]:
    """Body ``body``, the body carrying ``site`` below it and the site's pose in that body;
    InputError naming the file if either is missing."""
    root_b = _find(_parse_bodies(m), body)
    if root_b is None:
        raise InputError(f"{m.path}: no body named {body!r}")
    found = _find_site(m, root_b, site)
    if found is None:
        raise InputError(f"{m.path}: no site named {site!r} below body {body!r}")
    return root_b, found[0], found[1]


def site_pose(path: str | Path, body: str, site: str) -> F64:
    """Pose (4, 4) of ``site`` in ``body``'s frame, read from an MJCF file; the site must be on
    ``body`` or a body rigidly attached below it (no joint in between)."""
    root_b, b, T = _body_and_site(_Mjcf(Path(path)), body, site)
    while b is not root_b:
        if b.joints:
            raise InputError(f"{path}: site {site!r} moves with joints below body {body!r}")
        assert b.parent is not None
        T = b.T_parent_body @ T
        b = b.parent
    return T


def _inertial(m: _Mjcf, b: _Body) -> tuple[float, F64, F64]:
    """Mass, COM (3,) and inertia (3, 3) about the COM, in the body frame."""
    el = b.el.find("inertial")
    if el is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    a = el.attrib
    mass = float(a["mass"])
    com = _floats(a.get("pos"), 3)
    R = m.rotation(a)
    if "fullinertia" in a:
        v = _floats(a["fullinertia"], 6)
        assert v is not None
        I_c = np.array([[v[0], v[3], v[4]], [v[3], v[1], v[5]], [v[4], v[5], v[2]]])
    else:
        d = _floats(a.get("diaginertia"), 3)
        if d is None:
            raise InputError(f"{m.path}: inertial of body {b.name} lacks diaginertia/fullinertia")
        I_c = R @ np.diag(d) @ R.T
    return mass, com if com is not None else np.zeros(3), I_c


def _merge_inertia(parts: list[tuple[float, F64, F64]]) -> tuple[float, F64, F64]:
    """Total mass, COM and inertia about the COM of rigid parts (mass, com, I_com) in one frame."""
    mass = float(sum(p[0] for p in parts))
    if mass <= 0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    com: F64 = np.sum([p[0] * p[1] for p in parts], axis=0) / mass
    I_c = np.zeros((3, 3))
    for mi, ci, Ii in parts:
        d = ci - com
        I_c += Ii + mi * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return mass, com, I_c


# --------------------------------------------------------------------------------------------
# Spheres from primitives
# --------------------------------------------------------------------------------------------


def spheres_along(p0: F64, p1: F64, radius: F64, spacing: float) -> F64:
    """Spheres (A, 4: x, y, z, r m, in the points' frame) along the axes ``p0`` → ``p1`` (k, 3)
    of cylinders of ``radius`` (k,) m, at most ``spacing`` m apart on each axis (both ends
    included) — a held pipe's collision model from its fitted cylinders. Each sphere's radius
    is grown so that consecutive spheres hold the whole cylinder between them:
    √(radius² + (gap / 2)²) for the actual gap. No cylinders: no spheres."""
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
    out = local.copy()
    out[:, :3] = local[:, :3] @ T_frame_prim[:3, :3].T + T_frame_prim[:3, 3]
    out[:, 3] += margin
    return out


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------


def load_mjcf(
    path: str | Path,
    root: str,
    tip: str,
    *,
    fixed_joints: tuple[str, ...] = (),
    limits: Mapping[str, JointLimits] | None = None,
    default_limits: JointLimits = JointLimits(1.0, 2.0),
    margin: float = 0.01,
    collision_group: int = 3,
    _xml: ET.Element | None = None,
) -> RobotModel:
    """Read a serial arm from an MJCF file (``root`` body or ``"world"`` → ``tip`` site).

    ``fixed_joints`` on the chain are frozen at their reference (e.g. the planar base joints when
    ``root`` is above them). ``limits`` gives velocity/acceleration/effort per joint name (effort
    falls back to the joint's ``actuatorfrcrange``, the rest to ``default_limits``). Collision
    geoms are those of ``collision_group`` if the file has any in that group, otherwise every geom
    with ``contype`` or ``conaffinity`` ≠ 0.
    """
    m = _Mjcf(Path(path), _xml)
    root_b, tip_body, T_body_tip = _body_and_site(m, root, tip)

    chain: list[_Body] = []
    b: _Body | None = tip_body
    while b is not None and b is not root_b:
        chain.append(b)
        b = b.parent
    chain.reverse()
    on_chain = {id(c) for c in chain}

    all_geoms: list[tuple[_Body, dict[str, str]]] = []

    def collect(bb: _Body) -> None:
        for g in bb.el.findall("geom"):
            all_geoms.append((bb, m.attrs(g, bb.childclass)))
        for c in bb.children:
            collect(c)

    collect(root_b)
    use_group = any(int(a.get("group", "0")) == collision_group for _, a in all_geoms)

    def is_collision(a: Mapping[str, str]) -> bool:
        if use_group:
            return int(a.get("group", "0")) == collision_group
        return int(a.get("contype", "1")) != 0 or int(a.get("conaffinity", "1")) != 0

    # joints along the chain, each starting a new link
    link_bodies: list[list[_Body]] = [[]]  # bodies rigidly attached to each link (0..n)
    T_link_body: list[list[F64]] = [[]]
    joint_names: list[str] = []
    jtype: list[int] = []
    jaxis: list[F64] = []
    jpos: list[F64] = []
    qref: list[float] = []
    lower: list[float] = []
    upper: list[float] = []
    effort: list[float] = []
    armature: list[float] = []
    damping: list[float] = []
    T_prev: list[F64] = []
    T_acc = np.eye(4)  # from the current link frame to the current body frame
    for body in chain:
        T_acc = T_acc @ body.T_parent_body
        for j in body.joints:
            if j.get("name", "") in fixed_joints:
                continue
            t = j.get("type", "hinge")
            if t not in ("hinge", "slide"):
                raise InputError(
                    f"{path}: joint {j.get('name')} of type {t!r} on the chain; "
                    "only hinge and slide joints can be planned (fix it)"
                )
            T_prev.append(T_acc)
            T_acc = np.eye(4)
            link_bodies.append([])
            T_link_body.append([])
            joint_names.append(j.get("name", ""))
            jtype.append(HINGE if t == "hinge" else SLIDE)
            ax = _floats(j.get("axis", "0 0 1"), 3)
            assert ax is not None
            jaxis.append(ax / np.linalg.norm(ax))
            p = _floats(j.get("pos"), 3)
            jpos.append(p if p is not None else np.zeros(3))
            scale = m.angle(1.0) if t == "hinge" else 1.0
            qref.append(float(j.get("ref", "0")) * scale)
            rng = _floats(j.get("range"), 2)
            if j.get("limited", "auto") == "false" or rng is None:
                lower.append(-math.pi if t == "hinge" else -1.0)
                upper.append(math.pi if t == "hinge" else 1.0)
            else:
                lower.append(float(rng[0]) * scale)
                upper.append(float(rng[1]) * scale)
            fr = _floats(j.get("actuatorfrcrange"), 2)
            effort.append(float(max(abs(fr[0]), abs(fr[1]))) if fr is not None else math.inf)
            armature.append(float(j.get("armature", "0")))
            damping.append(float(j.get("damping", "0")))
        link_bodies[-1].append(body)
        T_link_body[-1].append(T_acc.copy())
    if not joint_names:
        raise InputError(f"{path}: no movable joint between {root!r} and {tip!r}")
    n = len(joint_names)
    T_link_tip = T_acc @ T_body_tip

    # fixed descendants (off the chain) join the link of their chain ancestor
    def attach(bb: _Body, li: int, T_lb: F64) -> None:
        for c in bb.children:
            if id(c) in on_chain:
                continue
            link_bodies[li].append(c)
            T_link_body[li].append(T_lb @ c.T_parent_body)
            attach(c, li, T_link_body[li][-1])

    for li in range(n + 1):
        for bb, T in list(zip(link_bodies[li], T_link_body[li], strict=True)):
            attach(bb, li, T)

    mass = np.zeros(n)
    com = np.zeros((n, 3))
    inertia = np.zeros((n, 3, 3))
    sph: list[F64] = []
    sph_link: list[int] = []
    for li in range(n + 1):
        parts = []
        for bb, T in zip(link_bodies[li], T_link_body[li], strict=True):
            mi, ci, Ii = _inertial(m, bb)
            if mi > 0:
                R = T[:3, :3]
                parts.append((mi, R @ ci + T[:3, 3], R @ Ii @ R.T))
            for g in bb.el.findall("geom"):
                a = m.attrs(g, bb.childclass)
                if not is_collision(a):
                    continue
                geom = _geom(m, a, bb.name)
                assert geom is not None
                s = spheres_from_primitive(geom.kind, T @ geom.T_body_geom, geom.size, margin)
                sph.append(s)
                sph_link.extend([li] * s.shape[0])
        if li >= 1:
            mass[li - 1], com[li - 1], inertia[li - 1] = _merge_inertia(parts)
    if not sph:
        raise InputError(f"{path}: no collision geometry on the chain {root!r} → {tip!r}")
    spheres = np.concatenate(sph)

    # static shapes: root-subtree geoms off the chain and off its descendants
    chain_side = {id(bb) for lb in link_bodies for bb in lb}
    kinds: list[int] = []
    Ts: list[F64] = []
    sizes: list[F64] = []
    names: list[str] = []
    static_bodies: list[str] = []

    def statics(bb: _Body, T_root_b: F64) -> None:
        if id(bb) in chain_side:
            return
        for g in bb.el.findall("geom"):
            a = m.attrs(g, bb.childclass)
            if not is_collision(a):
                continue
            geom = _geom(m, a, bb.name)
            assert geom is not None
            kinds.append(geom.kind)
            static_bodies.append(bb.name)
            Ts.append(T_root_b @ geom.T_body_geom)
            sizes.append(geom.size)
            names.append(geom.name or f"{bb.name}/geom{len(names)}")
        for c in bb.children:
            statics(c, T_root_b @ c.T_parent_body)

    statics(root_b, np.eye(4))
    static = Primitives(
        np.array(kinds, np.int64),
        np.array(Ts).reshape(-1, 4, 4),
        np.array(sizes).reshape(-1, 3),
        tuple(names),
    )

    lim_v, lim_a, lim_t = [], [], []
    for name, e in zip(joint_names, effort, strict=True):
        lt = (limits or {}).get(name, default_limits)
        lim_v.append(lt.velocity)
        lim_a.append(lt.acceleration)
        lim_t.append(lt.effort if math.isfinite(lt.effort) else e)

    R_world_root = _root_pose(root_b)[:3, :3]
    g_root = R_world_root.T @ m.gravity
    model = RobotModel(
        name=m.root.get("model", Path(path).stem),
        root=root,
        tip=tip,
        joint_names=tuple(joint_names),
        link_names=tuple(lb[0].name if lb else f"link{i}" for i, lb in enumerate(link_bodies)),
        T_prev_link=np.array(T_prev),
        joint_type=np.array(jtype),
        joint_axis=np.array(jaxis),
        joint_pos=np.array(jpos),
        q_ref=np.array(qref),
        T_link_tip=T_link_tip,
        lower=np.array(lower),
        upper=np.array(upper),
        v_max=np.array(lim_v, float),
        a_max=np.array(lim_a, float),
        tau_max=np.array(lim_t),
        mass=mass,
        com=com,
        inertia=inertia,
        armature=np.array(armature),
        damping=np.array(damping),
        sphere_link=np.array(sph_link, np.int64),
        sphere_pos=spheres[:, :3].copy(),
        sphere_radius=spheres[:, 3].copy(),
        self_pairs=np.zeros((0, 2), np.int64),
        static=static,
        static_mask=np.ones((spheres.shape[0], len(static)), bool),
        gravity_root=g_root,
        margin=margin,
    )
    # <contact><exclude> pairs of the file: never checked by the planner either
    body_link = {bb.name: li for li, lb in enumerate(link_bodies) for bb in lb}
    ex_links: list[tuple[int, int]] = []
    ex_static: list[tuple[int, int]] = []
    for ex in m.root.iter("exclude"):
        b1, b2 = ex.get("body1", ""), ex.get("body2", "")
        for x, y in ((b1, b2), (b2, b1)):
            if x in body_link and y in body_link:
                ex_links.append((body_link[x], body_link[y]))
            elif x in body_link:
                ex_static.extend((body_link[x], k) for k, sb in enumerate(static_bodies) if sb == y)
    return with_collision_pairs(
        model, excluded_links=tuple(ex_links), excluded_static=tuple(ex_static)
    )


def _root_pose(b: _Body) -> F64:
    """Pose of body b in the world at the reference configuration (all joints at zero)."""
    T = np.eye(4)
    x: _Body | None = b
    while x is not None:
        T = x.T_parent_body @ T
        x = x.parent
    return T


def with_collision_pairs(
    model: RobotModel,
    n_samples: int = 256,
    always_fraction: float = 0.95,
    excluded_links: tuple[tuple[int, int], ...] = (),
    excluded_static: tuple[tuple[int, int], ...] = (),
) -> RobotModel:
    """The model with its self-collision pairs and static-shape mask set.

    Like a MoveIt setup assistant, these link pairs are never checked: adjacent links; links on
    either side of a hub whose two joint axes intersect (a spherical shoulder or wrist, as the
    iiwa's: the joint design keeps them apart); pairs whose spheres overlap in at least
    ``always_fraction`` of ``n_samples`` quasi-random (Halton) configurations; and
    ``excluded_links`` (link index pairs, e.g. the MJCF's ``<exclude>``). The same sampling rule
    and ``excluded_static`` ((link, static shape) pairs) disable a link against a static shape;
    link 0 (fixed to the root) is never checked against them.
    """
    from kittingbot.planning.collision import primitive_distances
    from kittingbot.planning.kinematics import fk_links, sphere_centers

    n = model.dof
    u = qmc.Halton(d=n, scramble=False).random(n_samples)
    q = model.lower + (model.upper - model.lower) * u
    c = sphere_centers(model, q)  # (M, S, 3), root frame
    r = model.sphere_radius
    lk = model.sphere_link
    L = n + 1
    d = np.linalg.norm(c[:, :, None] - c[:, None], axis=-1) - r[None, :, None] - r[None, None]
    hit = d < 0  # (M, S, S)
    onehot = np.eye(L, dtype=bool)[lk]  # (S, L)
    link_hit = (
        np.einsum(
            "msk,sa,kb->mab",
            hit.astype(np.float64),
            onehot.astype(np.float64),
            onehot.astype(np.float64),
        )
        > 0
    )
    frac = link_hit.mean(axis=0)
    a, b = np.meshgrid(np.arange(L), np.arange(L), indexing="ij")
    allowed = (np.abs(a - b) >= 2) & (frac < always_fraction)
    for la, lb in excluded_links:
        allowed[la, lb] = allowed[lb, la] = False
    Ts0 = fk_links(model, np.asarray(model.q_ref))
    for i in range(n - 1):  # hub link i + 1 carries joints i and i + 1 (0-based)
        if model.joint_type[i] != HINGE or model.joint_type[i + 1] != HINGE:
            continue
        p0 = Ts0[i + 1, :3, :3] @ model.joint_pos[i] + Ts0[i + 1, :3, 3]
        p1 = Ts0[i + 2, :3, :3] @ model.joint_pos[i + 1] + Ts0[i + 2, :3, 3]
        z0 = Ts0[i + 1, :3, :3] @ model.joint_axis[i]
        z1 = Ts0[i + 2, :3, :3] @ model.joint_axis[i + 1]
        nrm = np.cross(z0, z1)
        if np.linalg.norm(nrm) > 1e-6 and abs((p1 - p0) @ nrm) / np.linalg.norm(nrm) < 1e-6:
            allowed[i, i + 2] = allowed[i + 2, i] = False
    si, sj = np.triu_indices(model.n_spheres, k=1)
    keep = allowed[lk[si], lk[sj]]
    pairs = np.stack([si[keep], sj[keep]], axis=1).astype(np.int64)
    mask = np.ones((model.n_spheres, len(model.static)), bool)
    if len(model.static):
        ds = (
            primitive_distances(model.static, c.reshape(-1, 3)).reshape(
                n_samples, model.n_spheres, -1
            )
            - r[None, :, None]
        )
        for li in range(L):
            sel = lk == li
            if not np.any(sel):
                continue
            f = (ds[:, sel] < 0).any(axis=1).mean(axis=0)  # (P,)
            # link 0 never moves relative to the static shapes: nothing to check
            mask[sel] = (f < always_fraction)[None] & (li > 0)
        for li, k in excluded_static:
            mask[lk == li, k] = False
    return RobotModel(**{**model.__dict__, "self_pairs": pairs, "static_mask": mask})


# --------------------------------------------------------------------------------------------
# URDF (converted to the MJCF subset above)
# --------------------------------------------------------------------------------------------


def _rpy_quat(rpy: F64) -> str:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (
        math.cos(r / 2),
        math.sin(r / 2),
        math.cos(p / 2),
        math.sin(p / 2),
        math.cos(y / 2),
        math.sin(y / 2),
    )
    q = (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )  # URDF rpy = fixed-axis x, then y, then z
    return " ".join(f"{v:.17g}" for v in q)


def _origin(el: ET.Element | None) -> dict[str, str]:
    o = el.find("origin") if el is not None else None
    xyz = o.get("xyz", "0 0 0") if o is not None else "0 0 0"
    rpy = _floats(o.get("rpy", "0 0 0") if o is not None else "0 0 0", 3)
    assert rpy is not None
    return {"pos": xyz, "quat": _rpy_quat(rpy)}


def load_urdf(
    path: str | Path,
    root: str,
    tip: str,
    *,
    T_tip_link_tool: F64 | None = None,
    limits: Mapping[str, JointLimits] | None = None,
    default_acceleration: float = 2.0,
    margin: float = 0.01,
) -> RobotModel:
    """Read a serial arm from a URDF (``root`` link → ``tip`` link, the tool frame optionally
    offset by ``T_tip_link_tool`` (4, 4)). Velocity and effort limits come from the file's
    ``<limit>`` unless ``limits`` names the joint; accelerations default to
    ``default_acceleration``. Every ``<collision>`` (box, cylinder, sphere) is collision geometry.
    """
    p = Path(path)
    try:
        u = ET.parse(p).getroot()
    except (ET.ParseError, OSError) as e:
        raise InputError(f"{p}: cannot read URDF ({e})") from e
    links = {lk.get("name", ""): lk for lk in u.findall("link")}
    children: dict[str, list[ET.Element]] = {}
    for j in u.findall("joint"):
        parent = j.find("parent")
        if parent is None or j.find("child") is None:
            raise InputError(f"{p}: joint {j.get('name')} lacks <parent> or <child>")
        children.setdefault(parent.get("link", ""), []).append(j)
    if root not in links or tip not in links:
        raise InputError(f"{p}: no link named {root if root not in links else tip!r}")
    mj = ET.Element("mujoco", model=u.get("name", p.stem))
    ET.SubElement(mj, "compiler", angle="radian")
    wb = ET.SubElement(mj, "worldbody")
    table: dict[str, JointLimits] = dict(limits or {})

    def body(name: str, parent_el: ET.Element, attrs: dict[str, str]) -> ET.Element:
        lk = links[name]
        b = ET.SubElement(parent_el, "body", attrib={"name": name, **attrs})
        inertial = lk.find("inertial")
        if inertial is not None:
            mass = inertial.find("mass")
            I_el = inertial.find("inertia")
            if mass is not None and I_el is not None and float(mass.get("value", "0")) > 0:
                o = _origin(inertial)
                keys = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
                full = " ".join(I_el.get(k, "0") for k in keys)
                ET.SubElement(
                    b,
                    "inertial",
                    pos=o["pos"],
                    quat=o["quat"],
                    mass=mass.get("value", "0"),
                    fullinertia=full,
                )
        for col in lk.findall("collision"):
            g = col.find("geometry")
            if g is None or not len(g):
                continue
            shape, o = g[0], _origin(col)
            if shape.tag == "box":
                sz = _floats(shape.get("size"), 3)
                assert sz is not None
                ET.SubElement(
                    b, "geom", attrib={"type": "box", "size": " ".join(map(str, sz / 2)), **o}
                )
            elif shape.tag == "cylinder":
                half = float(shape.get("length", "0")) / 2
                size = f"{shape.get('radius')} {half}"
                ET.SubElement(b, "geom", attrib={"type": "cylinder", "size": size, **o})
            elif shape.tag == "sphere":
                size = shape.get("radius", "0")
                ET.SubElement(b, "geom", attrib={"type": "sphere", "size": size, **o})
            else:
                raise InputError(
                    f"{p}: collision geometry <{shape.tag}> of link {name} is not "
                    "supported by planning (use box, cylinder or sphere)"
                )
        if name == tip:
            T = np.eye(4) if T_tip_link_tool is None else np.asarray(T_tip_link_tool, float)
            ET.SubElement(
                b,
                "site",
                name=f"{tip}__tool",
                pos=" ".join(f"{v:.17g}" for v in T[:3, 3]),
                quat=" ".join(f"{v:.17g}" for v in R_to_quat(T[:3, :3])),
            )
        for j in children.get(name, []):
            child = j.find("child")
            assert child is not None
            cb = body(child.get("link", ""), b, _origin(j))
            jt = j.get("type", "fixed")
            if jt in ("revolute", "continuous", "prismatic"):
                ax, lim = j.find("axis"), j.find("limit")
                ja = {
                    "name": j.get("name", ""),
                    "type": "slide" if jt == "prismatic" else "hinge",
                    "axis": ax.get("xyz", "1 0 0") if ax is not None else "1 0 0",
                }
                if jt != "continuous" and lim is not None:
                    ja["range"] = f"{lim.get('lower', '0')} {lim.get('upper', '0')}"
                if lim is not None and lim.get("effort"):
                    e = float(lim.get("effort", "0"))
                    ja["actuatorfrcrange"] = f"{-e} {e}"
                if lim is not None and lim.get("velocity") and ja["name"] not in table:
                    table[ja["name"]] = JointLimits(
                        float(lim.get("velocity", "1")), default_acceleration
                    )
                cb.insert(0, ET.Element("joint", attrib=ja))
            elif jt != "fixed":
                raise InputError(f"{p}: joint {j.get('name')} of type {jt!r} is not supported")
        return b

    body(root, wb, {})
    return load_mjcf(p, root, f"{tip}__tool", limits=table, margin=margin, _xml=mj)
