"""The exported URDF against MuJoCo itself: link, site and camera poses at random configurations,
and every geometry's pose and size (a URDF parser of its own here, scipy's fixed-axis rpy)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from kittingbot.cli import main
from kittingbot.config.robot import load_robot
from kittingbot.io.urdf import ROOT_LINK, robot_tree_from_mjcf, write_urdf

pytestmark = pytest.mark.integration

ROBOT = load_robot("kmr_iiwa")
ROBOT_XML, BASE_BODY = ROBOT.model_path, ROBOT.base.body


def _origin(el: ET.Element) -> np.ndarray:
    o = el.find("origin")
    T = np.eye(4)
    if o is not None:
        T[:3, :3] = Rotation.from_euler("xyz", [float(v) for v in o.get("rpy").split()]).as_matrix()
        T[:3, 3] = [float(v) for v in o.get("xyz").split()]
    return T


def _urdf_fk(path: Path, q: dict[str, float]) -> tuple[dict[str, np.ndarray], ET.Element]:
    """Link poses in the root frame, computed from the URDF file alone."""
    root = ET.parse(path).getroot()
    joints = {j.find("child").get("link"): j for j in root.findall("joint")}
    poses: dict[str, np.ndarray] = {}

    def pose(link: str) -> np.ndarray:
        if link not in poses:
            if link not in joints:
                poses[link] = np.eye(4)
            else:
                j = joints[link]
                T = pose(j.find("parent").get("link")) @ _origin(j)
                if j.get("type") != "fixed":
                    mimic = j.find("mimic")
                    v = q[mimic.get("joint") if mimic is not None else j.get("name")]
                    axis = np.array([float(a) for a in j.find("axis").get("xyz").split()])
                    M = np.eye(4)
                    if j.get("type") == "revolute":
                        M[:3, :3] = Rotation.from_rotvec(axis * v).as_matrix()
                    else:
                        M[:3, 3] = axis * v
                    T = T @ M
                poses[link] = T
        return poses[link]

    for lk in root.findall("link"):
        pose(lk.get("name"))
    return poses, root


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> Path:
    tree = robot_tree_from_mjcf(ROBOT_XML, BASE_BODY)
    return write_urdf(tree, tmp_path_factory.mktemp("urdf"))


def _random_q(m: mujoco.MjModel, rng: np.random.Generator) -> dict[str, float]:
    q = {}
    for j in range(m.njnt):
        jt = m.jnt(j)
        if jt.name.startswith("base_") or int(jt.type[0]) not in (2, 3) or m.jnt_bodyid[j] == 0:
            continue
        q[jt.name] = float(rng.uniform(jt.range[0], jt.range[1]))
    q["finger_right"] = q["finger_left"]  # the coupling (MuJoCo's equality, URDF's mimic)
    return q


def test_link_site_and_camera_poses_equal_mujoco_at_random_configurations(exported) -> None:
    m = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(7)
    bid = m.body(BASE_BODY).id
    for _ in range(20):
        q = _random_q(m, rng)
        d.qpos[:] = m.qpos0
        for name, v in q.items():
            d.qpos[m.jnt_qposadr[m.joint(name).id]] = v
        base = {"base_x": rng.uniform(-3, 3), "base_y": rng.uniform(-3, 3)}
        base["base_yaw"] = rng.uniform(-np.pi, np.pi)
        for name, v in base.items():
            d.qpos[m.jnt_qposadr[m.joint(name).id]] = v
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)
        T_world_base = np.eye(4)
        T_world_base[:3, :3] = d.xmat[bid].reshape(3, 3)
        T_world_base[:3, 3] = d.xpos[bid]
        poses, _ = _urdf_fk(exported, q)
        truth = {}
        for b in range(m.nbody):
            if b and (b == bid or m.body_rootid[b] == bid):
                truth[ROOT_LINK if b == bid else m.body(b).name] = (d.xpos[b], d.xmat[b])
        for s in range(m.nsite):
            truth[m.site(s).name] = (d.site_xpos[s], d.site_xmat[s])
        for c in range(m.ncam):
            R = d.cam_xmat[c].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
            truth[f"{m.cam(c).name}_optical_frame"] = (d.cam_xpos[c], R)
        assert set(truth) == set(poses)
        for name, (p, R) in truth.items():
            T = T_world_base @ poses[name]
            np.testing.assert_allclose(T[:3, 3], p, atol=1e-6, err_msg=name)
            np.testing.assert_allclose(T[:3, :3], np.reshape(R, (3, 3)), atol=1e-6, err_msg=name)


def test_every_geometry_is_where_mujoco_has_it_with_its_size(exported) -> None:
    m = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    bid = m.body(BASE_BODY).id
    movable = robot_tree_from_mjcf(ROBOT_XML, BASE_BODY).movable
    poses, root = _urdf_fk(exported, dict.fromkeys(movable, 0.0))
    shapes = {}
    for lk in root.findall("link"):
        for el in (*lk.findall("visual"), *lk.findall("collision")):
            shapes[el.get("name")] = (lk.get("name"), el)
    n_geoms = sum(m.body_rootid[m.geom_bodyid[g]] == bid for g in range(m.ngeom))
    assert len(shapes) == n_geoms
    for g in range(m.ngeom):
        geom = m.geom(g)
        if m.body_rootid[geom.bodyid[0]] != bid:
            continue
        body = int(geom.bodyid[0])
        k = int(np.flatnonzero(np.flatnonzero(m.geom_bodyid == body) == g)[0])
        name = geom.name or f"{m.body(body).name}_geom{k}"
        link, el = shapes[name]
        T = poses[link] @ _origin(el)
        np.testing.assert_allclose(T[:3, 3], d.geom_xpos[g], atol=1e-6, err_msg=name)
        np.testing.assert_allclose(T[:3, :3], d.geom_xmat[g].reshape(3, 3), atol=1e-6)
        shape = el.find("geometry")[0]
        size = geom.size
        if shape.tag == "box":
            np.testing.assert_allclose([float(v) for v in shape.get("size").split()], 2 * size)
        elif shape.tag == "cylinder":
            assert float(shape.get("radius")) == pytest.approx(size[0])
            assert float(shape.get("length")) == pytest.approx(2 * size[1])
        else:  # a capsule as a mesh: its extents and volume
            assert shape.tag == "mesh" and int(geom.type[0]) == int(mujoco.mjtGeom.mjGEOM_CAPSULE)
            mesh = trimesh.load(exported.parent / shape.get("filename"))
            r, h = size[0], size[1]
            np.testing.assert_allclose(mesh.extents, [2 * r, 2 * r, 2 * (h + r)], rtol=1e-3)
            np.testing.assert_allclose(mesh.bounds.mean(axis=0), 0.0, atol=1e-9)  # centred
            volume = np.pi * r**2 * 2 * h + 4 / 3 * np.pi * r**3
            assert mesh.volume == pytest.approx(volume, rel=0.01)
            assert mesh.is_watertight


def test_joint_limits_and_the_finger_coupling(exported) -> None:
    root = ET.parse(exported).getroot()
    joints = {j.get("name"): j for j in root.findall("joint")}
    arm = ROBOT.arm
    for name, lo, hi in zip(arm.joint_names, arm.lower, arm.upper, strict=True):
        lim = joints[name].find("limit")
        assert float(lim.get("lower")) == pytest.approx(lo)
        assert float(lim.get("upper")) == pytest.approx(hi)
        assert float(lim.get("effort")) > 0
    assert joints["finger_right"].find("mimic").get("joint") == "finger_left"
    assert joints["finger_left"].get("type") == "prismatic"


def test_export_urdf_command(tmp_path) -> None:
    assert main(["export-urdf", "--out", str(tmp_path)]) == 0
    path = tmp_path / "kmr_iiwa.urdf"
    root = ET.parse(path).getroot()
    joints = {j.get("name"): j for j in root.findall("joint")}
    for name, v in zip(ROBOT.arm.joint_names, ROBOT.arm.max_speed, strict=True):
        assert float(joints[name].find("limit").get("velocity")) == pytest.approx(v)
    meshes = [m.get("filename") for m in root.iter("mesh")]
    assert meshes and all((tmp_path / f).is_file() for f in meshes)


def test_the_tree_the_recorder_publishes_as_tf_equals_the_urdf(exported) -> None:
    """RobotTree.link_poses (the recorder's /tf) agrees with the URDF file, and the pan and tilt
    recovered from the PTSS pose (the recorder's pan-tilt transforms) are the joint angles."""
    from kittingbot.io.mission_recorder import ptu_angles

    tree = robot_tree_from_mjcf(ROBOT_XML, BASE_BODY)
    m = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    rng = np.random.default_rng(11)
    for _ in range(10):
        q = _random_q(m, rng)
        ours = tree.link_poses(q)
        theirs, _ = _urdf_fk(exported, q)
        for name, T in theirs.items():
            np.testing.assert_allclose(ours[name], T, atol=1e-9, err_msg=name)
        pan, tilt = ptu_angles(tree, ROBOT.ptu.joints, "ptss_rgbd", ours["ptss_rgbd_optical_frame"])
        assert pan == pytest.approx(q["ptu_pan"], abs=1e-9)
        assert tilt == pytest.approx(q["ptu_tilt"], abs=1e-9)
