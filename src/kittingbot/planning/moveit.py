"""MoveIt problem files (PlanningScene and MotionPlanRequest YAML) as planning problems.

``moveit_msgs/PlanningScene`` and ``moveit_msgs/MotionPlanRequest`` as YAML, e.g.
MotionBenchMaker's ``sceneNNNN.yaml`` / ``requestNNNN.yaml``.

Collision objects: boxes (dimensions x, y, z), spheres (radius), cylinders (height, radius —
MoveIt's order) and meshes (vertices and triangles), posed by the object's ``pose`` (if any)
times each shape's pose; positions in m, quaternions as MoveIt writes them, (x, y, z, w),
turned into this project's (w, x, y, z). Goals: the first goal constraint, either joint
constraints (a joint-space goal) or a position plus an orientation constraint on one link (a
pose goal). The scene's allowed collision matrix names robot link pairs never checked. Anything
else these files can hold and the loader does not read (cones, attached objects, path
constraints, planes) is an InputError naming the file and the field.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from kittingbot.core.errors import InputError
from kittingbot.core.transforms import T_from_Rt, quat_to_R
from kittingbot.planning.primitives import PRIM_BOX, PRIM_CYLINDER, PRIM_SPHERE, Primitives

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

SHAPE_TYPES = {1: "box", 2: "sphere", 3: "cylinder", 4: "cone"}
"""shape_msgs/SolidPrimitive type codes (YAML from rosbag/ros2 writes the number)."""
WORLD_FRAMES = ("", "world", "/world")
"""frame ids read as the planning (world) frame."""


@dataclass(frozen=True)
class SceneObject:
    """One collision shape of a scene, in the world frame.

    ``kind`` is "box", "sphere", "cylinder" or "mesh"; ``T_world_shape`` (4, 4) its pose;
    ``size`` (3,) m: box half extents, sphere (r, 0, 0), cylinder (r, half height, 0) (along
    local z), unused for a mesh; ``vertices`` (V, 3) m and ``faces`` (F, 3) of a mesh (in the
    shape frame), empty otherwise. ``name`` is the object id (and shape index).
    """

    name: str
    kind: str
    T_world_shape: F64
    size: F64
    vertices: F64
    faces: I64


@dataclass(frozen=True)
class PoseTarget:
    """A pose goal: ``link`` reaches ``T_world_link`` (4, 4) (position and orientation
    constraint targets; their tolerances are not kept: the goal is the exact pose)."""

    link: str
    T_world_link: F64


@dataclass(frozen=True)
class MotionProblem:
    """A planning problem from a scene and a request file.

    ``name`` (e.g. ``box_panda/0001``) and ``scene`` (the folder); ``objects`` the scene's
    collision shapes in the world frame; ``T_world_root`` (4, 4) the robot's root (virtual
    joint) in the world; ``start`` joint name → value (rad or m) of the start state (the
    scene's robot state overridden by the request's); ``goal_joints`` joint name → value of a
    joint-space goal, or ``goal_pose`` a pose goal (exactly one of them); ``allowed`` robot
    link pairs the scene's allowed collision matrix allows; ``group`` the planning group.
    """

    name: str
    scene: str
    objects: tuple[SceneObject, ...]
    T_world_root: F64
    start: dict[str, float]
    goal_joints: dict[str, float] | None
    goal_pose: PoseTarget | None
    allowed: tuple[tuple[str, str], ...]
    group: str

    def primitives(self) -> Primitives:
        """The analytic objects as planner primitives in the world frame (meshes excluded:
        see :func:`mesh_objects`)."""
        code = {"box": PRIM_BOX, "sphere": PRIM_SPHERE, "cylinder": PRIM_CYLINDER}
        prim = [o for o in self.objects if o.kind in code]
        if not prim:
            return Primitives.empty()
        return Primitives(
            np.array([code[o.kind] for o in prim], np.int64),
            np.stack([o.T_world_shape for o in prim]),
            np.stack([o.size for o in prim]),
            tuple(o.name for o in prim),
        )

    def mesh_objects(self) -> tuple[SceneObject, ...]:
        """The mesh objects."""
        return tuple(o for o in self.objects if o.kind == "mesh")


def _pose(d: Any, where: str) -> F64:
    """Pose (4, 4) of a geometry_msgs/Pose (position, orientation x y z w) or Transform."""
    if not isinstance(d, dict):
        raise InputError(f"{where}: expected a pose (position and orientation)")
    p = d.get("position", d.get("translation", [0.0, 0.0, 0.0]))
    q = d.get("orientation", d.get("rotation", [0.0, 0.0, 0.0, 1.0]))
    p = [p["x"], p["y"], p["z"]] if isinstance(p, dict) else p
    q = [q["x"], q["y"], q["z"], q["w"]] if isinstance(q, dict) else q
    try:
        pv = np.asarray(p, np.float64).reshape(3)
        xyzw = np.asarray(q, np.float64).reshape(4)
    except (ValueError, TypeError, KeyError) as e:
        raise InputError(f"{where}: cannot read the pose ({e})") from e
    nq = float(np.linalg.norm(xyzw))
    if not np.isfinite(nq) or nq < 1e-9:
        raise InputError(f"{where}: the orientation quaternion is zero or not finite")
    wxyz = np.array([xyzw[3], xyzw[0], xyzw[1], xyzw[2]]) / nq
    return T_from_Rt(quat_to_R(wxyz), pv)


def _read(path: Path) -> dict[str, Any]:
    try:
        d = yaml.load(path.read_text(), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except (OSError, yaml.YAMLError) as e:
        raise InputError(f"{path}: cannot read YAML ({e})") from e
    if not isinstance(d, dict):
        raise InputError(f"{path}: expected a mapping at the top level")
    return d


def _joint_state(js: Any, where: str) -> dict[str, float]:
    if not js:
        return {}
    names, pos = js.get("name", []) or [], js.get("position", []) or []
    if len(names) != len(pos):
        raise InputError(f"{where}: {len(names)} joint names but {len(pos)} positions")
    return {str(n): float(v) for n, v in zip(names, pos, strict=True)}


def _root_pose(state: Any, where: str) -> F64 | None:
    """The virtual joint's transform of a robot state's multi-DOF joint state (None if none)."""
    md = (state or {}).get("multi_dof_joint_state") or {}
    tf = md.get("transforms") or []
    if not tf:
        return None
    if len(tf) > 1:
        raise InputError(f"{where}: more than one multi-DOF joint is not supported")
    return _pose(tf[0], f"{where}.multi_dof_joint_state.transforms[0]")


def _objects(scene: dict[str, Any], path: Path) -> list[SceneObject]:
    out: list[SceneObject] = []
    world = scene.get("world") or {}
    for field in ("octomap",):
        if (world.get(field) or {}).get("octomap", {}).get("data"):
            raise InputError(f"{path}: world.{field} is not supported (give collision objects)")
    for i, obj in enumerate(world.get("collision_objects") or []):
        oid = str(obj.get("id", f"object{i}"))
        where = f"{path}: collision object {oid!r}"
        op = obj.get("operation", 0)
        if op not in (0, "0", "ADD", "add", b"\x00"):
            raise InputError(f"{where}: operation {op!r} is not supported (only ADD)")
        frame = str((obj.get("header") or {}).get("frame_id", ""))
        if frame not in WORLD_FRAMES:
            raise InputError(f"{where}: frame_id {frame!r} is not the world frame")
        T_obj = _pose(obj["pose"], f"{where}.pose") if "pose" in obj else np.eye(4)
        if obj.get("planes"):
            raise InputError(f"{where}: planes are not supported")
        prims, poses = obj.get("primitives") or [], obj.get("primitive_poses") or []
        if len(prims) != len(poses):
            raise InputError(f"{where}: {len(prims)} primitives but {len(poses)} poses")
        for k, (pr, po) in enumerate(zip(prims, poses, strict=True)):
            t = pr.get("type")
            kind = SHAPE_TYPES.get(t, str(t)) if isinstance(t, int) else str(t).lower()
            dims = [float(x) for x in (pr.get("dimensions") or [])]
            T = T_obj @ _pose(po, f"{where}.primitive_poses[{k}]")
            size = np.zeros(3)
            need = {"box": 3, "sphere": 1, "cylinder": 2}.get(kind)
            if need is None:
                raise InputError(f"{where}: primitive {k} of type {t!r} is not supported "
                                 "(box, sphere, cylinder)")  # fmt: skip
            if len(dims) < need or min(dims[:need]) <= 0:
                raise InputError(f"{where}: primitive {k} ({kind}) needs {need} positive "
                                 f"dimensions, got {dims}")  # fmt: skip
            if kind == "box":
                size = np.asarray(dims[:3]) / 2
            elif kind == "sphere":
                size[0] = dims[0]
            else:  # MoveIt's cylinder: [height, radius]
                size[0], size[1] = dims[1], dims[0] / 2
            out.append(SceneObject(f"{oid}/{k}" if len(prims) > 1 else oid, kind, T, size,
                                   np.zeros((0, 3)), np.zeros((0, 3), np.int64)))  # fmt: skip
        meshes, mposes = obj.get("meshes") or [], obj.get("mesh_poses") or []
        if len(meshes) != len(mposes):
            raise InputError(f"{where}: {len(meshes)} meshes but {len(mposes)} poses")
        for k, (me, po) in enumerate(zip(meshes, mposes, strict=True)):
            v = np.asarray(
                [[p["x"], p["y"], p["z"]] if isinstance(p, dict) else p
                 for p in me.get("vertices") or []], np.float64,
            ).reshape(-1, 3)  # fmt: skip
            f = np.asarray(
                [t["vertex_indices"] if isinstance(t, dict) else t
                 for t in me.get("triangles") or []], np.int64,
            ).reshape(-1, 3)  # fmt: skip
            if len(f) == 0 or f.min() < 0 or f.max() >= len(v):
                raise InputError(f"{where}: mesh {k} has no triangles or bad vertex indices")
            T = T_obj @ _pose(po, f"{where}.mesh_poses[{k}]")
            out.append(SceneObject(f"{oid}/mesh{k}", "mesh", T, np.zeros(3), v, f))
    return out


def _allowed(scene: dict[str, Any], path: Path, objects: set[str]) -> list[tuple[str, str]]:
    acm = scene.get("allowed_collision_matrix") or {}
    names = [str(n) for n in acm.get("entry_names") or []]
    rows = acm.get("entry_values") or []
    out = []
    for i, row in enumerate(rows):
        vals = row.get("enabled", row) if isinstance(row, dict) else row
        for j, allowed in enumerate(vals or []):
            if j > i and allowed:
                a, b = names[i], names[j]
                if a in objects or b in objects:
                    raise InputError(f"{path}: allowed_collision_matrix allows {a!r}–{b!r}; "
                                     "robot–object entries are not supported")  # fmt: skip
                out.append((a, b))
    return out


def _goal(req: dict[str, Any], path: Path) -> tuple[dict[str, float] | None, PoseTarget | None]:
    goals = req.get("goal_constraints") or []
    if not goals:
        raise InputError(f"{path}: goal_constraints is empty")
    g = goals[0]
    for field in ("visibility_constraints",):
        if g.get(field):
            raise InputError(f"{path}: goal_constraints[0].{field} is not supported")
    joints = g.get("joint_constraints") or []
    pos, ori = g.get("position_constraints") or [], g.get("orientation_constraints") or []
    if joints and (pos or ori):
        raise InputError(f"{path}: goal_constraints[0] mixes joint and pose constraints")
    if joints:
        return {str(j["joint_name"]): float(j["position"]) for j in joints}, None
    if len(pos) != 1 or len(ori) != 1 or pos[0].get("link_name") != ori[0].get("link_name"):
        raise InputError(f"{path}: goal_constraints[0] needs joint constraints or one position "
                         "and one orientation constraint on the same link")  # fmt: skip
    where = f"{path}: goal_constraints[0]"
    region = pos[0].get("constraint_region") or {}
    rposes = region.get("primitive_poses") or []
    if not rposes:
        raise InputError(f"{where}.position_constraints[0] has no constraint region pose")
    p = _pose(rposes[0], f"{where}.position_constraints[0].constraint_region")[:3, 3]
    off = pos[0].get("target_point_offset") or {}
    off_v = np.array([off.get("x", 0.0), off.get("y", 0.0), off.get("z", 0.0)], float)
    R = _pose({"orientation": ori[0]["orientation"]}, f"{where}.orientation_constraints[0]")
    T = T_from_Rt(R[:3, :3], p - R[:3, :3] @ off_v)
    for frame in (pos[0], ori[0]):
        fid = str((frame.get("header") or {}).get("frame_id", ""))
        if fid not in WORLD_FRAMES:
            raise InputError(f"{where}: constraint frame_id {fid!r} is not the world frame")
    return None, PoseTarget(str(pos[0]["link_name"]), T)


def load_problem(scene_file: Path, request_file: Path, name: str = "") -> MotionProblem:
    """One problem from a PlanningScene and a MotionPlanRequest YAML file."""
    scene, req = _read(Path(scene_file)), _read(Path(request_file))
    robot_state = scene.get("robot_state") or {}
    for where, st in ((scene_file, robot_state), (request_file, req.get("start_state") or {})):
        if st.get("attached_collision_objects"):
            raise InputError(f"{where}: attached_collision_objects are not supported")
    if req.get("path_constraints") and any(req["path_constraints"].get(k) for k in
                                           ("joint_constraints", "position_constraints",
                                            "orientation_constraints")):  # fmt: skip
        raise InputError(f"{request_file}: path_constraints are not supported")
    objects = _objects(scene, Path(scene_file))
    start = _joint_state(robot_state.get("joint_state"), f"{scene_file}: robot_state")
    start.update(_joint_state((req.get("start_state") or {}).get("joint_state"),
                              f"{request_file}: start_state"))  # fmt: skip
    T_root = _root_pose(req.get("start_state"), f"{request_file}: start_state")
    if T_root is None:
        T_root = _root_pose(robot_state, f"{scene_file}: robot_state")
    goal_joints, goal_pose = _goal(req, Path(request_file))
    ids = {o.name.split("/")[0] for o in objects}
    return MotionProblem(
        name=name or Path(request_file).stem,
        scene=Path(scene_file).parent.name,
        objects=tuple(objects),
        T_world_root=np.eye(4) if T_root is None else T_root,
        start=start,
        goal_joints=goal_joints,
        goal_pose=goal_pose,
        allowed=tuple(_allowed(scene, Path(scene_file), ids)),
        group=str(req.get("group_name", "")),
    )


def load_problem_folder(folder: Path) -> list[MotionProblem]:
    """Every ``sceneNNNN.yaml`` + ``requestNNNN.yaml`` pair of a folder, by number; InputError
    if the folder has none or a request lacks its scene."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: not a folder of problem files")
    out = []
    for req in sorted(folder.glob("request*.yaml")):
        m = re.fullmatch(r"request(\d+)\.yaml", req.name)
        if m is None:
            continue
        scene = folder / f"scene{m.group(1)}.yaml"
        if not scene.exists():
            raise InputError(f"{req}: no matching {scene.name}")
        out.append(load_problem(scene, req, f"{folder.name}/{m.group(1)}"))
    if not out:
        raise InputError(f"{folder}: no requestNNNN.yaml / sceneNNNN.yaml pairs")
    return out


def problem_folders(path: Path) -> list[Path]:
    """``path`` itself if it holds problem files, else its sub-folders that do (sorted)."""
    path = Path(path)
    if any(path.glob("request*.yaml")):
        return [path]
    subs = sorted(p for p in path.iterdir() if p.is_dir() and any(p.glob("request*.yaml")))
    if not subs:
        raise InputError(f"{path}: no problem files (requestNNNN.yaml) in it or its sub-folders")
    return subs
