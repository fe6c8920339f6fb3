"""The kitting mission on the twin, checked against the twin's ground truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kittingbot.apps.twin_mission import MissionOutcome, TwinMission
from kittingbot.bench.recording_suite import CallCounter, check_bag
from kittingbot.config import apply_overrides, load_scenario
from kittingbot.config.robot import load_robot
from kittingbot.core.rng import make_rng
from kittingbot.core.transforms import se2_to_T
from kittingbot.execution.arm_executor import depth_points
from kittingbot.execution.sim_robot import SimRobot
from kittingbot.mission.fsm import State
from kittingbot.mission.runner import Skill
from kittingbot.mission.skills import FINGER_CLEARANCE_M, SkillParams
from kittingbot.perception.kit_compartment import look_into_compartment
from kittingbot.planning.kinematics import solve_ik
from kittingbot.planning.robots import arm_model, kit_slots_in_base
from kittingbot.sim.kit_check import kit_contents, part_truths
from kittingbot.sim.simulation import Simulation

ROBOT = load_robot()

pytestmark = pytest.mark.integration


def test_kit_slots_from_the_description_match_the_twin(showcase_world) -> None:
    sim = Simulation(showcase_world, seed=0)
    try:
        for k, T in enumerate(kit_slots_in_base(load_robot()), start=1):
            np.testing.assert_allclose(T, sim.T_base_site(f"kit_slot_{k}"), atol=1e-9)
    finally:
        sim.close()


def test_kit_contents_sees_a_part_dropped_into_a_compartment(showcase_world) -> None:
    sim = Simulation(showcase_world, seed=0)
    try:
        assert kit_contents(sim, showcase_world) == {1: (), 2: (), 3: ()}
        body = showcase_world.container("es1_box").part_bodies[0]
        _drop_into_compartment(sim, body, ROBOT.kit.boxes[1])
        assert kit_contents(sim, showcase_world) == {1: (), 2: ("es1",), 3: ()}
        moved = [t for t in part_truths(sim, showcase_world) if t.body == body]
        assert moved[0].kit_slot == 2
    finally:
        sim.close()


def _drop_into_compartment(sim: Simulation, body: str, kit_box: str) -> None:
    jid = sim.model.body(body).jntadr[0]
    adr = sim.model.jnt_qposadr[jid]
    sim.data.qpos[adr : adr + 3] = sim.body_pose(kit_box)[:3, 3] + np.array([0.0, 0.0, 0.02])
    sim.data.qvel[sim.model.jnt_dofadr[jid] : sim.model.jnt_dofadr[jid] + 6] = 0.0
    sim.step(1.0)


def test_the_wrist_camera_tells_a_kitted_part_from_an_empty_compartment(showcase_world) -> None:
    """The post-place check on the twin's wrist frames: TCP where the place skill retreats to,
    compartment 2 empty, then with a support dropped in (the ground truth agrees)."""
    sim = Simulation(showcase_world, seed=0)
    try:
        robot = SimRobot(sim)
        model = arm_model(load_robot())
        T_wb = se2_to_T(*robot.base_pose_estimate())
        T_world_slot = T_wb @ kit_slots_in_base(load_robot())[1]
        T_tcp = T_world_slot.copy()
        T_tcp[:3, :3] = T_world_slot[:3, :3] @ np.diag([1.0, -1.0, -1.0])  # tool down
        T_tcp[2, 3] += 0.08 + 0.02 + 0.12  # hang + clearance + retreat
        ik = solve_ik(model, T_tcp, make_rng(0), T_world_root=T_wb)
        assert ik.success
        sim.teleport_joints(ROBOT.arm.joint_names, ik.q)
        sim.step(0.3)

        def look():
            pts = depth_points(robot, ROBOT.wrist_camera.name)
            ceiling = T_tcp[2, 3] - T_world_slot[2, 3] - FINGER_CLEARANCE_M
            return look_into_compartment(
                pts, T_world_slot, ROBOT.kit.inner_m, ROBOT.kit.floor_below_rim_m, ceiling
            )

        empty = look()
        assert empty.in_view and not empty.occupied
        body = showcase_world.container("es1_box").part_bodies[0]
        _drop_into_compartment(sim, body, ROBOT.kit.boxes[1])
        assert kit_contents(sim, showcase_world)[2] == ("es1",)
        full = look()
        assert full.occupied and full.content > 10 * empty.content + 400  # seen: 1589 vs 0
    finally:
        sim.close()


def one_part_scenario():
    """The compact room without people, the kit reduced to its ES1 compartment."""
    sc = load_scenario("compact")
    return apply_overrides(sc, ["kit.compartments=[{slot: 1, part: es1}]"])


@pytest.mark.timeout(900)  # two missions of about 100 s each, slower on a loaded machine
def test_the_robot_kits_one_support_by_sensing_alone_and_the_replayable_run_replays(
    tmp_path,
) -> None:
    """A replayable mission (no compute charged, planners on iteration budgets) kits the support,
    and run again from its seed — recorded as a ROS 2 bag this time — takes the same steps at the
    same robot times to the same kit; the bag holds every reading and command of that run."""

    def run(record: Path | None = None) -> tuple[list[str], MissionOutcome, CallCounter]:
        steps: list[str] = []

        def wrap(state: State, skill: Skill) -> Skill:
            def logged(robot, task, ms):  # type: ignore[no-untyped-def]
                r = skill(robot, task, ms)
                steps.append(f"{robot.now():.6f} {state.value} {r.outcome.value} {r.reason}")
                return r

            return logged

        tm = TwinMission(one_part_scenario(), 3, SkillParams().replayable(), record)
        counter = CallCounter(tm.robot)
        try:
            return steps, tm.run(wrap), counter
        finally:
            tm.close()

    steps, out, _ = run()
    assert out.report.state is State.DONE, out.report.reason
    assert [t.result for t in out.report.tasks] == ["kitted"]
    assert out.contents[1] == ("es1",)
    assert out.claims_confirmed and out.correct_compartments == 1
    again, out2, counter = run(tmp_path / "bag")
    assert again == steps
    assert out2.report.duration_s == out.report.duration_s and out2.contents == out.contents
    check = check_bag(tmp_path / "bag", counter, len(steps))
    assert check.problems == ()
    assert counter.calls["rgbd:ptss_rgbd"] > 0 and counter.calls["rgbd:wrist_rgbd"] > 0
    assert check.types["/ptss/color/image_raw/compressed"] == "sensor_msgs/msg/CompressedImage"
    assert check.types["/map"] == "nav_msgs/msg/OccupancyGrid"
    assert check.types["/tf"] == "tf2_msgs/msg/TFMessage"
    layout = json.loads((Path(__file__).parents[2] / "docs" / "foxglove_layout.json").read_text())
    topics = _layout_topics(layout)
    assert topics and topics <= set(check.types), topics - set(check.types)


def _layout_topics(node: object) -> set[str]:
    """The topics a Foxglove layout refers to (strings and keys like ``/a/b`` or a message path
    ``/a/b.field``)."""
    if isinstance(node, dict):
        return set().union(*(_layout_topics(k) | _layout_topics(v) for k, v in node.items()))
    if isinstance(node, list):
        return set().union(*(_layout_topics(v) for v in node))
    if isinstance(node, str) and node.startswith("/") and " " not in node:
        return {node.split(".")[0]}
    return set()


@pytest.mark.slow
def test_the_showcase_mission_kits_every_part() -> None:
    tm = TwinMission(load_scenario("showcase"), seed=0)
    try:
        out = tm.run()
    finally:
        tm.close()
    assert out.report.state is State.DONE, out.report.reason
    assert out.correct_compartments == 3, (out.contents, out.report.tasks)
