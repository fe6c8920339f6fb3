"""Typed records of arm planning: goals, constraints, configuration, problem and result."""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from kittingbot.core.records import CheckReport as CheckReport  # re-exported for planning users
from kittingbot.core.records import JointTrajectory
from kittingbot.core.records import TrajectoryChecker as TrajectoryChecker
from kittingbot.planning.collision import CollisionScene
from kittingbot.planning.dynamics import InertialParams, Payload
from kittingbot.planning.robot_model import RobotModel

F64 = NDArray[np.float64]


class PlanStatus(enum.Enum):
    """Outcome of a planning call."""

    SUCCESS = "success"
    INVALID_INPUT = "invalid_input"  # wrong shapes, start outside the limits
    START_IN_COLLISION = "start_in_collision"
    GOAL_IN_COLLISION = "goal_in_collision"
    GOAL_UNREACHABLE = "goal_unreachable"  # no IK solution (outside the reach or the limits)
    NO_VALID_SOLUTION = "no_valid_solution"  # phase 1 ran out of iterations or time
    CHECK_FAILED = "check_failed"  # the timed trajectory failed the dense or independent check


@dataclass(frozen=True)
class JointGoal:
    """A goal configuration (n,) in rad/m."""

    q: F64


@dataclass(frozen=True)
class PoseGoal:
    """A tip pose goal ``T_world_tip`` (4, 4). Candidates: the end of the tool's swing from the
    start followed by IK (its path is the initial trajectory), and the valid IK solutions closest
    to the start from ``n_seeds`` seeds (straight initial trajectories), ``n_candidates`` in all;
    the one whose initial trajectory has the lowest phase-1 cost is kept. ``accept`` (optional)
    is the caller's test of a goal configuration (n,) rad: "" keeps it as a candidate, otherwise
    it says why not (e.g. the straight moves that follow the goal cannot be tracked from it)."""

    T_world_tip: F64
    n_seeds: int = 16
    n_candidates: int = 4
    accept: Callable[[F64], str] | None = None


@dataclass(frozen=True)
class EndEffectorConstraint:
    """A path constraint on the tip, enforced along the whole trajectory.

    Orientation: the angle between ``axis_tip`` (3,) (a unit direction in the tip frame, e.g. a
    held part's up axis) and ``axis_world`` (3,) stays ≤ ``max_angle`` rad. Position (optional):
    the tip origin stays in the world box [``box_lo``, ``box_hi``] (3,) m. ``scale_angle`` (rad)
    and ``scale_distance`` (m) set where the normalized cost reaches 0.5.
    """

    axis_tip: F64 | None = None
    axis_world: F64 | None = None
    max_angle: float = 0.0
    box_lo: F64 | None = None
    box_hi: F64 | None = None
    scale_angle: float = 0.2
    scale_distance: float = 0.05


@dataclass(frozen=True)
class HeldPart:
    """A part in the gripper, as planning and monitoring see it: ``spheres_tip`` (A, 4) its
    collision spheres (x, y, z, r m in the tip frame), ``payload`` its mass, ``constraint`` the
    tool-axis constraint it is carried with (None: free)."""

    spheres_tip: F64
    payload: Payload
    constraint: EndEffectorConstraint | None = None


@dataclass(frozen=True)
class CostWeights:
    """Importance weights λ ∈ [0, 1] of the five SMTO cost components (paper eq. 3)."""

    obstacle: float = 1.0
    joint_limits: float = 1.0
    constraint: float = 1.0
    duration: float = 1.0
    torque: float = 0.1

    def __post_init__(self) -> None:
        for k, v in self.__dict__.items():
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"weight {k} = {v} is outside [0, 1]")


