"""Independent check of arm trajectories on a robot's URDF meshes and a scene's objects.

Exact mesh collision with FCL between the URDF's collision geometry (meshes and primitives) and
the scene's collision objects, link poses from MuJoCo's own URDF kinematics — nothing of the
planner's sphere model or forward kinematics.

Self-collision pairs: every pair of links except those the SRDF disables, the problem allows
(its allowed collision matrix) and, without an SRDF, parent–child links. Configurations are
sampled on the trajectory's cubic Hermite interpolation so that no planned joint moves more
than ``max_joint_step`` rad and no point of a link's geometry more than ``max_point_step`` m
between checked samples; a sample fails on any contact (touching counts) or a joint outside
its URDF limits.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import fcl
import mujoco
import numpy as np
from numpy.typing import NDArray

from kittingbot.core.errors import InputError
from kittingbot.core.records import CheckReport, JointTrajectory
from kittingbot.core.transforms import T_from_Rt
from kittingbot.planning.moveit import SceneObject
from kittingbot.planning.robot_model.mesh_spheres import load_mesh
from kittingbot.planning.robot_model.srdf import read_disabled_pairs
from kittingbot.planning.robot_model.urdf import resolve_mesh
from kittingbot.sim.trajectory_check import hermite

F64 = NDArray[np.float64]

MAX_JOINT_STEP = float(np.radians(0.5))
"""rad: largest step of any planned joint between two checked configurations."""
MAX_POINT_STEP = 0.005
"""m: largest motion of any point of the robot's geometry between two checked configurations."""
LIMIT_TOL = 1e-6
"""rad or m: how far outside its URDF limits a joint may be (round-off)."""


def _rpy_R(rpy: F64) -> F64:
    r, p, y = rpy
    cx, sx, cy, sy, cz, sz = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _origin(el: ET.Element) -> F64:
    o = el.find("origin")
    if o is None:
        return np.eye(4)
    xyz = np.array([float(v) for v in o.get("xyz", "0 0 0").split()])
    rpy = np.array([float(v) for v in o.get("rpy", "0 0 0").split()])
    return T_from_Rt(_rpy_R(rpy), xyz)


def _bvh(vertices: F64, faces: NDArray[np.int64]) -> fcl.BVHModel:
    m = fcl.BVHModel()
    m.beginModel(len(vertices), len(faces))
    m.addSubModel(np.asarray(vertices, np.float64), np.asarray(faces, np.int64))
    m.endModel()
    return m


