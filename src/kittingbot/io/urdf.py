"""A robot's MJCF as a kinematic tree (:class:`RobotTree`) and as URDF with its meshes, so that
ROS tools (RViz, Foxglove, MoveIt, robot_state_publisher) show the robot of the twin.

The MJCF is compiled by MuJoCo (the one place outside ``sim/`` that imports it: its compiler
resolves defaults, ``fromto``, ``zaxis`` and euler angles), and every body below the root becomes
a link whose frame is the body's frame, so link poses equal MuJoCo's body poses. Primitive geoms
(box, cylinder, sphere) stay URDF primitives; capsules, ellipsoids and meshes are written as
STL files in ``meshes/`` beside the URDF. Sites become fixed frames, cameras fixed optical frames
(``<camera>_optical_frame``: x right, y down, z forward). The root's own joints (the base's
planar DoF) are left out: in ROS the base pose is the ``odom → base_link`` transform.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import trimesh
from numpy.typing import NDArray

from kittingbot.config.robot import RobotDescription
from kittingbot.core.errors import InputError
from kittingbot.core.transforms import T_from_Rt, quat_to_R

F64 = NDArray[np.float64]

ROOT_LINK = "base_link"
"""URDF name of the root body's link (REP 105)."""
OPTICAL_SUFFIX = "_optical_frame"
MJCAM_TO_OPTICAL = np.diag([1.0, -1.0, -1.0, 1.0])
DEFAULT_VELOCITY = 1.0
"""rad/s or m/s written for a joint without a given velocity limit (URDF requires one)."""


@dataclass(frozen=True)
class Shape:
    """One geometry of a link: ``kind`` "box" (``size`` = full extents x, y, z in m), "cylinder"
    (radius, length along z, 0), "sphere" (radius, 0, 0) or "mesh" (``vertices`` (v, 3) m and
    ``faces`` (f, 3) in the shape's frame); ``T_link_shape`` (4, 4); ``rgba`` in [0, 1]."""

    name: str
    kind: str
    T_link_shape: F64
    size: F64
    rgba: tuple[float, float, float, float]
    vertices: F64 | None = None
    faces: NDArray[np.int64] | None = None


@dataclass(frozen=True)
class Inertial:
    """Mass (kg), pose of the principal inertia frame in the link ``T_link_com`` (4, 4) and the
    principal moments ``diag`` (3,) kg·m²."""

    mass: float
    T_link_com: F64
    diag: F64


@dataclass(frozen=True)
class Link:
    """A rigid link: its name, inertia (None for a frame), visual and collision shapes."""

    name: str
    inertial: Inertial | None
    visuals: tuple[Shape, ...] = ()
    collisions: tuple[Shape, ...] = ()


@dataclass(frozen=True)
class Joint:
    """A joint from ``parent`` to ``child``: ``kind`` "revolute", "prismatic" or "fixed";
    ``T_parent_child`` (4, 4) the child's frame at q = 0; ``axis`` (3,) unit, child frame;
    ``lower``/``upper`` (rad or m), ``velocity`` (per s), ``effort`` (N·m or N); ``mimic``
    names the joint this one copies (q = ``mimic`` q), "" if none."""

    name: str
    kind: str
    parent: str
    child: str
    T_parent_child: F64
    axis: F64
    lower: float = 0.0
    upper: float = 0.0
    velocity: float = 0.0
    effort: float = 0.0
    mimic: str = ""


