"""A serial-arm model for planning read from MJCF (``xml.etree``; no MuJoCo).

Geoms in ``<frame>`` elements count like any other. Mesh geoms become covering spheres
(:mod:`~kittingbot.planning.robot_model.mesh_spheres`). Joints off the chain (fingers) are held
at ``joint_values`` (default: their reference); MJCF ``<equality><joint>`` couplings (URDF
mimic joints) follow their leader. Anything the loader cannot turn into collision spheres is an
InputError naming the element.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from kittingbot.core.errors import InputError
from kittingbot.core.transforms import T_from_Rt
from kittingbot.planning.primitives import PRIM_CODES, PRIM_SPHERE, Primitives
from kittingbot.planning.robot_model.mesh_spheres import MeshSphereParams, fit_mesh_spheres
from kittingbot.planning.robot_model.mjcf_parse import (
    Body,
    Mjcf,
    axis_angle_R,
    body_and_tip,
    find_body,
    find_site,
    floats,
    parse_bodies,
    root_pose,
    zaxis_R,
)
from kittingbot.planning.robot_model.model import F64, HINGE, SLIDE, JointLimits, RobotModel
from kittingbot.planning.robot_model.self_collision import with_collision_pairs
from kittingbot.planning.robot_model.spheres import spheres_from_primitive, transform_spheres
from kittingbot.planning.robot_model.srdf import read_disabled_pairs

DEFAULT_LIMITS = JointLimits(1.0, 2.0)
"""Speed (rad/s or m/s) and acceleration limits of joints that ``limits`` does not name."""


def site_pose(path: str | Path, body: str, site: str) -> F64:
    """Pose (4, 4) of ``site`` in ``body``'s frame, read from an MJCF file; the site must be on
    ``body`` or a body rigidly attached below it (no joint in between)."""
    m = Mjcf(Path(path))
    root_b = find_body(parse_bodies(m), body)
    if root_b is None:
        raise InputError(f"{path}: no body named {body!r}")
    found = find_site(root_b, site)
    if found is None:
        raise InputError(f"{path}: no site named {site!r} below body {body!r}")
    b, T = found
    while b is not root_b:
        if b.joints:
            raise InputError(f"{path}: site {site!r} moves with joints below body {body!r}")
        assert b.parent is not None
        T = b.T_parent_body @ T
        b = b.parent
    return T


def _inertial(m: Mjcf, b: Body) -> tuple[float, F64, F64]:
    """Mass, COM (3,) and inertia (3, 3) about the COM, in the body frame."""
    el = b.el.find("inertial")
    if el is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    a = el.attrib
    mass = float(a["mass"])
    com = floats(a.get("pos"), 3)
    R = m.rotation(a)
    if "fullinertia" in a:
        v = floats(a["fullinertia"], 6)
        assert v is not None
        I_c = np.array([[v[0], v[3], v[4]], [v[3], v[1], v[5]], [v[4], v[5], v[2]]])
    else:
        d = floats(a.get("diaginertia"), 3)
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


class _GeomReader:
    """Turns collision geoms into spheres (primitives analytically, meshes by fitting)."""

    def __init__(self, m: Mjcf, mesh_params: MeshSphereParams | None, cache_dir: Path | None):
        self.m = m
        self.mesh_params = mesh_params
        self.cache_dir = cache_dir

    def primitive(self, a: Mapping[str, str], T_body_geom: F64, where: str) -> tuple[int, F64, F64]:
        """(kind, pose in the body (4, 4), size (3,)) of an analytic geom."""
        gtype = a.get("type", "sphere")
        if gtype not in PRIM_CODES:
            raise InputError(
                f"{self.m.path}: collision geom {a.get('name') or '?'} in body {where} has type "
                f"{gtype!r}; planning supports sphere, capsule, box, cylinder, plane and mesh"
            )
        if "mesh" in a:
            raise InputError(
                f"{self.m.path}: geom {a.get('name') or '?'} in body {where} sizes a {gtype} "
                f"from mesh {a['mesh']!r}; give its size or make it type='mesh'"
            )
        size = np.zeros(3)
        s = floats(a.get("size")) if a.get("size") else np.zeros(0)
        assert s is not None
        size[: min(3, s.shape[0])] = s[:3]
        T = T_body_geom
        if "fromto" in a and gtype in ("capsule", "cylinder", "box"):
            ft = floats(a["fromto"], 6)
            assert ft is not None
            p0, p1 = ft[:3], ft[3:]
            T = T_from_Rt(zaxis_R(p1 - p0), (p0 + p1) / 2)
            if gtype == "box":
                size[2] = np.linalg.norm(p1 - p0) / 2
                size[1] = size[0]
            else:
                size[1] = np.linalg.norm(p1 - p0) / 2
        return PRIM_CODES[gtype], T, size

    def spheres(self, a: Mapping[str, str], T_body_geom: F64, where: str) -> np.ndarray:
        """Spheres (k, 4) in the body frame covering a collision geom (no margin)."""
        if a.get("type") == "mesh":
            return transform_spheres(self.mesh_spheres(a, where), T_body_geom)
        kind, T, size = self.primitive(a, T_body_geom, where)
        return spheres_from_primitive(kind, T, size, 0.0)

    def mesh_spheres(self, a: Mapping[str, str], where: str) -> np.ndarray:
        """Fitted spheres (k, 4) of a mesh geom in the geom frame."""
        name = a.get("mesh")
        mesh = self.m.meshes.get(name or "")
        if mesh is None:
            raise InputError(
                f"{self.m.path}: mesh geom {a.get('name') or '?'} in body {where} names mesh "
                f"{name!r}, which no <asset><mesh> defines"
            )
        if "file" not in mesh:
            raise InputError(
                f"{self.m.path}: <mesh name={name!r}> has no file (inline vertices are not "
                "supported by the planning loader)"
            )
        for attr in ("refpos", "refquat"):
            if attr in mesh:
                raise InputError(f"{self.m.path}: <mesh name={name!r}> uses {attr}, not supported")
        path = Path(mesh["file"])
        path = path if path.is_absolute() else self.m.mesh_dir / path
        scale = floats(mesh.get("scale"), 3)
        return fit_mesh_spheres(path, scale, self.mesh_params, self.cache_dir)


def _joint_motion(m: Mjcf, j: Mapping[str, str], value: float) -> F64:
    """Transform (4, 4) of a hinge or slide joint moved to ``value`` (rad or m) from its ref."""
    t = j.get("type", "hinge")
    ax = floats(j.get("axis", "0 0 1"), 3)
    assert ax is not None
    ax = ax / np.linalg.norm(ax)
    p = floats(j.get("pos"), 3)
    p = p if p is not None else np.zeros(3)
    scale = m.angle(1.0) if t == "hinge" else 1.0
    d = value - float(j.get("ref", "0")) * scale
    if t == "hinge":
        R = axis_angle_R(ax, d)
        return T_from_Rt(R, p - R @ p)
    return T_from_Rt(np.eye(3), ax * d)


def _off_chain_values(
    m: Mjcf, joints: dict[str, tuple[Body, dict[str, str]]], values: Mapping[str, float]
) -> dict[str, float]:
    """Values (rad or m) of every off-chain hinge/slide joint: given, else following its
    ``<equality><joint>`` leader, else its reference; each clipped to its range."""
    out: dict[str, float] = {}
    for name, v in values.items():
        if name in joints:
            out[name] = float(v)
    for eq in m.root.iter("equality"):
        for ej in eq.findall("joint"):
            j1, j2 = ej.get("joint1", ""), ej.get("joint2", "")
            if j1 in joints and j1 not in out and j2 in out:
                c = floats(ej.get("polycoef", "0 1 0 0 0"))
                assert c is not None
                x = out[j2]
                out[j1] = float(sum(ci * x**i for i, ci in enumerate(c)))
    for name, (_, j) in joints.items():
        t = j.get("type", "hinge")
        scale = m.angle(1.0) if t == "hinge" else 1.0
        v = out.get(name, float(j.get("ref", "0")) * scale)
        rng = floats(j.get("range"), 2)
        if rng is not None and j.get("limited", "auto") != "false":
            v = float(np.clip(v, rng[0] * scale, rng[1] * scale))
        out[name] = v
    return out


def load_mjcf(
    path: str | Path,
    root: str,
    tip: str,
    *,
    fixed_joints: tuple[str, ...] = (),
    limits: Mapping[str, JointLimits] | None = None,
    default_limits: JointLimits = DEFAULT_LIMITS,
    margin: float = 0.01,
    collision_group: int = 3,
    joint_values: Mapping[str, float] | None = None,
    srdf: str | Path | None = None,
    excluded_pairs: Iterable[tuple[str, str]] = (),
    never_samples: int = 0,
    mesh_params: MeshSphereParams | None = None,
    cache_dir: Path | None = None,
    _xml: ET.Element | None = None,
) -> RobotModel:
    """Read a serial arm from an MJCF file (``root`` body or ``"world"`` → ``tip`` site or body).

    ``fixed_joints`` on the chain are frozen at their reference (e.g. the planar base joints when
    ``root`` is above them). ``limits`` gives velocity/acceleration/effort per joint name (effort
    falls back to the joint's ``actuatorfrcrange``, the rest to ``default_limits``). Collision
    geoms are those of ``collision_group`` if the file has any in that group, otherwise every geom
    with ``contype`` or ``conaffinity`` ≠ 0; their spheres are inflated by ``margin`` m.
    ``joint_values`` (name → rad or m) hold joints off the chain (fingers; names on the chain or
    of no hinge/slide joint are ignored, unknown names are an error). Self-collision pairs: see
    :func:`~kittingbot.planning.robot_model.self_collision.with_collision_pairs`; ``srdf``'s
    ``disable_collisions``, ``excluded_pairs`` (body names) and the file's ``<contact><exclude>``
    are never checked.
    """
    m = Mjcf(Path(path), _xml)
    root_b, tip_body, T_body_tip = body_and_tip(m, root, tip)
    reader = _GeomReader(m, mesh_params, cache_dir)

    chain: list[Body] = []
    b: Body | None = tip_body
    while b is not None and b is not root_b:
        chain.append(b)
        b = b.parent
    chain.reverse()
    on_chain = {id(c) for c in chain}

    all_geoms: list[dict[str, str]] = []
    off_joints: dict[str, tuple[Body, dict[str, str]]] = {}
    every_joint: set[str] = set()

    def collect(bb: Body) -> None:
        all_geoms.extend(a for a, _ in bb.geoms)
        for j in bb.joints:
            every_joint.add(j.get("name", ""))
            if id(bb) not in on_chain and j.get("type", "hinge") in ("hinge", "slide"):
                off_joints[j.get("name", "")] = (bb, j)
        for c in bb.children:
            collect(c)

    collect(root_b)
    values = dict(joint_values or {})
    unknown = sorted(set(values) - every_joint)
    if unknown:
        raise InputError(f"{path}: no joint named {', '.join(map(repr, unknown))} below {root!r}")
    held = _off_chain_values(m, off_joints, values)
    use_group = any(int(a.get("group", "0")) == collision_group for a in all_geoms)

    def is_collision(a: Mapping[str, str]) -> bool:
        if use_group:
            return int(a.get("group", "0")) == collision_group
        return int(a.get("contype", "1")) != 0 or int(a.get("conaffinity", "1")) != 0

    def placed(c: Body) -> F64:
        """Pose of body c in its parent with its off-chain joints at their held values."""
        T = c.T_parent_body
        for j in c.joints:
            if j.get("name", "") in held:
                T = T @ _joint_motion(m, j, held[j.get("name", "")])
        return T

    # joints along the chain, each starting a new link
    link_bodies: list[list[Body]] = [[]]  # bodies rigidly attached to each link (0..n)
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
            ax = floats(j.get("axis", "0 0 1"), 3)
            assert ax is not None
            jaxis.append(ax / np.linalg.norm(ax))
            p = floats(j.get("pos"), 3)
            jpos.append(p if p is not None else np.zeros(3))
            scale = m.angle(1.0) if t == "hinge" else 1.0
            qref.append(float(j.get("ref", "0")) * scale)
            rng = floats(j.get("range"), 2)
            if j.get("limited", "auto") == "false" or rng is None:
                lower.append(-math.pi if t == "hinge" else -1.0)
                upper.append(math.pi if t == "hinge" else 1.0)
            else:
                lower.append(float(rng[0]) * scale)
                upper.append(float(rng[1]) * scale)
            fr = floats(j.get("actuatorfrcrange"), 2)
            effort.append(float(max(abs(fr[0]), abs(fr[1]))) if fr is not None else math.inf)
            armature.append(float(j.get("armature", "0")))
            damping.append(float(j.get("damping", "0")))
        link_bodies[-1].append(body)
        T_link_body[-1].append(T_acc.copy())
    if not joint_names:
        raise InputError(f"{path}: no movable joint between {root!r} and {tip!r}")
    n = len(joint_names)
    T_link_tip = T_acc @ T_body_tip

    # bodies off the chain join the link of their chain ancestor, their joints held
    def attach(bb: Body, li: int, T_lb: F64) -> None:
        for c in bb.children:
            if id(c) in on_chain:
                continue
            link_bodies[li].append(c)
            T_link_body[li].append(T_lb @ placed(c))
            attach(c, li, T_link_body[li][-1])

    for li in range(n + 1):
        for bb, T in list(zip(link_bodies[li], T_link_body[li], strict=True)):
            attach(bb, li, T)

    body_names: list[str] = []

    def body_index(name: str) -> int:
        if name not in body_names:
            body_names.append(name)
        return body_names.index(name)

    mass = np.zeros(n)
    com = np.zeros((n, 3))
    inertia = np.zeros((n, 3, 3))
    sph: list[F64] = []
    sph_link: list[int] = []
    sph_body: list[int] = []
    for li in range(n + 1):
        parts = []
        for bb, T in zip(link_bodies[li], T_link_body[li], strict=True):
            mi, ci, Ii = _inertial(m, bb)
            if mi > 0:
                R = T[:3, :3]
                parts.append((mi, R @ ci + T[:3, 3], R @ Ii @ R.T))
            for a, T_bg in bb.geoms:
                if not is_collision(a):
                    continue
                s = transform_spheres(reader.spheres(a, T_bg, bb.name), T, margin)
                sph.append(s)
                sph_link.extend([li] * s.shape[0])
                sph_body.extend([body_index(bb.name)] * s.shape[0])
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
    static_body: list[int] = []

    def statics(bb: Body, T_root_b: F64) -> None:
        if id(bb) in chain_side:
            return
        for a, T_bg in bb.geoms:
            if not is_collision(a):
                continue
            gname = a.get("name") or f"{bb.name}/geom{len(names)}"
            if a.get("type") == "mesh":
                for k, s in enumerate(transform_spheres(reader.mesh_spheres(a, bb.name), T_bg)):
                    kinds.append(PRIM_SPHERE)
                    Ts.append(T_root_b @ T_from_Rt(np.eye(3), s[:3]))
                    sizes.append(np.array([s[3], 0.0, 0.0]))
                    names.append(f"{gname}/sphere{k}")
                    static_body.append(body_index(bb.name))
                continue
            kind, T, size = reader.primitive(a, T_bg, bb.name)
            kinds.append(kind)
            static_body.append(body_index(bb.name))
            Ts.append(T_root_b @ T)
            sizes.append(size)
            names.append(gname)
        for c in bb.children:
            statics(c, T_root_b @ placed(c))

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

    R_world_root = root_pose(root_b)[:3, :3]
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
        body_names=tuple(body_names),
        sphere_body=np.array(sph_body, np.int64),
        static_body=np.array(static_body, np.int64),
    )
    excluded = list(excluded_pairs)
    for ex in m.root.iter("exclude"):  # <contact><exclude>: never checked by the planner either
        excluded.append((ex.get("body1", ""), ex.get("body2", "")))
    if srdf is not None:
        excluded += read_disabled_pairs(Path(srdf))
    return with_collision_pairs(
        model,
        excluded=tuple(excluded),
        sample_rules=srdf is None,
        never_samples=never_samples if srdf is None else 0,
    )
