"""Mesh arms: covering spheres of a link mesh, the Panda from URDF + SRDF (pairs), MoveIt
problem files (poses, quaternion order, cylinder dimensions), errors naming the element."""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import trimesh

from kittingbot.core.errors import InputError
from kittingbot.planning.moveit import load_problem, load_problem_folder
from kittingbot.planning.robot_model import MeshSphereParams, fit_mesh_spheres, load_mjcf, load_urdf
from kittingbot.planning.robot_model.mesh_spheres import fit_spheres, load_mesh, protrusion

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from panda import MBM, PANDA, SRDF, URDF, need_panda


def _surface(v: np.ndarray, f: np.ndarray, n: int, seed: int) -> np.ndarray:
    """Surface samples of a mesh: its vertices, edge midpoints and n area-uniform points."""
    mesh = trimesh.Trimesh(v, f, process=False)
    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=seed)
    tri = v[f]
    mids = (tri + np.roll(tri, 1, axis=1)) / 2
    return np.concatenate([v, mids.reshape(-1, 3), pts])


def _uncovered(pts: np.ndarray, spheres: np.ndarray) -> int:
    d = np.linalg.norm(pts[:, None] - spheres[None, :, :3], axis=2) - spheres[None, :, 3]
    return int((d.min(axis=1) > 0).sum())


@pytest.mark.parametrize(
    "mesh",
    [
        trimesh.creation.box((0.2, 0.08, 0.05)),
        trimesh.creation.cylinder(radius=0.04, height=0.25, sections=24),
        trimesh.creation.annulus(r_min=0.03, r_max=0.06, height=0.05, sections=24),
    ],
    ids=["box", "cylinder", "ring"],
)
def test_spheres_hold_every_surface_sample_of_a_mesh(mesh):
    params = MeshSphereParams(max_protrusion=0.02, max_spheres=24)
    s = fit_spheres(np.asarray(mesh.vertices), np.asarray(mesh.faces), params)
    pts = _surface(np.asarray(mesh.vertices), np.asarray(mesh.faces), 20000, seed=1)
    assert _uncovered(pts, s) == 0
    # tight enough to be useful: not one ball around everything
    assert protrusion(s, np.asarray(mesh.vertices), np.asarray(mesh.faces)) < 0.05


def test_panda_link_mesh_is_covered_and_the_fit_is_cached(tmp_path):
    need_panda()
    path = PANDA / "meshes" / "collision" / "link7.obj"
    s = fit_mesh_spheres(path, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("*.npy"))) == 1
    np.testing.assert_array_equal(fit_mesh_spheres(path, cache_dir=tmp_path), s)
    v, f = load_mesh(path)
    assert _uncovered(_surface(v, f, 50000, seed=2), s) == 0
    # a scaled mesh is another fit, and still covered
    s2 = fit_mesh_spheres(path, np.array([1.5, 1.5, 1.5]), cache_dir=tmp_path)
    assert len(list(tmp_path.glob("*.npy"))) == 2
    assert _uncovered(_surface(1.5 * v, f, 20000, seed=3), s2) == 0


@pytest.fixture(scope="session")
def panda():
    need_panda()
    return load_urdf(URDF, "panda_link0", "panda_hand", srdf=SRDF, margin=0.0)


def test_panda_loads_with_every_collision_mesh(panda):
    assert panda.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    bodies = {panda.body_names[b] for b in panda.sphere_body}
    assert bodies == {f"panda_link{i}" for i in range(1, 8)} | {
        "panda_hand", "panda_leftfinger", "panda_rightfinger"
    }  # fmt: skip
    # link 0 (fixed to the root) becomes static spheres, checked only against far links
    assert {panda.body_names[b] for b in panda.static_body} == {"panda_link0"}


def _body_pairs(m):
    """The body pairs (frozensets of names) with at least one sphere pair checked."""
    b = np.array(m.body_names)
    a, c = b[m.sphere_body[m.self_pairs[:, 0]]], b[m.sphere_body[m.self_pairs[:, 1]]]
    return {frozenset(x) for x in zip(a, c, strict=True)}