@dataclass(frozen=True)
class RobotTree:
    """A robot as a tree of links and joints (URDF's model), rooted at ``root``."""

    name: str
    root: str
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]

    @property
    def movable(self) -> tuple[str, ...]:
        """Names of the joints that move (revolute, prismatic), mimic joints included."""
        return tuple(j.name for j in self.joints if j.kind != "fixed")

    def link_poses(self, q: Mapping[str, float]) -> dict[str, F64]:
        """Pose (4, 4) of every link in the root frame at joint positions ``q`` (rad or m by
        name; missing joints at 0, mimic joints follow the joint they copy)."""
        poses = {self.root: np.eye(4)}
        for j in self.joints:  # parents come first (see robot_tree_from_mjcf)
            poses[j.child] = poses[j.parent] @ self.joint_transform(j, q)
        return poses

    @staticmethod
    def joint_transform(j: Joint, q: Mapping[str, float]) -> F64:
        """``T_parent_child`` of joint ``j`` at positions ``q``."""
        if j.kind == "fixed":
            return j.T_parent_child
        v = float(q.get(j.mimic or j.name, 0.0))
        M = np.eye(4)
        if j.kind == "revolute":
            M[:3, :3] = _axis_angle(j.axis, v)
        else:
            M[:3, 3] = j.axis * v
        out: F64 = j.T_parent_child @ M
        return out


def _axis_angle(axis: F64, angle: float) -> F64:
    a = axis / np.linalg.norm(axis)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    R: F64 = np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)
    return R


def _pose(pos: F64, quat: F64) -> F64:
    return T_from_Rt(quat_to_R(np.asarray(quat, np.float64)), np.asarray(pos, np.float64))


# ---------------------------------------------------------------------------------- MJCF in
def robot_tree_from_mjcf(
    path: Path,
    root_body: str,
    velocity: Mapping[str, float] | None = None,
    effort: Mapping[str, float] | None = None,
) -> RobotTree:
    """The subtree of ``root_body`` in the MJCF at ``path`` as a :class:`RobotTree` (root link
    :data:`ROOT_LINK`). ``velocity``/``effort`` give joint limits by name (default: the joint's
    ``actuatorfrcrange`` or its actuator's force range for effort, :data:`DEFAULT_VELOCITY`).
    A joint equality ``j1 = j2`` makes ``j1`` a mimic of ``j2``. InputError if the file does
    not compile, the root is missing, or a body has more than one joint or a joint off its
    body's origin (URDF joints sit at the child link's origin)."""
    try:
        m = mujoco.MjModel.from_xml_path(str(path))
    except (ValueError, OSError) as e:
        raise InputError(f"{path}: MuJoCo cannot compile it ({e})") from e
    rid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, root_body)
    if rid < 0:
        raise InputError(f"{path}: no body named {root_body!r}")
    velocity = dict(velocity or {})
    effort = dict(effort or {})
    name = {rid: ROOT_LINK}

    def body_name(b: int) -> str:
        return name.get(b) or m.body(b).name or f"body_{b}"

    mimic = _mimics(m)
    act_force = _actuator_forces(m)
    links: list[Link] = []
    joints: list[Joint] = []
    in_tree = {rid}
    for b in range(m.nbody):  # MuJoCo numbers parents before children
        if b != rid and int(m.body_parentid[b]) not in in_tree:
            continue
        in_tree.add(b)
        links.append(_link(m, b, body_name(b)))
        if b != rid:
            parent = body_name(int(m.body_parentid[b]))
            joints.append(
                _body_joint(m, path, b, parent, body_name(b), velocity, effort, mimic, act_force)
            )
        for sid in np.flatnonzero(m.site_bodyid == b):
            s = m.site(int(sid))
            links.append(Link(s.name, None))
            joints.append(
                Joint(f"{s.name}_joint", "fixed", body_name(b), s.name,
                      _pose(s.pos, s.quat), np.zeros(3))
            )  # fmt: skip
        for cid in np.flatnonzero(m.cam_bodyid == b):
            c = m.cam(int(cid))
            frame = f"{c.name}{OPTICAL_SUFFIX}"
            links.append(Link(frame, None))
            joints.append(
                Joint(f"{frame}_joint", "fixed", body_name(b), frame,
                      _pose(c.pos, c.quat) @ MJCAM_TO_OPTICAL, np.zeros(3))
            )  # fmt: skip
    return RobotTree(m.names[: m.names.index(b"\x00")].decode() or "robot", ROOT_LINK,
                     tuple(links), tuple(joints))  # fmt: skip


