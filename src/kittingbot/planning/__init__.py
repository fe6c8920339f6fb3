"""Arm planning (paper §5): robot model from MJCF/URDF, kinematics, dynamics, collision spheres and
distance field, and SMTO, the two-phase stochastic multicriteria trajectory optimizer.

Typical use::

    model = load_mjcf(path, root="base", tip="tcp", fixed_joints=("base_x", "base_y", "base_yaw"))
    problem = build_problem(model, q_start, PoseGoal(T_world_tcp), rng, T_world_root=T_world_base,
                            field=field, constraint=keep_upright)
    result = solve(problem, rng)          # PlanResult: status, reason, trajectory, costs, timing
"""

from kittingbot.planning.collision import CollisionScene, build_scene, remove_robot_points
from kittingbot.planning.distance_field import DistanceField
from kittingbot.planning.dynamics import Payload, inverse_dynamics
from kittingbot.planning.kinematics import IKResult, fk_tip, jacobian, solve_ik, sphere_centers
from kittingbot.planning.records import (
    CheckReport,
    CostWeights,
    EndEffectorConstraint,
    HeldPart,
    JointGoal,
    PlanningProblem,
    PlanResult,
    PlanStatus,
    PoseGoal,
    SMTOConfig,
    TrajectoryChecker,
)
from kittingbot.planning.robot_model import (
    JointLimits,
    Primitives,
    RobotModel,
    load_mjcf,
    load_urdf,
    spheres_along,
)
from kittingbot.planning.smto import build_problem, check_trajectory, solve, warm_up
from kittingbot.planning.trajectory import time_parametrize

__all__ = [
    "CheckReport",
    "CollisionScene",
    "CostWeights",
    "DistanceField",
    "EndEffectorConstraint",
    "HeldPart",
    "IKResult",
    "JointGoal",
    "JointLimits",
    "Payload",
    "PlanResult",
    "PlanStatus",
    "PlanningProblem",
    "PoseGoal",
    "Primitives",
    "RobotModel",
    "SMTOConfig",
    "TrajectoryChecker",
    "build_problem",
    "build_scene",
    "check_trajectory",
    "fk_tip",
    "inverse_dynamics",
    "jacobian",
    "load_mjcf",
    "load_urdf",
    "remove_robot_points",
    "solve",
    "solve_ik",
    "sphere_centers",
    "spheres_along",
    "time_parametrize",
    "warm_up",
]
