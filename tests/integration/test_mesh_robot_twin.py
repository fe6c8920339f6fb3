"""Mesh arms against MuJoCo and exact meshes: MuJoCo's own URDF conversion (geoms in
``<frame>``s) keeps every geom, fingers on prismatic joints are held where the problem puts
them, and one MotionBenchMaker problem is solved and its path checked on the meshes."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from kittingbot.bench.planning_problems import RobotSetup, planning_problem  # noqa: E402
from kittingbot.core.records import JointTrajectory  # noqa: E402
from kittingbot.planning.kinematics import sphere_centers  # noqa: E402
from kittingbot.planning.moveit import load_problem_folder  # noqa: E402
from kittingbot.planning.robot_model import load_mjcf, load_urdf  # noqa: E402
from kittingbot.planning.smto import solve  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from panda import MBM, PANDA, SRDF, URDF, need_panda  # noqa: E402

pytestmark = pytest.mark.integration
ARM = tuple(f"panda_joint{i}" for i in range(1, 8))


def _urdf_text(prismatic_fingers: bool = False) -> str:
    text = URDF.read_text().replace("package://meshes/", f"{PANDA}/meshes/")
    if prismatic_fingers:  # the usual Panda: fingers slide 0 … 0.04 m, the second mimics
        for k, y in ((1, ""), (2, "-")):
            text = text.replace(
                f'<joint name="panda_finger_joint{k}" type="fixed">',
                f'<joint name="panda_finger_joint{k}" type="prismatic">'
                '<limit effort="20" lower="0.0" upper="0.04" velocity="0.2"/>',
            ).replace(f'<origin rpy="0 0 0" xyz="0 {y}0.065 0.0584"></origin>',
                      '<origin rpy="0 0 0" xyz="0 0 0.0584"></origin>')  # fmt: skip
    return text


def _vertices_world(mm, d) -> dict[str, np.ndarray]:
    """World vertices of every mesh geom of a MuJoCo model, by body name."""
    out: dict[str, list[np.ndarray]] = {}
    for g in range(mm.ngeom):
        if mm.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH:
            continue
        k = mm.geom_dataid[g]
        v = mm.mesh_vert[mm.mesh_vertadr[k] : mm.mesh_vertadr[k] + mm.mesh_vertnum[k]]
        p = v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
        out.setdefault(mm.body(mm.geom_bodyid[g]).name, []).append(p)
    return {k: np.concatenate(v) for k, v in out.items()}


def _covered(p: np.ndarray, c: np.ndarray, r: np.ndarray) -> bool:
    return bool(((np.linalg.norm(p[:, None] - c[None], axis=2) - r).min(axis=1) <= 1e-9).all())


def test_mujoco_converted_urdf_keeps_every_geom(tmp_path):
    need_panda()
    mm = mujoco.MjModel.from_xml_string(_urdf_text())  # fuses fixed links: <frame>s
    mujoco.mj_saveLastXML(str(tmp_path / "panda.xml"), mm)
    assert "<frame" in (tmp_path / "panda.xml").read_text()
    m = load_mjcf(tmp_path / "panda.xml", "world", "panda_link7", margin=0.0)
    d = mujoco.MjData(mm)
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = rng.uniform(m.lower, m.upper)
        d.qpos[[mm.joint(j).qposadr[0] for j in m.joint_names]] = q
        mujoco.mj_kinematics(mm, d)
        c = sphere_centers(m, q)[0]
        verts = _vertices_world(mm, d)
        # hand and fingers are fused into link 7 (they sit in <frame>s): all are covered
        assert len(verts["panda_link7"]) > 3 * mm.mesh_vertnum[mm.geom_dataid[-1]]
        for body, p in verts.items():
            if body == "world":  # link 0: static spheres in the root (world) frame
                T = m.static.T_frame_prim
                assert _covered(p, T[:, :3, 3], m.static.size[:, 0])
            else:
                assert _covered(p, c, m.sphere_radius), body


def test_fingers_on_prismatic_joints_are_held_where_the_problem_says(tmp_path):
    need_panda()
    urdf = tmp_path / "panda.urdf"
    urdf.write_text(_urdf_text(prismatic_fingers=True))
    # MBM's start states ask for 0.065 m: held at the joint's upper limit, 0.04 m
    held = {"panda_finger_joint1": 0.065, "panda_finger_joint2": 0.065}
    m = load_urdf(urdf, "panda_link0", "panda_hand", srdf=SRDF, margin=0.0, joint_values=held)
    unfused = '<robot name="panda"><mujoco><compiler fusestatic="false"/></mujoco>'
    xacro = '<robot name="panda" xmlns:xacro="http://www.ros.org/wiki/xacro">'
    mm = mujoco.MjModel.from_xml_string(urdf.read_text().replace(xacro, unfused))
    d = mujoco.MjData(mm)
    q = np.random.default_rng(1).uniform(m.lower, m.upper)
    d.qpos[[mm.joint(j).qposadr[0] for j in ARM]] = q
    for j in ("panda_finger_joint1", "panda_finger_joint2"):
        d.qpos[mm.joint(j).qposadr[0]] = 0.04
    mujoco.mj_kinematics(mm, d)
    c = sphere_centers(m, q)[0]
    verts = _vertices_world(mm, d)
    for finger in ("panda_leftfinger", "panda_rightfinger"):
        sel = np.array([m.body_names[b] == finger for b in m.sphere_body])
        assert _covered(verts[finger], c[sel], m.sphere_radius[sel])
    # at 0 m they would be elsewhere: the held value matters
    m0 = load_urdf(urdf, "panda_link0", "panda_hand", srdf=SRDF, margin=0.0)
    sel = np.array([m0.body_names[b] == "panda_leftfinger" for b in m0.sphere_body])
    assert not _covered(verts["panda_leftfinger"], sphere_centers(m0, q)[0][sel],
                        m0.sphere_radius[sel])  # fmt: skip


def test_a_panda_problem_is_solved_and_its_path_is_checked_on_the_meshes():
    need_panda()
    setup = RobotSetup(URDF, SRDF, None, None)
    problems = load_problem_folder(MBM / "box_panda")
    mp = problems[0]
    pb = planning_problem(setup, mp, np.random.default_rng(0))
    checker = setup.checker(mp, pb.model)
    # the straight line drives the arm through the box: the mesh check says so
    line = JointTrajectory(ARM, np.array([0.0, 2.0]), np.stack([pb.q_start, pb.q_goal]),
                           np.zeros((2, 7)), np.zeros((2, 7)))  # fmt: skip
    rep = checker.check(line)
    assert not rep.ok and "collides" in rep.reason
    res = solve(pb, np.random.default_rng(0))
    assert res.success, res.reason
    assert checker.check(res.trajectory).ok