def _body_joint(
    m: mujoco.MjModel, path: Path, b: int, parent: str, child: str,
    velocity: Mapping[str, float], effort: Mapping[str, float], mimic: Mapping[str, str],
    act_force: Mapping[str, float],
) -> Joint:  # fmt: skip
    """The joint that carries body ``b`` (named ``child``) on its parent (a fixed one if none)."""
    T_parent_body = _pose(m.body_pos[b], m.body_quat[b])
    jn = int(m.body_jntnum[b])
    if jn == 0:
        return Joint(f"{child}_fixed", "fixed", parent, child, T_parent_body, np.zeros(3))
    j = m.jnt(int(m.body_jntadr[b]))
    kind = {int(mujoco.mjtJoint.mjJNT_HINGE): "revolute",
            int(mujoco.mjtJoint.mjJNT_SLIDE): "prismatic"}.get(int(j.type[0]))  # fmt: skip
    if jn > 1 or kind is None:
        raise InputError(
            f"{path}: body {child!r} has {jn} joint(s) of type {int(j.type[0])}; "
            "URDF needs one hinge or slide per link"
        )
    if np.linalg.norm(j.pos) > 1e-12 or abs(float(m.qpos0[j.qposadr[0]])) > 1e-12:
        raise InputError(
            f"{path}: joint {j.name!r} is off its body's origin or has a reference "
            "position; URDF joints sit at the child link's origin at q = 0"
        )
    limited = bool(j.limited[0])
    lo, hi = (float(j.range[0]), float(j.range[1])) if limited else (-math.pi, math.pi)
    frc = float(m.jnt_actfrcrange[j.id][1]) if m.jnt_actfrclimited[j.id] else 0.0
    return Joint(
        j.name, kind, parent, child, T_parent_body, np.array(j.axis, np.float64), lo, hi,
        float(velocity.get(j.name, DEFAULT_VELOCITY)),
        float(effort.get(j.name, frc or act_force.get(j.name, 0.0))), mimic.get(j.name, ""),
    )  # fmt: skip


def _mimics(md: mujoco.MjModel) -> dict[str, str]:
    """Joint equalities ``q1 = q2`` (polycoef 0 1 0 0 0) as {joint1: joint2}."""
    out = {}
    for e in range(md.neq):
        if int(md.eq_type[e]) != int(mujoco.mjtEq.mjEQ_JOINT):
            continue
        coef = md.eq_data[e][:5]
        if np.allclose(coef, [0.0, 1.0, 0.0, 0.0, 0.0]):
            j1 = md.jnt(int(md.eq_obj1id[e])).name
            j2 = md.jnt(int(md.eq_obj2id[e])).name
            out[j1] = j2
    return out


