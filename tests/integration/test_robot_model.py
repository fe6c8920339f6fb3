"""The KMR iiwa MJCF in MuJoCo: limits, kinematics, cameras, gripper, servos and speed."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import math
import time

import mujoco
import numpy as np
import pytest

from kittingbot.config.robot import CameraSpec, load_robot
from kittingbot.core.transforms import rot_x, rot_z
from kittingbot.sensors.laser import laser_model

pytestmark = pytest.mark.integration

ROBOT = load_robot()
SCANNER = laser_model(ROBOT.lasers.model)
MOUNT = np.array(ROBOT.arm.mount_in_base_m)
IIWA14_BASE_TO_A2, IIWA14_A2_TO_A4, IIWA14_A4_TO_A6, IIWA14_A6_TO_FLANGE = (
    0.360,
    0.420,
    0.400,
    0.126,
)
"""Kinematics of the iiwa 14 R820 in m (its datasheet, REFERENCE.md)."""


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(ROBOT.model_path))


def _set_arm(m: mujoco.MjModel, d: mujoco.MjData, q: np.ndarray) -> None:
    for name, qi in zip(ROBOT.arm.joint_names, q, strict=True):
        d.qpos[m.joint(name).qposadr[0]] = qi
        d.ctrl[m.actuator(name.replace("joint", "act")).id] = qi


def _arm_q(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    return np.array([d.qpos[m.joint(n).qposadr[0]] for n in ROBOT.arm.joint_names])


def test_model_compiles_with_the_contract_options(model: mujoco.MjModel) -> None:
    assert model.opt.timestep == 0.002
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.nq == 14  # 3 base + 7 arm + 2 fingers + 2 PTU
    assert math.isclose(
        float(model.body_subtreemass[model.body("base").id]), ROBOT.base.mass_kg, abs_tol=0.1
    )
    arm_mass = sum(float(model.body_mass[model.body(b).id]) for b in ROBOT.arm.bodies)
    assert 28.0 < arm_mass < 32.0  # datasheet: about 30 kg
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    assert d.ncon == 0  # no self-contacts at rest


def test_arm_ranges_torques_and_actuators_equal_the_datasheet(model: mujoco.MjModel) -> None:
    lim = ROBOT.arm
    for k, (jn, an) in enumerate(zip(ROBOT.arm.joint_names, ROBOT.arm.actuators, strict=True)):
        j, a = model.joint(jn), model.actuator(an)
        np.testing.assert_allclose(j.range, [lim.lower[k], lim.upper[k]], atol=1e-12)
        np.testing.assert_allclose(
            model.jnt_actfrcrange[j.id], [-lim.max_torque[k], lim.max_torque[k]]
        )
        assert bool(model.jnt_actfrclimited[j.id]) and bool(model.jnt_actgravcomp[j.id])
        np.testing.assert_allclose(a.ctrlrange, j.range)
        assert a.trnid[0] == j.id
        assert model.body_gravcomp[j.bodyid[0]] == 1.0
    g = model.actuator(ROBOT.gripper.actuator)
    np.testing.assert_allclose(g.ctrlrange, [0.0, ROBOT.gripper.stroke_m])
    np.testing.assert_allclose(
        g.forcerange, [-ROBOT.gripper.max_force_n, ROBOT.gripper.max_force_n]
    )
    for k, name in enumerate(ROBOT.ptu.joints):
        np.testing.assert_allclose(
            model.joint(name).range, [ROBOT.ptu.lower[k], ROBOT.ptu.upper[k]]
        )


def _flange(m: mujoco.MjModel, q: list[float], base: tuple[float, float, float] = (0, 0, 0)):
    d = mujoco.MjData(m)
    for name, v in zip(ROBOT.base.joints, base, strict=True):
        d.qpos[m.joint(name).qposadr[0]] = v
    _set_arm(m, d, np.radians(q))
    mujoco.mj_kinematics(m, d)
    s = d.site(ROBOT.arm.flange)
    return s.xpos.copy(), s.xmat.reshape(3, 3).copy(), d


L1, L2, L3, L4 = (
    IIWA14_BASE_TO_A2,
    IIWA14_A2_TO_A4,
    IIWA14_A4_TO_A6,
    IIWA14_A6_TO_FLANGE,
)
FK_CASES = [
    # q (deg), hand-computed flange position relative to the mount, flange z axis
    ([0, 0, 0, 0, 0, 0, 0], [0, 0, L1 + L2 + L3 + L4], [0, 0, 1]),
    ([0, 90, 0, 0, 0, 0, 0], [L2 + L3 + L4, 0, L1], [1, 0, 0]),
    ([0, 0, 0, 90, 0, 0, 0], [-(L3 + L4), 0, L1 + L2], [-1, 0, 0]),
    ([0, 0, 0, 0, 0, 90, 0], [L4, 0, L1 + L2 + L3], [1, 0, 0]),
    ([90, 90, 0, 0, 0, 0, 0], [0, L2 + L3 + L4, L1], [0, 1, 0]),
    ([0, 90, 0, 90, 0, 0, 0], [L2, 0, L1 + L3 + L4], [0, 0, 1]),
    ([0, 45, 90, 0, 0, 0, 33], None, None),
]


@pytest.mark.parametrize(("q_deg", "p_mount", "z_axis"), FK_CASES)
def test_flange_forward_kinematics(model: mujoco.MjModel, q_deg, p_mount, z_axis) -> None:
    p, Rm, _ = _flange(model, q_deg)
    if p_mount is None:
        # A3 and A7 roll about the current arm axis: they must not move the flange of a straight arm
        p_mount = [
            math.sin(math.pi / 4) * (L2 + L3 + L4),
            0,
            L1 + math.cos(math.pi / 4) * (L2 + L3 + L4),
        ]
        z_axis = [math.sin(math.pi / 4), 0, math.cos(math.pi / 4)]
    np.testing.assert_allclose(p, MOUNT + np.array(p_mount), atol=1e-6)
    np.testing.assert_allclose(Rm[:, 2], z_axis, atol=1e-6)


def test_flange_follows_the_planar_base_and_tcp_lies_on_the_approach_axis(
    model: mujoco.MjModel,
) -> None:
    q = [10, 30, -20, -60, 15, 40, 5]
    p0, R0, _ = _flange(model, q)
    x, y, yaw = 1.2, -0.7, 2.0
    p1, R1, d = _flange(model, q, (x, y, yaw))
    np.testing.assert_allclose(p1, rot_z(yaw) @ p0 + [x, y, 0.0], atol=1e-9)
    np.testing.assert_allclose(R1, rot_z(yaw) @ R0, atol=1e-9)
    tcp = d.site(ROBOT.arm.tip)
    np.testing.assert_allclose(tcp.xpos, p1 + ROBOT.gripper.tcp_from_flange_m * R1[:, 2], atol=1e-9)
    np.testing.assert_allclose(tcp.xmat.reshape(3, 3), R1, atol=1e-9)


def test_base_sensors_and_kit_layout(model: mujoco.MjModel) -> None:
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    yaws = []
    for name in ROBOT.lasers.sites:
        s = d.site(name)
        assert math.isclose(s.xpos[2], 0.20, abs_tol=1e-9)
        Rm = s.xmat.reshape(3, 3)
        np.testing.assert_allclose(Rm[:, 2], [0, 0, 1], atol=1e-9)
        # outward along the diagonal: the beam-0 direction points away from the footprint centre
        assert float(Rm[:2, 0] @ s.xpos[:2]) > 0.9 * np.linalg.norm(s.xpos[:2])
        yaws.append(math.atan2(Rm[1, 0], Rm[0, 0]))
    # the two 270° fields cover every direction
    half = SCANNER.fov_rad / 2
    test_dirs = np.linspace(-math.pi, math.pi, 721)
    seen = np.zeros_like(test_dirs, dtype=bool)
    for yw in yaws:
        seen |= np.abs((test_dirs - yw + math.pi) % (2 * math.pi) - math.pi) <= half + 1e-9
    assert seen.all()
    assert 1.5 <= d.cam(ROBOT.scene_camera.name).xpos[2] <= 1.7
    a2 = MOUNT + np.array([0, 0, L1])
    for box, slot in zip(ROBOT.kit.boxes, ROBOT.kit.slots, strict=True):
        p = d.site(slot).xpos
        np.testing.assert_allclose(
            d.body(box).xpos - p, [0, 0, ROBOT.kit.floor_below_rim_m], atol=1e-9
        )
        assert (
            abs(p[0]) < ROBOT.base.footprint_m[0] / 2 and abs(p[1]) < ROBOT.base.footprint_m[1] / 2
        )
        # wrist point 0.1 m above a top-down placement is within the 0.82 m reach of A2
        wrist = p + np.array([0, 0, 0.1 + ROBOT.gripper.tcp_from_flange_m + L4])
        assert np.linalg.norm(wrist - a2) < L2 + L3 - 0.05
        assert p[0] < MOUNT[0] - 0.2  # boxes behind the arm: the workspace in front stays clear


def test_lasers_see_past_the_robot_itself(model: mujoco.MjModel) -> None:
    """No beam of either 270° field hits a robot geom of any group (rays start at the site)."""
    d = mujoco.MjData(model)
    _set_arm(model, d, np.radians([0, 40, 0, -80, 0, 60, 0]))
    mujoco.mj_forward(model, d)
    geomid = np.zeros(1, dtype=np.int32)
    angles = SCANNER.angle_min + SCANNER.resolution_rad * np.arange(SCANNER.n_beams)
    for name in ROBOT.lasers.sites:
        s = d.site(name)
        Rm = s.xmat.reshape(3, 3)
        for a in angles:
            vec = Rm @ np.array([math.cos(a), math.sin(a), 0.0])
            dist = mujoco.mj_ray(model, d, s.xpos, vec, None, True, -1, geomid)
            assert dist < 0, (name, math.degrees(a), model.geom(int(geomid[0])).name, dist)


def _render(m: mujoco.MjModel, d: mujoco.MjData, cam: str, h: int, w: int, mode: str = "rgb"):
    r = mujoco.Renderer(m, h, w)
    try:
        if mode == "seg":
            r.enable_segmentation_rendering()
        r.update_scene(d, camera=cam)
        return r.render()
    finally:
        r.close()


@pytest.mark.parametrize("spec", [ROBOT.scene_camera, ROBOT.wrist_camera], ids=lambda s: s.name)
def test_camera_intrinsics_of_the_compiled_model(model: mujoco.MjModel, spec: CameraSpec) -> None:
    c = model.camera(spec.name)
    info = spec.info
    assert tuple(model.cam_resolution[c.id]) == (info.width, info.height)
    assert math.isclose(
        float(c.fovy[0]), math.degrees(2 * math.atan(info.height / 2 / info.fy)), rel_tol=1e-6
    )
    assert model.body(int(c.bodyid[0])).name == spec.body


@pytest.mark.parametrize("spec", [ROBOT.scene_camera, ROBOT.wrist_camera], ids=lambda s: s.name)
def test_cameras_render_and_project_like_their_camera_info(spec: CameraSpec) -> None:
    """Markers at known optical-frame points appear where ``CameraInfo.project`` puts them."""
    info = spec.info
    base = mujoco.MjModel.from_xml_path(str(ROBOT.model_path))
    d0 = mujoco.MjData(base)
    mujoco.mj_forward(base, d0)
    cam_pos = d0.cam(spec.name).xpos.copy()
    R_world_mjcam = d0.cam(spec.name).xmat.reshape(3, 3)
    R_world_opt = R_world_mjcam @ rot_x(math.pi)  # optical frame: x right, y down, z forward
    z = 1.0 if spec.role == "scene" else 0.3
    # right half of both images: the arm (straight up at q = 0) fills the PTSS's left half
    p_opt = np.array([[0.0, 0.0, z], [0.25 * z, 0.15 * z, z], [0.3 * z, -0.2 * z, z]])
    s = mujoco.MjSpec.from_file(str(ROBOT.model_path))
    names = []
    for i, p in enumerate(p_opt):
        names.append(f"marker_{i}")
        s.worldbody.add_geom(
            name=names[-1],
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[0.006 * z, 0, 0],
            pos=cam_pos + R_world_opt @ p,
            rgba=[1, 0, 0, 1],
            contype=0,
            conaffinity=0,
        )
    s.worldbody.add_light(pos=cam_pos + np.array([0, 0, 1.0]), dir=[0, 0, -1])
    m = s.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    rgb = _render(m, d, spec.name, info.height, info.width)
    assert rgb.shape == (info.height, info.width, 3)
    assert rgb.std() > 5.0  # the camera sees a structured scene, not a blank frame
    seg = _render(m, d, spec.name, info.height, info.width, "seg")
    uv_expected = info.project(p_opt)
    for name, uv in zip(names, uv_expected, strict=True):
        v, u = np.nonzero(seg[..., 0] == m.geom(name).id)
        assert u.size > 10, name
        np.testing.assert_allclose([u.mean(), v.mean()], uv, atol=0.5)


def _gripper_scene(width: float) -> tuple[mujoco.MjModel, mujoco.MjData, np.ndarray]:
    """The robot and a 0.25 kg box of ``width`` (along the stroke) centred between the open pads."""
    q = np.radians([0, 50, 0, -70, 0, 60, 0])
    m0 = mujoco.MjModel.from_xml_path(str(ROBOT.model_path))
    d0 = mujoco.MjData(m0)
    _set_arm(m0, d0, q)
    mujoco.mj_kinematics(m0, d0)
    tcp, R_tcp = d0.site(ROBOT.arm.tip).xpos.copy(), d0.site(ROBOT.arm.tip).xmat.reshape(3, 3)
    s = mujoco.MjSpec.from_file(str(ROBOT.model_path))
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, R_tcp.flatten())
    b = s.worldbody.add_body(name="object", pos=tcp, quat=quat)
    b.add_freejoint()
    b.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.015, width / 2, 0.03],
        mass=0.25,
        friction=[0.8, 0.005, 0.0001],
    )
    m = s.compile()
    d = mujoco.MjData(m)
    _set_arm(m, d, q)
    open_each = width / 2 + 0.004
    for j in ROBOT.gripper.finger_joints:
        d.qpos[m.joint(j).qposadr[0]] = open_each
    mujoco.mj_forward(m, d)
    return m, d, q


@pytest.mark.parametrize(("width", "force"), [(0.05, 40.0), (0.03, 80.0), (0.08, 10.0)])
def test_gripper_holds_a_box_with_the_commanded_force(width: float, force: float) -> None:
    m, d, q = _gripper_scene(width)
    act = m.actuator(ROBOT.gripper.actuator)
    m.actuator_forcerange[act.id] = [-force, force]  # how the sim commands a grip force
    w0 = 2 * (width / 2 + 0.004)
    obj = m.body("object").id
    tcp = m.site(ROBOT.arm.tip).id
    rel_at_half = np.zeros(3)
    while d.time < 1.0:
        # close at the gripper's speed, like the sim controller does
        d.ctrl[act.id] = max(0.0, w0 - ROBOT.gripper.max_speed_mps * d.time)
        mujoco.mj_step(m, d)
        if abs(d.time - 0.5) < 1e-9:
            rel_at_half = d.site_xmat[tcp].reshape(3, 3).T @ (d.xpos[obj] - d.site_xpos[tcp])
    width_meas = sum(d.qpos[m.joint(j).qposadr[0]] for j in ROBOT.gripper.finger_joints)
    grip = -float(d.actuator_force[act.id])
    assert width_meas == pytest.approx(width, abs=1e-3)
    assert grip == pytest.approx(force, rel=0.05)
    # held: between the pads (it drops a few mm while the fingers close) and no creep afterwards
    rel = d.site_xmat[tcp].reshape(3, 3).T @ (d.xpos[obj] - d.site_xpos[tcp])
    assert np.abs(rel).max() < 8e-3
    assert np.abs(rel - rel_at_half).max() < 2e-4
    np.testing.assert_allclose(_arm_q(m, d), q, atol=5e-3)


def test_arm_holds_a_pose_still(model: mujoco.MjModel) -> None:
    d = mujoco.MjData(model)
    q = np.radians([20, 45, -30, -80, 40, 70, -10])
    _set_arm(model, d, q)
    while d.time < 2.0:
        mujoco.mj_step(model, d)
    assert np.abs(_arm_q(model, d) - q).max() < 1e-3


def test_cameras_look_along_the_contract_directions(model: mujoco.MjModel) -> None:
    d = mujoco.MjData(model)
    d.qpos[model.joint("ptu_tilt").qposadr[0]] = 0.5
    _set_arm(model, d, np.radians([0, 40, 0, -80, 0, 60, 0]))
    mujoco.mj_forward(model, d)
    view_ptss = -d.cam(ROBOT.scene_camera.name).xmat.reshape(3, 3)[:, 2]
    assert view_ptss[2] == pytest.approx(-math.sin(0.5), abs=1e-9)  # positive tilt looks down
    view_wrist = -d.cam(ROBOT.wrist_camera.name).xmat.reshape(3, 3)[:, 2]
    np.testing.assert_allclose(
        view_wrist, d.site(ROBOT.arm.tip).xmat.reshape(3, 3)[:, 2], atol=1e-9
    )


def test_ptu_servos_reach_their_targets(model: mujoco.MjModel) -> None:
    d = mujoco.MjData(model)
    target = {"ptu_pan": 1.2, "ptu_tilt": 0.6}
    for name, v in target.items():
        d.ctrl[model.actuator(name).id] = v
    while d.time < 1.0:
        mujoco.mj_step(model, d)
    for name, v in target.items():
        assert d.qpos[model.joint(name).qposadr[0]] == pytest.approx(v, abs=1e-3)


def test_arm_servo_step_is_well_damped(model: mujoco.MjModel) -> None:
    d = mujoco.MjData(model)
    q0 = np.radians([0, 40, 0, -80, 0, 60, 0])
    _set_arm(model, d, q0)
    step = 0.05
    for k, an in enumerate(ROBOT.arm.actuators):
        d.ctrl[model.actuator(an).id] = q0[k] + step
    qs = []
    while d.time < 0.5:
        mujoco.mj_step(model, d)
        qs.append(_arm_q(model, d) - q0)
    err = np.array(qs)
    overshoot = err.max(axis=0) - step
    assert (overshoot < 0.15 * step).all(), overshoot
    assert np.abs(err[-1] - step).max() < 0.02 * step  # settled within 0.5 s


def test_base_tracks_an_acceleration_limited_velocity_command(model: mujoco.MjModel) -> None:
    d = mujoco.MjData(model)
    a, v_top = ROBOT.base.max_accel_mps2, 0.5
    vx = model.actuator("base_vx").id
    wz = model.actuator("base_wz").id
    dof_x = model.joint("base_x").dofadr[0]
    dof_yaw = model.joint("base_yaw").dofadr[0]
    lag = []
    while d.time < v_top / a + 0.3:
        cmd = min(v_top, a * d.time)
        d.ctrl[vx] = cmd
        d.ctrl[wz] = min(0.3, ROBOT.base.max_yaw_accel_radps2 * d.time)
        mujoco.mj_step(model, d)
        if 0.2 < d.time < v_top / a:
            lag.append(cmd - d.qvel[dof_x])
    # lag on the ramp ≈ a·τ with τ = 20 ms: tracked within 50 ms
    assert max(lag) < a * 0.05
    assert d.qvel[dof_x] == pytest.approx(v_top, rel=0.01)
    assert d.qvel[dof_yaw] == pytest.approx(0.3, rel=0.01)


def test_robot_alone_runs_faster_than_25x_real_time(model: mujoco.MjModel) -> None:
    """2 s of sim with the arm and base moving; best of 3 runs. Measured 126–131× on an idle
    core; the bound is loose so that a loaded CI machine does not fail it, yet a gross slowdown
    of the model (e.g. contacts among the robot's own geoms) does."""
    q0 = np.radians([0, 40, 0, -80, 0, 60, 0])
    arm_ids = [model.actuator(a).id for a in ROBOT.arm.actuators]
    vx = model.actuator("base_vx").id
    walls = []
    for _ in range(3):
        d = mujoco.MjData(model)
        _set_arm(model, d, q0)
        mujoco.mj_step(model, d)
        t0 = time.perf_counter()
        while d.time < 2.0:
            d.ctrl[arm_ids] = q0 + 0.3 * math.sin(2 * d.time)
            d.ctrl[vx] = 0.3
            mujoco.mj_step(model, d)
        walls.append(time.perf_counter() - t0)
    factor = 2.0 / min(walls)
    print(f"\nrobot alone: 2 s of sim in {min(walls) * 1e3:.1f} ms = {factor:.0f}x real time")
    assert factor > 25.0