def test_srdf_pairs_are_not_checked_and_the_others_are(panda):
    import xml.etree.ElementTree as ET

    b = np.array(panda.body_names)
    pa = _body_pairs(panda)
    disabled = {frozenset((e.get("link1"), e.get("link2")))
                for e in ET.parse(SRDF).getroot().iter("disable_collisions")}  # fmt: skip
    assert not pa & disabled
    # pairs the SRDF does not disable, on non-adjacent links, are checked
    for x, y in (("panda_link1", "panda_link5"), ("panda_hand", "panda_link5"),
                 ("panda_leftfinger", "panda_link1")):  # fmt: skip
        assert frozenset((x, y)) in pa
    # the static link 0 is never checked against links 1-4 (SRDF), but against link 5
    for link, checked in (("panda_link2", False), ("panda_link5", True)):
        rows = b[panda.sphere_body] == link
        assert panda.static_mask[rows].any() == checked
    # an excluded pair given as an argument is dropped too
    m = load_urdf(URDF, "panda_link0", "panda_hand", srdf=SRDF, margin=0.0,
                  excluded_pairs=[("panda_hand", "panda_link5")])  # fmt: skip
    assert _body_pairs(m) == pa - {frozenset(("panda_hand", "panda_link5"))}


def test_without_srdf_never_colliding_pairs_are_sampled_out(panda):
    m = load_urdf(URDF, "panda_link0", "panda_hand", margin=0.0, never_samples=2000)
    L = m.dof + 1
    checked = np.zeros((L, L), bool)
    checked[m.sphere_link[m.self_pairs[:, 0]], m.sphere_link[m.self_pairs[:, 1]]] = True
    # adjacent links never; the shoulder's links 1 and 3 never meet; the wrist can hit link 1
    assert not checked[np.abs(np.subtract.outer(range(L), range(L))) == 1].any()
    assert not checked[1, 3]
    assert checked[1, 7]


