"""The robot description agrees with the datasheet and with its MJCF model's text (no MuJoCo
import); bad descriptions are refused in one line naming file, line and field."""

from __future__ import annotations

import math
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from kittingbot.config.robot import builtin_robots, load_robot
from kittingbot.core.errors import InputError
from kittingbot.core.records import CameraInfo
from kittingbot.sensors.laser import beam_angles, laser_model

ROBOT = load_robot()


@pytest.fixture(scope="module")
def mjcf() -> ET.Element:
    return ET.parse(ROBOT.model_path).getroot()


def _named(root: ET.Element, tag: str) -> dict[str, ET.Element]:
    return {e.get("name", ""): e for e in root.iter(tag) if e.get("name")}


def test_the_builtin_robot_is_the_kmr_iiwa() -> None:
    assert builtin_robots() == ["kmr_iiwa"]
    assert ROBOT.name == "kmr_iiwa" and ROBOT.model_path.name == "kmr_iiwa.xml"
    assert load_robot("kmr_iiwa") is ROBOT  # loaded once


def test_arm_limits_are_the_datasheet_in_si() -> None:
    arm = ROBOT.arm
    assert arm.joint_names == tuple(f"iiwa_joint_{i}" for i in range(1, 8))
    deg = [170, 120, 170, 120, 170, 120, 175]
    speed = [85, 85, 100, 75, 130, 135, 135]
    torque = [320, 320, 176, 176, 110, 40, 40]
    np.testing.assert_allclose(arm.upper, np.radians(deg), rtol=0, atol=1e-12)
    np.testing.assert_allclose(arm.lower, -np.radians(deg), rtol=0, atol=1e-12)
    np.testing.assert_allclose(arm.max_speed, np.radians(speed), rtol=0, atol=1e-12)
    np.testing.assert_allclose(arm.max_accel, np.radians(speed) / 0.5)
    np.testing.assert_allclose(arm.max_torque, torque)
    assert math.isclose(arm.max_speed[3], 1.3089969389957472)  # 75 deg/s


def test_named_poses_lie_within_the_ranges() -> None:
    for name in ROBOT.arm.poses_deg:
        q = ROBOT.arm.pose(name)
        assert np.all((ROBOT.arm.lower <= q) & (q <= ROBOT.arm.upper)), name
    np.testing.assert_allclose(ROBOT.arm.pose("tuck"), np.radians([165, 0, 0, -90, 0, 90, 0]))
    with pytest.raises(InputError, match="no pose named 'wave'"):
        ROBOT.arm.pose("wave")


def test_mjcf_has_every_name_the_description_gives(mjcf: ET.Element) -> None:
    bodies, joints = _named(mjcf, "body"), _named(mjcf, "joint")
    sites, cams = _named(mjcf, "site"), _named(mjcf, "camera")
    actuators = mjcf.find("actuator")
    assert actuators is not None
    acts = {e.get("name") for e in actuators}
    r = ROBOT
    for b in (r.base.body, r.arm.root, r.gripper.body, *r.arm.bodies, *r.kit.boxes):
        assert b in bodies, b
    for j in (*r.base.joints, *r.arm.joint_names, *r.gripper.finger_joints, *r.ptu.joints):
        assert j in joints, j
    for a in (*r.base.actuators, *r.arm.actuators, r.gripper.actuator, *r.ptu.joints):
        assert a in acts, a
    for s in (r.arm.flange, r.arm.tip, *r.lasers.sites, *r.kit.slots):
        assert s in sites, s
    assert set(cams) == {c.name for c in r.cameras}
    for c in r.cameras:
        parents = {b.get("name") for b in mjcf.iter("body") if c.name in _named(b, "camera")}
        assert c.body in parents


def test_mjcf_arm_ranges_and_torques_match_the_description(mjcf: ET.Element) -> None:
    joints = _named(mjcf, "joint")
    arm = ROBOT.arm
    for k, name in enumerate(arm.joint_names):
        lo, hi = (float(v) for v in joints[name].get("range", "").split())
        flo, fhi = (float(v) for v in joints[name].get("actuatorfrcrange", "").split())
        assert math.isclose(lo, arm.lower[k], abs_tol=1e-12)
        assert math.isclose(hi, arm.upper[k], abs_tol=1e-12)
        assert (flo, fhi) == (-arm.max_torque[k], arm.max_torque[k])
        assert joints[name].get("actuatorgravcomp") == "true"