@dataclass(frozen=True)
class SMTOConfig:
    """Optimizer settings.

    ``n_keyframes`` N (start and goal included), ``n_rollouts`` K noisy trajectories per
    iteration, ``samples_per_segment`` spline points checked per transition, ``noise_std`` the
    largest per-joint noise σ in rad (scaled per joint by its range, capped at 1), ``noise_decay``
    applied when an iteration is rejected, ``sensitivity`` h of the exponentiated weighting,
    ``safety_distance`` m (clearance below which q_o > 0), ``limit_buffer`` rad (distance to a
    position limit below which q_l > 0). Phase 1 stops at the first valid trajectory or after
    ``max_iters_phase1``; phase 2 after ``max_iters_phase2`` or ``patience`` iterations without a
    total relative improvement of ``rel_tol``. ``time_budget_s`` bounds the whole optimization (CPU
    time of this process: a busy machine gives the same plans, later).
    After ``restart_after`` phase-1 iterations without such an improvement, or ``max_attempt``
    iterations since the last (re)start, the mean restarts via a random via configuration
    (σ ``restart_std`` rad, scaled like the noise). ``timing_per_segment`` grid steps per
    transition in the time parametrization (also the planner's validity check);
    ``check_step`` rad the joint step of the final dense check; ``validity_margin`` m and
    ``constraint_margin`` (rad or m) the slack the planner asks of interior points.
    ``two_phase=False`` runs a single phase with the full cost (a seam for baselines).
    After ``fallback_after_restarts`` phase-1 restarts (−1: never), once per plan, a path from
    RRTConnect with shortcutting (at most ``fallback_time_s``) becomes phase 2's start if its
    spline is valid; phase 2 then optimizes it like any other.
    """

    n_keyframes: int = 16
    n_rollouts: int = 10
    samples_per_segment: int = 3
    noise_std: float = 0.25
    noise_decay: float = 0.7
    sensitivity: float = 10.0
    safety_distance: float = 0.03
    limit_buffer: float = 0.05
    max_iters_phase1: int = 2000
    max_iters_phase2: int = 30
    patience: int = 5
    restart_after: int = 20
    max_attempt: int = 50
    restart_std: float = 0.6
    rel_tol: float = 0.01
    time_budget_s: float = 3.0
    two_phase: bool = True
    weights: CostWeights = field(default_factory=CostWeights)
    timing_per_segment: int = 10
    check_step: float = 0.01
    validity_margin: float = 0.002
    constraint_margin: float = 0.01
    fallback_after_restarts: int = 2
    fallback_time_s: float = 1.0

    def __post_init__(self) -> None:
        if self.n_keyframes < 4 or self.n_rollouts < 2 or self.samples_per_segment < 1:
            raise ValueError(
                "SMTOConfig needs n_keyframes ≥ 4, n_rollouts ≥ 2 and samples_per_segment ≥ 1"
            )
        if self.time_budget_s <= 0 or self.noise_std <= 0 or self.timing_per_segment < 1:
            raise ValueError(
                "SMTOConfig needs time_budget_s > 0, noise_std > 0 and timing_per_segment ≥ 1"
            )


@dataclass(frozen=True)
class PlanningProblem:
    """An inspectable planning problem (from :func:`kittingbot.planning.smto.build_problem`).

    ``q_start``/``q_goal`` (n,) rad; ``scene`` the packed collision scene at the base pose
    ``scene.T_world_root``; ``constraint`` the tip path constraint (or None: unconstrained);
    ``inertia`` link inertia with the payload merged; ``gravity_root`` (3,) m/s²;
    ``goal_source`` says where ``q_goal`` came from ("joint" or "ik"); ``goal_status`` is
    ``SUCCESS`` unless the goal could not be resolved (then ``goal_reason`` says why and
    :func:`~kittingbot.planning.smto.solve` returns that failure at once). ``initial_guess``
    (N, n) keyframes to start from (None: the straight line), e.g. the tracked swing of a pose
    goal.
    """

    model: RobotModel
    scene: CollisionScene
    q_start: F64
    q_goal: F64
    constraint: EndEffectorConstraint | None
    inertia: InertialParams
    gravity_root: F64
    config: SMTOConfig
    goal_source: str
    goal_status: PlanStatus = PlanStatus.SUCCESS
    goal_reason: str = ""
    initial_guess: F64 | None = None


@dataclass(frozen=True)
class PlanResult:
    """Result of :func:`kittingbot.planning.smto.solve`.

    ``trajectory`` is the timed plan on success (None otherwise); ``keyframes`` (N, n) the final
    mean (or the initial guess on early failures). ``cost_history`` the cost of the accepted mean
    after each iteration and ``phase_history`` its phase (1 or 2); costs are comparable within a
    phase only. ``iterations`` = (phase 1, phase 2). Times in s of wall clock on this process.
    ``min_clearance`` m of the returned keyframes' spline (NaN if not evaluated).
    ``cpu_time_s`` the CPU time of this process during the call (= planning time on one core,
    unaffected by other processes); ``restarts`` the history indices where phase 1 restarted
    from a new initial trajectory (the cost may rise there); ``sampled_seed`` whether phase 1
    stalled and a sampling-based path (RRTConnect, shortcut) was tried as phase 2's start.
    """

    status: PlanStatus
    reason: str
    trajectory: JointTrajectory | None
    keyframes: F64
    cost: float
    cost_history: tuple[float, ...]
    phase_history: tuple[int, ...]
    iterations: tuple[int, int]
    time_total_s: float
    time_phase1_s: float
    min_clearance: float
    q_goal: F64
    cpu_time_s: float = float("nan")
    restarts: tuple[int, ...] = ()
    sampled_seed: bool = False

    @property
    def success(self) -> bool:
        """Whether a valid trajectory was returned."""
        return self.status is PlanStatus.SUCCESS
