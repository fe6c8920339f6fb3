"""The independent MuJoCo trajectory check: it catches a trajectory through a table, passes a
clear one, agrees with the planner's sphere model (spheres clear ⇒ MuJoCo clear; MuJoCo contact
⇒ spheres in contact) on random configurations, and works on the showcase world."""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from kittingbot.config.robot import load_robot  # noqa: E402
from kittingbot.core.transforms import T_from_Rt  # noqa: E402
from kittingbot.planning import build_problem, fk_tip, time_parametrize  # noqa: E402
from kittingbot.planning.kinematics import fk_links_kernel, spheres_kernel  # noqa: E402
from kittingbot.planning.records import JointGoal  # noqa: E402
from kittingbot.planning.robot_model import PRIM_BOX, Primitives  # noqa: E402
from kittingbot.planning.robots import arm_model  # noqa: E402

ROBOT = load_robot()
from kittingbot.sim.trajectory_check import MujocoTrajectoryChecker, hermite  # noqa: E402

pytestmark = pytest.mark.integration

TABLE_POS = np.array([1.2, 0.0, 0.98])
TABLE_HALF = np.array([0.3, 0.5, 0.02])
Q_ABOVE = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.2, 0.0])  # TCP above the table
Q_BELOW = np.array([0.0, 1.6, 0.0, -0.2, 0.0, 0.3, 0.0])  # TCP under the table top
Q_SIDE = np.array([1.5, 0.3, 0.0, -1.5, 0.0, 1.2, 0.0])  # swung to the side, above everything


@pytest.fixture(scope="module")
def table_world():
    spec = mujoco.MjSpec.from_file(str(ROBOT.model_path))
    spec.worldbody.add_geom(
        name="table", type=mujoco.mjtGeom.mjGEOM_BOX, pos=TABLE_POS, size=TABLE_HALF
    )
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


@pytest.fixture(scope="module")
def arm():
    return arm_model(load_robot())


def _traj(arm, a, b):
    return time_parametrize(np.linspace(a, b, 6), arm.v_max, arm.a_max, arm.joint_names)


def test_catches_a_trajectory_through_the_table(table_world, arm):
    model, data = table_world
    checker = MujocoTrajectoryChecker(model, data, ROBOT.arm.joint_names)
    # the ends: above the table (clear) and below its top (the arm passes through it)
    assert fk_tip(arm, Q_BELOW)[2, 3] < TABLE_POS[2] - TABLE_HALF[2]
    assert checker.check_configurations(Q_ABOVE[None]).first_bad == -1
    traj = _traj(arm, Q_ABOVE, Q_BELOW)
    rep = checker.check(traj)
    assert not rep.ok
    assert "table" in rep.reason and rep.min_clearance < 0
    assert 0.0 < rep.t_first_failure < traj.duration
    # just before the reported time the arm was still clear (the first failure, not a later one)
    q_before = hermite(traj, np.array([rep.t_first_failure - 0.05]))
    assert checker.check_configurations(q_before).first_bad == -1


def test_passes_a_clear_trajectory(table_world, arm):
    model, data = table_world
    checker = MujocoTrajectoryChecker(model, data, ROBOT.arm.joint_names)
    rep = checker.check(_traj(arm, Q_ABOVE, Q_SIDE))
    assert rep.ok, rep.reason
    assert 0.0 < rep.min_clearance <= checker.report_margin
    # the world state is untouched by the check
    assert np.allclose(data.qpos, model.qpos0)


def test_wrong_joints_are_reported(table_world, arm):
    model, data = table_world
    checker = MujocoTrajectoryChecker(model, data, ROBOT.arm.joint_names)
    traj = _traj(arm, Q_ABOVE, Q_SIDE)
    renamed = type(traj)(tuple(reversed(traj.joint_names)), traj.times, traj.positions,
                         traj.velocities, traj.accelerations)  # fmt: skip
    rep = checker.check(renamed)
    assert not rep.ok and "differ" in rep.reason


def test_agrees_with_the_planner_spheres(table_world, arm):
    """On random configurations: if the spheres (which contain the collision geoms, inflated
    by the model's margin) clear the table, the robot's fixed parts and each other, MuJoCo finds
    no contact; every MuJoCo contact is also a sphere contact."""
    model, data = table_world
    checker = MujocoTrajectoryChecker(model, data, ROBOT.arm.joint_names)
    table = Primitives(
        np.array([PRIM_BOX]), T_from_Rt(np.eye(3), TABLE_POS)[None], TABLE_HALF[None], ("table",)
    )
    pb = build_problem(arm, Q_ABOVE, JointGoal(Q_ABOVE), obstacles=table)
    rng = np.random.default_rng(0)
    q = rng.uniform(arm.lower, arm.upper, (300, arm.dof))
    # the scene's centres (its spheres, regrouped, and their bounding spheres) from FK
    Ts = np.empty((q.shape[0], arm.dof + 1, 4, 4))
    fk_links_kernel(q, pb.scene.T_world_root, arm.T_prev_link, arm.joint_type, arm.joint_axis,
                    arm.joint_pos, arm.q_ref, Ts)  # fmt: skip
    C = np.empty((q.shape[0], pb.scene.sphere_link.shape[0], 3))
    spheres_kernel(Ts, pb.scene.sphere_link, pb.scene.sphere_pos, C)
    env, slf, _ = pb.scene.clearances(C)
    sphere_clear = np.minimum(env, slf) >= 0.0
    mj = checker.check_configurations(q)
    mj_clear = mj.clearance >= 0.0
    assert np.all(mj_clear[sphere_clear])  # spheres clear ⇒ MuJoCo clear
    assert np.all(~sphere_clear[~mj_clear])  # MuJoCo contact ⇒ sphere contact
    assert (~mj_clear).sum() >= 20  # the sample has real contacts
    assert sphere_clear.sum() >= 50  # ... and clear configurations
    assert (sphere_clear == mj_clear).mean() >= 0.9  # spheres are conservative, not useless


def test_showcase_world(showcase_world, arm):
    """On the full world (parts, containers, workers): the start pose holds still without
    contact; folding the arm down into the base and kit storage is caught."""
    data = showcase_world.new_data()
    checker = MujocoTrajectoryChecker(showcase_world.model, data, ROBOT.arm.joint_names)
    adr = [
        showcase_world.model.jnt_qposadr[showcase_world.model.joint(j).id]
        for j in ROBOT.arm.joint_names
    ]
    q0 = data.qpos[adr].copy()
    still = time_parametrize(q0[None], arm.v_max, arm.a_max, arm.joint_names)
    assert checker.check(still).ok
    q_down = np.array([np.pi, 1.9, 0.0, 0.0, 0.0, 0.0, 0.0])  # reaching back and down
    rep = checker.check(_traj(arm, q0, q_down))
    assert not rep.ok and rep.min_clearance < 0