@pytest.mark.parametrize("role", ["scene", "wrist"])
def test_mjcf_camera_attributes_encode_the_intrinsics(mjcf: ET.Element, role: str) -> None:
    from kittingbot.sim.cameras import principal_pixel

    spec = ROBOT.camera(role)  # type: ignore[arg-type]
    cam = _named(mjcf, "camera")[spec.name]
    info = spec.info
    assert tuple(int(v) for v in cam.get("resolution", "").split()) == (info.width, info.height)
    fx, fy = (float(v) for v in cam.get("focalpixel", "").split())
    assert math.isclose(fx, info.fx, rel_tol=1e-9) and math.isclose(fy, info.fy, rel_tol=1e-9)
    ppx, ppy = (float(v) for v in cam.get("principalpixel", "").split())
    ex, ey = principal_pixel(info)
    assert math.isclose(ppx, ex, abs_tol=1e-6) and math.isclose(ppy, ey, abs_tol=1e-6)


def test_principal_pixel_is_zero_for_a_centred_camera() -> None:
    from kittingbot.sim.cameras import principal_pixel

    assert principal_pixel(CameraInfo(640, 480, 500.0, 500.0, 319.5, 239.5)) == (0.0, 0.0)
    assert principal_pixel(CameraInfo(640, 480, 500.0, 500.0, 300.0, 250.0)) == (19.5, -10.5)


def test_two_lasers_cover_the_full_circle() -> None:
    scanner = laser_model(ROBOT.lasers.model)
    assert scanner.n_beams == 541 and len(ROBOT.lasers.sites) == 2
    assert 2 * scanner.fov_rad >= 2 * math.pi
    assert math.isclose(beam_angles(scanner)[0], -3 * math.pi / 4)
    assert scanner.range_min_m < scanner.range_max_m


def test_gripper_base_and_kit_figures_are_consistent() -> None:
    g, base, kit = ROBOT.gripper, ROBOT.base, ROBOT.kit
    assert (g.stroke_m, g.min_force_n, g.max_force_n) == (0.110, 5.0, 80.0)
    assert 0 < base.max_speed_mps < 1.0 and base.footprint_m == (1.08, 0.63)
    assert kit.inner_m[0] < kit.outer_m[0] and kit.inner_m[1] < kit.outer_m[1]
    assert kit.outer_m[2] - kit.floor_below_rim_m > 0
    assert len(kit.boxes) == len(kit.slots) == 3


def _copy(tmp_path: Path) -> Path:
    folder = tmp_path / "my_robot"
    shutil.copytree(ROBOT.folder, folder)
    return folder / "robot.yaml"


def test_a_copied_description_loads_from_its_path(tmp_path: Path) -> None:
    path = _copy(tmp_path)
    robot = load_robot(path)
    assert robot.folder == path.parent.resolve() and robot.model_path.is_file()
    assert load_robot(path.parent) is robot


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("  tip: tcp ", "  tip: [tcp] ", "arm.tip"),
        (
            "range_deg: [-120, 120], max_speed_degps: 75",
            "range_deg: [120, -120], max_speed_degps: 75",
            "arm.joints[3].range_deg",
        ),
        (
            "    tuck: [165, 0, 0, -90, 0, 90, 0]",
            "    tuck: [185, 0, 0, -90, 0, 90, 0]",
            "arm.poses_deg.tuck[0]",
        ),
        ("    role: wrist", "    role: scene", "cameras"),
        ("model: kmr_iiwa.xml", "model: missing.xml", "model"),
        ("  floor_below_rim_m: 0.135", "  floor_below_rim_m: 0.135\n  colour: red", "kit.colour"),
    ],
)
def test_a_bad_description_is_refused_naming_its_field(
    tmp_path: Path, old: str, new: str, field: str
) -> None:
    path = _copy(tmp_path)
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(InputError) as e:
        load_robot(path)
    message = str(e.value)
    assert message.startswith(str(path.resolve())) and "\n" not in message
    assert f"field '{field}'" in message