def _actuator_forces(md: mujoco.MjModel) -> dict[str, float]:
    """Force limit (N or N·m) of the actuator driving each joint directly."""
    out = {}
    for a in range(md.nu):
        if int(md.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
            continue
        if md.actuator_forcelimited[a]:
            jid = int(md.actuator_trnid[a][0])
            out[md.jnt(jid).name] = float(md.actuator_forcerange[a][1])
    return out


def _link(md: mujoco.MjModel, b: int, name: str) -> Link:
    """Body ``b`` as a link: its inertia and its geoms (those that collide as collisions, the
    others as visuals)."""
    mass = float(md.body_mass[b])
    inertial = (
        Inertial(mass, _pose(md.body_ipos[b], md.body_iquat[b]),
                 np.array(md.body_inertia[b], np.float64))
        if mass > 0
        else None
    )  # fmt: skip
    visuals: list[Shape] = []
    collisions: list[Shape] = []
    for k, g in enumerate(np.flatnonzero(md.geom_bodyid == b)):
        shape = _shape(md, int(g), f"{name}_geom{k}")
        collides = md.geom_contype[g] or md.geom_conaffinity[g]
        (collisions if collides else visuals).append(shape)
    return Link(name, inertial, tuple(visuals), tuple(collisions))


def _shape(md: mujoco.MjModel, g: int, fallback: str) -> Shape:
    geom = md.geom(g)
    T = _pose(geom.pos, geom.quat)
    size = np.array(geom.size, np.float64)
    mat = int(geom.matid[0])
    rgba = md.mat_rgba[mat] if mat >= 0 else geom.rgba
    rgba_t = (float(rgba[0]), float(rgba[1]), float(rgba[2]), float(rgba[3]))
    name = geom.name or fallback
    t = int(geom.type[0])
    G = mujoco.mjtGeom
    if t == int(G.mjGEOM_BOX):
        return Shape(name, "box", T, 2.0 * size, rgba_t)
    if t == int(G.mjGEOM_CYLINDER):
        return Shape(name, "cylinder", T, np.array([size[0], 2.0 * size[1], 0.0]), rgba_t)
    if t == int(G.mjGEOM_SPHERE):
        return Shape(name, "sphere", T, np.array([size[0], 0.0, 0.0]), rgba_t)
    if t == int(G.mjGEOM_CAPSULE):
        tm = trimesh.creation.capsule(height=2.0 * size[1], radius=size[0], count=[36, 36])
    elif t == int(G.mjGEOM_ELLIPSOID):
        tm = trimesh.creation.icosphere(subdivisions=3)
        tm.apply_scale(size)
    elif t == int(G.mjGEOM_MESH):
        mid = int(geom.dataid[0])
        v0, nv = int(md.mesh_vertadr[mid]), int(md.mesh_vertnum[mid])
        f0, nf = int(md.mesh_faceadr[mid]), int(md.mesh_facenum[mid])
        verts = np.array(md.mesh_vert[v0 : v0 + nv], np.float64)
        faces = np.array(md.mesh_face[f0 : f0 + nf], np.int64)
        tm = trimesh.Trimesh(verts, faces, process=False)
    else:
        raise InputError(f"geom {name!r}: type {t} (plane, height field) has no URDF form")
    return Shape(name, "mesh", T, np.ones(3), rgba_t,
                 np.asarray(tm.vertices, np.float64), np.asarray(tm.faces, np.int64))  # fmt: skip


# --------------------------------------------------------------------------------- URDF out
def rpy_of(R: F64) -> tuple[float, float, float]:
    """URDF roll, pitch, yaw (fixed axes x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll)) of ``R``."""
    pitch = math.asin(max(-1.0, min(1.0, -float(R[2, 0]))))
    if abs(float(R[2, 0])) < 1.0 - 1e-12:
        return (math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0]))
    return (0.0, pitch, math.atan2(-R[0, 1], R[1, 1]))  # gimbal lock: roll folded into yaw


def _fmt(values: object) -> str:
    return " ".join(repr(float(v)) for v in np.asarray(values, np.float64).ravel())


def _origin(parent: ET.Element, T: F64) -> None:
    ET.SubElement(parent, "origin", xyz=_fmt(T[:3, 3]), rpy=_fmt(rpy_of(T[:3, :3])))


def _geometry(parent: ET.Element, s: Shape, mesh_uri: str) -> None:
    g = ET.SubElement(parent, "geometry")
    if s.kind == "box":
        ET.SubElement(g, "box", size=_fmt(s.size))
    elif s.kind == "cylinder":
        ET.SubElement(g, "cylinder", radius=repr(float(s.size[0])), length=repr(float(s.size[1])))
    elif s.kind == "sphere":
        ET.SubElement(g, "sphere", radius=repr(float(s.size[0])))
    else:
        ET.SubElement(g, "mesh", filename=f"{mesh_uri}{s.name}.stl")