def test_mjcf_errors_name_the_unsupported_element(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text(
        textwrap.dedent("""
        <mujoco><worldbody><body name="a"><joint name="j"/><geom type="sphere" size="0.1"/>
          <body name="b"><joint name="k"/><replicate count="2"><geom size="0.1"/></replicate>
          <site name="tcp"/></body></body></worldbody></mujoco>""")
    )
    with pytest.raises(InputError, match=r"replicate.*'b'"):
        load_mjcf(bad, "world", "tcp")
    bad.write_text(
        textwrap.dedent("""
        <mujoco><worldbody><body name="a"><joint name="j"/>
          <frame pos="0 0 0.1"><geom type="ellipsoid" size="0.1 0.1 0.2"/></frame>
          <site name="tcp"/></body></worldbody></mujoco>""")
    )
    with pytest.raises(InputError, match="ellipsoid"):
        load_mjcf(bad, "world", "tcp")
    bad.write_text(
        textwrap.dedent("""
        <mujoco><worldbody><body name="a"><joint name="j"/>
          <geom type="mesh" mesh="nope"/></body></worldbody></mujoco>""")
    )
    with pytest.raises(InputError, match="mesh 'nope'"):
        load_mjcf(bad, "world", "a")


def test_mjcf_frames_place_their_geoms(tmp_path):
    xml = tmp_path / "arm.xml"
    xml.write_text(
        textwrap.dedent("""
        <mujoco><compiler angle="radian"/><worldbody><body name="a"><joint name="j" axis="0 0 1"/>
          <geom type="sphere" size="0.05"/>
          <frame pos="0.3 0 0" euler="0 0 1.5707963267948966">
            <frame pos="0.1 0 0"><geom type="sphere" size="0.02"/></frame>
          </frame></body></worldbody></mujoco>""")
    )
    m = load_mjcf(xml, "world", "a", margin=0.0)  # the tip is a body
    c = m.sphere_pos[np.argsort(m.sphere_radius)]
    np.testing.assert_allclose(c[0], [0.3, 0.1, 0.0], atol=1e-12)


def test_moveit_scene_poses_quaternion_order_and_cylinder_dimensions(tmp_path):
    (tmp_path / "scene0001.yaml").write_text(
        textwrap.dedent("""
        world:
          collision_objects:
            - id: can
              header: {frame_id: world}
              primitives: [{type: cylinder, dimensions: [0.4, 0.05]}]
              primitive_poses:
                - position: [0.5, 0, 0.2]
                  orientation: [0, 0, 0.7071067811865476, 0.7071067811865476]
            - id: crate
              pose: {position: [0, 1, 0], orientation: [0, 0, 0, 1]}
              primitives:
                - {type: 1, dimensions: [0.2, 0.4, 0.6]}
                - {type: sphere, dimensions: [0.1]}
              primitive_poses:
                - {position: {x: 0.1, y: 0, z: 0}, orientation: {x: 1, y: 0, z: 0, w: 0}}
                - {position: [0, 0, 1], orientation: [0, 0, 0, 1]}
        allowed_collision_matrix:
          entry_names: [a, b, c]
          entry_values: [[false, true, false], [true, false, false], [false, false, false]]
        """)
    )
    (tmp_path / "request0001.yaml").write_text(
        textwrap.dedent("""
        group_name: arm
        start_state: {joint_state: {name: [j1, j2], position: [0.1, 0.2]}}
        goal_constraints:
          - joint_constraints: [{joint_name: j1, position: 1.0}, {joint_name: j2, position: -1.0}]
        """)
    )
    (p,) = load_problem_folder(tmp_path)
    can, box, ball = p.objects
    assert can.kind == "cylinder" and box.kind == "box" and ball.kind == "sphere"
    np.testing.assert_allclose(can.size[:2], [0.05, 0.2])  # radius, half of the height
    np.testing.assert_allclose(can.T_world_shape[:3, 3], [0.5, 0.0, 0.2])
    # (x, y, z, w) = (0, 0, sin 45°, cos 45°): 90° about z, so local x points along world y
    np.testing.assert_allclose(can.T_world_shape[:3, 0], [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(box.size, [0.1, 0.2, 0.3])
    # object pose times shape pose; (x, y, z, w) = (1, 0, 0, 0) is 180° about x
    np.testing.assert_allclose(box.T_world_shape[:3, 3], [0.1, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(np.diag(box.T_world_shape[:3, :3]), [1, -1, -1], atol=1e-12)
    np.testing.assert_allclose(ball.T_world_shape[:3, 3], [0.0, 1.0, 1.0])
    assert p.start == {"j1": 0.1, "j2": 0.2} and p.goal_joints == {"j1": 1.0, "j2": -1.0}
    assert p.allowed == (("a", "b"),)
    prims = p.primitives()
    assert len(prims) == 3 and prims.names == ("can", "crate/0", "crate/1")


def test_moveit_files_with_unsupported_content_are_errors(tmp_path):
    scene, req = tmp_path / "scene0001.yaml", tmp_path / "request0001.yaml"
    cone = "{id: cone, primitives: [{type: cone, dimensions: [1, 1]}], primitive_poses: [{}]}"
    scene.write_text(f"world: {{collision_objects: [{cone}]}}\n")
    req.write_text("goal_constraints: [{joint_constraints: [{joint_name: j, position: 0}]}]\n")
    with pytest.raises(InputError, match="cone"):
        load_problem(scene, req)
    scene.write_text("world: {}\n")
    req.write_text("goal_constraints: []\n")
    with pytest.raises(InputError, match="goal_constraints is empty"):
        load_problem(scene, req)


def test_mbm_problem_files_load():
    need_panda()
    ps = load_problem_folder(MBM / "box_panda")
    assert len(ps) == 100
    p = ps[0]
    assert {o.name for o in p.objects} >= {"base", "side_back", "Can1"}
    assert p.goal_joints is not None and len(p.goal_joints) == 7
    assert ("panda_link6", "panda_link7") in p.allowed or (
        "panda_link7",
        "panda_link6",
    ) in p.allowed