def _tf(T: F64) -> fcl.Transform:
    return fcl.Transform(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


@dataclass
class _Part:
    """One collision geometry of a link: its FCL object, pose in the link, bounding radius."""

    link: str
    obj: fcl.CollisionObject
    T_link_geom: F64
    radius: float


class MeshTrajectoryChecker:
    """A :class:`~kittingbot.core.records.TrajectoryChecker` on a URDF's collision geometry.

    ``urdf`` the robot (``package_dirs`` resolve ``package://``), ``joint_names`` the planned
    joints in trajectory order, ``objects`` the scene in the world frame, ``T_world_root``
    (4, 4) the URDF root in the world, ``joint_values`` the other joints (fingers; mimic joints
    follow their leader), ``srdf`` and ``allowed`` (link pairs) the self-collision pairs left
    out.
    """

    def __init__(
        self,
        urdf: Path,
        joint_names: Sequence[str],
        objects: Sequence[SceneObject],
        *,
        T_world_root: F64 | None = None,
        joint_values: Mapping[str, float] | None = None,
        srdf: Path | None = None,
        allowed: Iterable[tuple[str, str]] = (),
        package_dirs: Mapping[str, Path] | None = None,
        max_joint_step: float = MAX_JOINT_STEP,
        max_point_step: float = MAX_POINT_STEP,
    ) -> None:
        self.joint_names = tuple(joint_names)
        self.max_joint_step = float(max_joint_step)
        self.max_point_step = float(max_point_step)
        urdf = Path(urdf)
        try:
            robot = ET.parse(urdf).getroot()
        except (ET.ParseError, OSError) as e:
            raise InputError(f"{urdf}: cannot read URDF ({e})") from e
        self.parts = self._parts(robot, urdf, package_dirs)
        self._kinematics(robot, joint_values or {})
        T0 = np.eye(4) if T_world_root is None else np.asarray(T_world_root, np.float64)
        self.T_world_root = T0
        self.world = fcl.DynamicAABBTreeCollisionManager()
        self.world_objs = [self._scene_object(o) for o in objects]
        if self.world_objs:
            self.world.registerObjects(self.world_objs)
            self.world.setup()
        skip = {frozenset(p) for p in allowed}
        if srdf is not None:
            skip |= {frozenset(p) for p in read_disabled_pairs(Path(srdf))}
        else:
            for j in robot.findall("joint"):
                pa, ch = j.find("parent"), j.find("child")
                if pa is not None and ch is not None:
                    skip.add(frozenset((pa.get("link", ""), ch.get("link", ""))))
        moving = self._moving_links()
        self.self_pairs = [
            (a, b)
            for a in range(len(self.parts))
            for b in range(a + 1, len(self.parts))
            if self.parts[a].link != self.parts[b].link
            and frozenset((self.parts[a].link, self.parts[b].link)) not in skip
            and (self.parts[a].link in moving or self.parts[b].link in moving)
        ]
        self._req = fcl.CollisionRequest()

    # ------------------------------------------------------------------ set-up
    def _parts(
        self, robot: ET.Element, urdf: Path, package_dirs: Mapping[str, Path] | None
    ) -> list[_Part]:
        parts = []
        for lk in robot.findall("link"):
            name = lk.get("name", "")
            for col in lk.findall("collision"):
                g = col.find("geometry")
                shape = g[0] if g is not None and len(g) else None
                if shape is None:
                    raise InputError(f"{urdf}: a <collision> of link {name} has no geometry")
                if shape.tag == "mesh":
                    path = resolve_mesh(shape.get("filename", ""), urdf, package_dirs, name)
                    scale = np.array([float(v) for v in shape.get("scale", "1 1 1").split()])
                    v, f = load_mesh(path, scale)
                    geom, rad = _bvh(v, f), float(np.linalg.norm(v, axis=1).max())
                elif shape.tag == "box":
                    s = np.array([float(v) for v in shape.get("size", "0 0 0").split()])
                    geom, rad = fcl.Box(*s), float(np.linalg.norm(s) / 2)
                elif shape.tag == "cylinder":
                    r, h = float(shape.get("radius", "0")), float(shape.get("length", "0"))
                    geom, rad = fcl.Cylinder(r, h), float(np.hypot(r, h / 2))
                elif shape.tag == "sphere":
                    r = float(shape.get("radius", "0"))
                    geom, rad = fcl.Sphere(r), r
                else:
                    raise InputError(f"{urdf}: collision <{shape.tag}> of link {name} unknown")
                T = _origin(col)
                reach = rad + float(np.linalg.norm(T[:3, 3]))
                parts.append(_Part(name, fcl.CollisionObject(geom), T, reach))
        if not parts:
            raise InputError(f"{urdf}: no collision geometry")
        return parts

    def _kinematics(self, robot: ET.Element, joint_values: Mapping[str, float]) -> None:
        """MuJoCo model of the URDF's kinematic tree alone (geometry stripped, no fused
        bodies), the planned joints' qpos addresses and the other joints set."""
        tree = ET.fromstring(ET.tostring(robot))
        for lk in tree.findall("link"):
            for tag in ("visual", "collision"):
                for el in lk.findall(tag):
                    lk.remove(el)
            if lk.find("inertial") is None:  # MuJoCo wants mass on moving bodies
                ine = ET.SubElement(lk, "inertial")
                ET.SubElement(ine, "mass", value="0.01")
                ET.SubElement(ine, "inertia", ixx="1e-5", iyy="1e-5", izz="1e-5",
                              ixy="0", ixz="0", iyz="0")  # fmt: skip
        mj = ET.Element("mujoco")
        ET.SubElement(mj, "compiler", fusestatic="false", discardvisual="true")
        tree.insert(0, mj)
        try:
            self.model = mujoco.MjModel.from_xml_string(ET.tostring(tree, encoding="unicode"))
        except ValueError as e:
            raise InputError(f"MuJoCo cannot read the URDF's kinematic tree ({e})") from e
        m = self.model
        self.data = mujoco.MjData(m)
        jid = {m.joint(j).name: j for j in range(m.njnt)}
        missing = [j for j in self.joint_names if j not in jid]
        if missing:
            raise InputError(f"the URDF has no joint {missing[0]!r}")
        self._qadr = np.array([m.jnt_qposadr[jid[j]] for j in self.joint_names], np.int64)
        self.lower = np.array([m.jnt_range[jid[j], 0] for j in self.joint_names])
        self.upper = np.array([m.jnt_range[jid[j], 1] for j in self.joint_names])
        limited = np.array([m.jnt_limited[jid[j]] for j in self.joint_names], bool)
        self.lower[~limited], self.upper[~limited] = -np.inf, np.inf
        values = dict(joint_values)
        for k in range(m.neq):  # mimic joints: joint1 = c0 + c1 joint2
            if m.eq_type[k] == mujoco.mjtEq.mjEQ_JOINT:
                j1, j2 = m.joint(m.eq_obj1id[k]).name, m.joint(m.eq_obj2id[k]).name
                if j1 not in values and j2 in values:
                    values[j1] = float(m.eq_data[k, 0] + m.eq_data[k, 1] * values[j2])
        self.data.qpos[:] = m.qpos0
        for name, v in values.items():
            if name in jid and name not in self.joint_names:
                j = jid[name]
                lo, hi = m.jnt_range[j] if m.jnt_limited[j] else (-np.inf, np.inf)
                self.data.qpos[m.jnt_qposadr[j]] = float(np.clip(v, lo, hi))
        self._body = np.array([m.body(p.link).id for p in self.parts], np.int64)

    def _moving_links(self) -> set[str]:
        m = self.model
        first = min(int(m.jnt_bodyid[m.joint(j).id]) for j in self.joint_names)
        moving = set()
        for b in range(m.nbody):
            x = b
            while x > 0 and x != first:
                x = int(m.body_parentid[x])
            if x == first:
                moving.add(m.body(b).name)
        return moving

    def _scene_object(self, o: SceneObject) -> fcl.CollisionObject:
        if o.kind == "box":
            g = fcl.Box(*(2 * o.size))
        elif o.kind == "sphere":
            g = fcl.Sphere(float(o.size[0]))
        elif o.kind == "cylinder":
            g = fcl.Cylinder(float(o.size[0]), float(2 * o.size[1]))
        elif o.kind == "mesh":
            g = _bvh(o.vertices, o.faces)
        else:
            raise InputError(f"scene object {o.name}: kind {o.kind!r} unknown")
        return fcl.CollisionObject(g, _tf(o.T_world_shape))

    # ------------------------------------------------------------------ checks
    def _place(self, q: F64) -> F64:
        """Set every link part at configuration q (n,); their world poses (G, 4, 4)."""
        d = self.data
        d.qpos[self._qadr] = q
        mujoco.mj_kinematics(self.model, d)
        Ts = np.empty((len(self.parts), 4, 4))
        for k, (p, b) in enumerate(zip(self.parts, self._body, strict=True)):
            T_root_b = T_from_Rt(d.xmat[b].reshape(3, 3), d.xpos[b])
            Ts[k] = self.T_world_root @ T_root_b @ p.T_link_geom
            p.obj.setTransform(_tf(Ts[k]))
        return Ts

    def configuration_fault(self, q: F64) -> tuple[str, F64]:
        """Why configuration q (n,) is invalid ("" if it is not) and the parts' poses."""
        if np.any(q < self.lower - LIMIT_TOL) or np.any(q > self.upper + LIMIT_TOL):
            k = int(np.argmax((q < self.lower - LIMIT_TOL) | (q > self.upper + LIMIT_TOL)))
            return f"joint {self.joint_names[k]} outside its limits ({q[k]:.4f})", np.zeros(0)
        Ts = self._place(q)
        res = fcl.CollisionResult()
        for p in self.parts:
            if self.world_objs:
                data = fcl.CollisionData(request=self._req)
                self.world.collide(p.obj, data, fcl.defaultCollisionCallback)
                if data.result.is_collision:
                    return f"link {p.link} collides with the scene", Ts
        for a, b in self.self_pairs:
            if fcl.collide(self.parts[a].obj, self.parts[b].obj, self._req, res):
                return f"links {self.parts[a].link} and {self.parts[b].link} collide", Ts
        return "", Ts

    def check(self, trajectory: JointTrajectory) -> CheckReport:
        """Check a timed trajectory densely (see the module doc); the report names the first
        failing sample found."""
        if tuple(trajectory.joint_names) != self.joint_names:
            return CheckReport(False, f"trajectory joints {trajectory.joint_names} differ")
        t = trajectory.times
        P = trajectory.positions
        if P.shape[0] == 1:
            why, _ = self.configuration_fault(P[0])
            return CheckReport(not why, why, 0.0 if why else float("nan"))
        steps = np.maximum(1, np.ceil(np.abs(np.diff(P, axis=0)).max(axis=1)
                                      / self.max_joint_step)).astype(int)  # fmt: skip
        times = np.concatenate([t[:1]] + [np.linspace(t[i], t[i + 1], k + 1)[1:]
                                          for i, k in enumerate(steps.tolist())])  # fmt: skip
        rad = np.array([p.radius for p in self.parts])
        prev: F64 | None = None
        t_prev = 0.0
        todo = list(times[::-1])
        while todo:
            tk = todo.pop()
            q = hermite(trajectory, np.array([tk]))[0]
            why, Ts = self.configuration_fault(q)
            if why:
                return CheckReport(False, f"{why} at t = {tk:.3f} s", float(tk))
            if prev is not None:
                # chord of any point of a part: |Δorigin| + r · |ΔR|_F / √2
                move = np.linalg.norm(Ts[:, :3, 3] - prev[:, :3, 3], axis=1) + rad * np.linalg.norm(
                    Ts[:, :3, :3] - prev[:, :3, :3], axis=(1, 2)
                ) / np.sqrt(2.0)
                worst = float(move.max())
                if worst > self.max_point_step and tk - t_prev > 1e-9:
                    k = int(np.ceil(worst / self.max_point_step))
                    todo.append(tk)
                    todo.extend(np.linspace(t_prev, tk, k + 1)[1:-1][::-1])
                    continue
            prev, t_prev = Ts, tk
        return CheckReport(True, "", float("nan"))
