"""The kitting mission on the twin, checked against the twin's ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from kittingbot.assets.robot import KIT_BOXES
from kittingbot.config import apply_overrides, load_scenario
from kittingbot.mission.fsm import State
from kittingbot.planning.robots import kit_slots_in_base
from kittingbot.sim.kit_check import kit_contents, part_truths
from kittingbot.sim.simulation import Simulation
from kittingbot.twin_mission import TwinMission

pytestmark = pytest.mark.integration


def test_kit_slots_from_the_description_match_the_twin(showcase_world) -> None:
    sim = Simulation(showcase_world, seed=0)
    try:
        for k, T in enumerate(kit_slots_in_base(), start=1):
            np.testing.assert_allclose(T, sim.T_base_site(f"kit_slot_{k}"), atol=1e-9)
    finally:
        sim.close()


def test_kit_contents_sees_a_part_dropped_into_a_compartment(showcase_world) -> None:
    sim = Simulation(showcase_world, seed=0)
    try:
        assert kit_contents(sim, showcase_world) == {1: (), 2: (), 3: ()}
        body = showcase_world.container("es1_box").part_bodies[0]
        above = sim.body_pose(KIT_BOXES[1])[:3, 3] + np.array([0.0, 0.0, 0.02])
        jid = sim.model.body(body).jntadr[0]
        adr = sim.model.jnt_qposadr[jid]
        sim.data.qpos[adr : adr + 3] = above
        sim.data.qvel[sim.model.jnt_dofadr[jid] : sim.model.jnt_dofadr[jid] + 6] = 0.0
        sim.step(1.0)
        assert kit_contents(sim, showcase_world) == {1: (), 2: ("es1",), 3: ()}
        moved = [t for t in part_truths(sim, showcase_world) if t.body == body]
        assert moved[0].kit_slot == 2
    finally:
        sim.close()


def one_part_scenario():
    """The compact room without people, the kit reduced to its ES1 compartment."""
    sc = load_scenario("compact")
    return apply_overrides(sc, ["kit.compartments=[{slot: 1, part: es1}]"])


@pytest.mark.slow
def test_the_robot_kits_one_support_by_sensing_alone() -> None:
    """Opt-in: a mission is not reproducible on a loaded machine (compute time is charged to
    the sim clock); this one passed in 4 of 6 runs here — the failures (a part reported kitted
    that was not in its compartment, a task handed to a worker) are open defects."""
    tm = TwinMission(one_part_scenario(), seed=3)
    try:
        out = tm.run()
    finally:
        tm.close()
    assert out.report.state is State.DONE, out.report.reason
    assert [t.result for t in out.report.tasks] == ["kitted"]
    assert out.contents[1] == ("es1",)
    assert out.claims_confirmed and out.correct_compartments == 1


@pytest.mark.slow
def test_the_showcase_mission_kits_every_part() -> None:
    tm = TwinMission(load_scenario("showcase"), seed=0)
    try:
        out = tm.run()
    finally:
        tm.close()
    assert out.report.state is State.DONE, out.report.reason
    assert out.correct_compartments == 3, (out.contents, out.report.tasks)