def urdf_xml(tree: RobotTree, mesh_uri: str) -> ET.Element:
    """The URDF document of ``tree``; mesh files are named ``{mesh_uri}{shape}.stl``."""
    robot = ET.Element("robot", name=tree.name)
    materials: dict[tuple[float, ...], str] = {}
    for link in tree.links:
        for s in (*link.visuals, *link.collisions):
            if s.rgba not in materials:
                materials[s.rgba] = f"color_{len(materials)}"
                mat = ET.SubElement(robot, "material", name=materials[s.rgba])
                ET.SubElement(mat, "color", rgba=" ".join(f"{v:.4g}" for v in s.rgba))
    for link in tree.links:
        el = ET.SubElement(robot, "link", name=link.name)
        if link.inertial is not None:
            ine = ET.SubElement(el, "inertial")
            _origin(ine, link.inertial.T_link_com)
            ET.SubElement(ine, "mass", value=repr(link.inertial.mass))
            ixx, iyy, izz = (repr(float(v)) for v in link.inertial.diag)
            ET.SubElement(ine, "inertia", ixx=ixx, ixy="0", ixz="0", iyy=iyy, iyz="0", izz=izz)
        for s in link.visuals:
            v = ET.SubElement(el, "visual", name=s.name)
            _origin(v, s.T_link_shape)
            _geometry(v, s, mesh_uri)
            ET.SubElement(v, "material", name=materials[s.rgba])
        for s in link.collisions:
            c = ET.SubElement(el, "collision", name=s.name)
            _origin(c, s.T_link_shape)
            _geometry(c, s, mesh_uri)
    for j in tree.joints:
        el = ET.SubElement(robot, "joint", name=j.name, type=j.kind)
        _origin(el, j.T_parent_child)
        ET.SubElement(el, "parent", link=j.parent)
        ET.SubElement(el, "child", link=j.child)
        if j.kind == "fixed":
            continue
        ET.SubElement(el, "axis", xyz=_fmt(j.axis))
        ET.SubElement(el, "limit", lower=repr(j.lower), upper=repr(j.upper),
                      effort=repr(j.effort), velocity=repr(j.velocity))  # fmt: skip
        if j.mimic:
            ET.SubElement(el, "mimic", joint=j.mimic, multiplier="1", offset="0")
    ET.indent(robot)
    return robot


def write_urdf(tree: RobotTree, out_dir: Path, mesh_uri: str | None = None) -> Path:
    """Write ``<name>.urdf`` and its meshes (``meshes/*.stl``) into ``out_dir``; the URDF's path.

    ``mesh_uri`` prefixes the mesh file names in the URDF (e.g. ``package://pkg/meshes/``);
    default ``meshes/``, relative to the URDF."""
    out_dir.mkdir(parents=True, exist_ok=True)
    mesh_dir = out_dir / "meshes"
    for link in tree.links:
        for s in (*link.visuals, *link.collisions):
            if s.kind == "mesh":
                assert s.vertices is not None and s.faces is not None
                mesh_dir.mkdir(exist_ok=True)
                trimesh.Trimesh(s.vertices, s.faces, process=False).export(
                    mesh_dir / f"{s.name}.stl"
                )
    path = out_dir / f"{tree.name}.urdf"
    doc = ET.ElementTree(urdf_xml(tree, "meshes/" if mesh_uri is None else mesh_uri))
    doc.write(path, encoding="utf-8", xml_declaration=True)
    return path


def description_tree(robot: RobotDescription) -> RobotTree:
    """A robot description's MJCF below its base body as a tree, with the description's speeds
    and torques: arm and pan-tilt joints, and each gripper finger at half the opening's speed
    and at the gripper's force."""
    arm, ptu, g = robot.arm, robot.ptu, robot.gripper
    velocity = dict(zip(arm.joint_names, arm.max_speed, strict=True))
    velocity |= dict(zip(ptu.joints, ptu.max_speed_radps, strict=True))
    velocity |= dict.fromkeys(g.finger_joints, g.max_speed_mps / 2.0)
    effort = dict(zip(arm.joint_names, arm.max_torque, strict=True))
    effort |= dict(zip(ptu.joints, ptu.max_torque_nm, strict=True))
    effort |= dict.fromkeys(g.finger_joints, g.max_force_n)
    return robot_tree_from_mjcf(robot.model_path, robot.base.body, velocity, effort)
