"""A second robot description, made of data alone: the KMR base with an LBR iiwa 7 R800 arm
(other link lengths, speeds and torques, every name of the arm changed). The planning model
follows its MJCF, and the mission plans and kits with it."""

from __future__ import annotations

import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from kittingbot.apps.twin_mission import TwinMission
from kittingbot.config import apply_overrides, load_robot, load_scenario
from kittingbot.config.robot import RobotDescription
from kittingbot.core.rng import make_rng
from kittingbot.mission.fsm import State
from kittingbot.mission.skills import SkillParams
from kittingbot.planning import fk_tip
from kittingbot.planning.robots import arm_model

pytestmark = pytest.mark.integration

IIWA7_SPEED_DEGPS = (98, 98, 100, 130, 140, 180, 180)
IIWA7_TORQUE_NM = (176, 176, 110, 110, 110, 40, 40)
"""LBR iiwa 7 R800 datasheet: joint speeds and torques; base to A2 0.340 m, A2 to A4 0.400 m
(the iiwa 14: 0.360 and 0.420)."""


def _lbr7(folder: Path) -> Path:
    """Write the KMR base with an iiwa 7 R800 arm (names ``lbr7_…``) into ``folder``; returns
    its ``robot.yaml``."""
    kmr = load_robot()
    xml = kmr.model_path.read_text().replace("iiwa_", "lbr7_")
    xml = xml.replace('<mujoco model="kmr_iiwa">', '<mujoco model="kmr_lbr7">')
    # shorter upper arm and forearm: A2 at 0.1575 + 0.1825, A4 at 0.2045 + 0.1955 above it
    xml = xml.replace(
        '<body name="lbr7_link_2" pos="0 0 0.2025"', '<body name="lbr7_link_2" pos="0 0 0.1825"'
    )
    xml = xml.replace(
        '<body name="lbr7_link_4" pos="0 0 0.2155"', '<body name="lbr7_link_4" pos="0 0 0.1955"'
    )
    for k, torque in enumerate(IIWA7_TORQUE_NM, start=1):
        xml = re.sub(
            rf'(<joint name="lbr7_joint_{k}"[^>]*actuatorfrcrange=")[^"]*"',
            rf'\g<1>-{torque} {torque}"',
            xml,
        )
    (folder / "kmr_lbr7.xml").write_text(xml)
    yaml = (kmr.folder / "robot.yaml").read_text().replace("iiwa_", "lbr7_")
    yaml = yaml.replace("name: kmr_iiwa", "name: kmr_lbr7").replace(
        "model: kmr_iiwa.xml", "model: kmr_lbr7.xml"
    )
    yaml = yaml.replace("model: KUKA LBR iiwa 14 R820", "model: KUKA LBR iiwa 7 R800")
    for k, (speed, torque) in enumerate(zip(IIWA7_SPEED_DEGPS, IIWA7_TORQUE_NM, strict=True), 1):
        yaml = re.sub(
            rf"(name: lbr7_joint_{k}, .*max_speed_degps: )\d+(, max_torque_nm: )\d+",
            rf"\g<1>{speed}\g<2>{torque}",
            yaml,
        )
    path = folder / "robot.yaml"
    path.write_text(yaml)
    return path


@pytest.fixture(scope="module")
def lbr7(tmp_path_factory: pytest.TempPathFactory) -> RobotDescription:
    folder = tmp_path_factory.mktemp("kmr_lbr7")
    return load_robot(_lbr7(folder))


def test_the_second_description_is_another_arm_and_the_planner_follows_its_model(
    lbr7: RobotDescription,
) -> None:
    assert lbr7.arm.joint_names == tuple(f"lbr7_joint_{k}" for k in range(1, 8))
    np.testing.assert_allclose(lbr7.arm.max_speed, np.radians(IIWA7_SPEED_DEGPS))
    model = arm_model(lbr7)
    assert model.joint_names == lbr7.arm.joint_names
    m = mujoco.MjModel.from_xml_path(str(lbr7.model_path))
    d = mujoco.MjData(m)
    rng = make_rng(0)
    for _ in range(20):
        q = rng.uniform(lbr7.arm.lower, lbr7.arm.upper)
        for name, v in zip(lbr7.arm.joint_names, q, strict=True):
            d.qpos[m.joint(name).qposadr[0]] = v
        mujoco.mj_kinematics(m, d)
        site = d.site(lbr7.arm.tip)
        T = fk_tip(model, q, np.eye(4))
        np.testing.assert_allclose(T[:3, 3], site.xpos, atol=1e-9)
        np.testing.assert_allclose(T[:3, :3], site.xmat.reshape(3, 3), atol=1e-9)
    at_zero = fk_tip(model, np.zeros(7), np.eye(4))[2, 3]
    assert at_zero == pytest.approx(0.70 + 0.340 + 0.400 + 0.400 + 0.126 + 0.154, abs=1e-9)


def test_the_mission_plans_and_kits_a_support_with_the_second_arm(lbr7: RobotDescription) -> None:
    """The one-support mission of the compact cell with the iiwa 7 arm named in the scenario:
    nothing of the code names the arm, and the support is kitted."""
    sc = apply_overrides(
        load_scenario("compact"),
        [f"robot.name={lbr7.folder}", "kit.compartments=[{slot: 1, part: es1}]"],
    )
    assert sc.robot.description is lbr7
    tm = TwinMission(sc, seed=3, params=SkillParams().replayable())
    try:
        assert tm.sim.robot is lbr7
        out = tm.run()
    finally:
        tm.close()
    assert out.report.state is State.DONE, out.report.reason
    assert out.contents[1] == ("es1",) and out.claims_confirmed
