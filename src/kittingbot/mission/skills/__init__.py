"""The mission's skills: each FSM state carried out with perception, planning, navigation and the
monitored arm executor, on any :class:`~kittingbot.execution.RobotInterface` — sensor data only.

One module per skill (``navigate``, ``locate_container``, ``observe_content``, ``pick``,
``verify_grasp``, ``recognize``, ``place``, ``return_part``, ``deliver``), each a function of the
shared :class:`~kittingbot.mission.skills.context.SkillContext`; the arm's moves are
:class:`~kittingbot.execution.arm_motion.ArmMotion`'s. Per task, one part goes into one kit
compartment. Compute time (planning, perception, navigation) is charged to the robot clock: the
robot waits while it thinks.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from kittingbot.config.schema import Scenario
from kittingbot.core.events import EventSink
from kittingbot.execution.interface import RobotInterface
from kittingbot.mission.fsm import MissionState, State
from kittingbot.mission.plan import PickTask
from kittingbot.mission.runner import Skill, StepResult
from kittingbot.mission.skills import (
    deliver,
    locate_container,
    navigate,
    observe_content,
    pick,
    place,
    recognize,
    return_part,
    verify_grasp,
)
from kittingbot.mission.skills.context import SkillContext, TaskMemory
from kittingbot.mission.skills.layout import layout_points
from kittingbot.mission.skills.params import FINGER_CLEARANCE_M, SkillParams
from kittingbot.perception.variants.infer import VariantRecognizer

F64 = NDArray[np.float64]
SkillFn = Callable[[SkillContext, PickTask | None, MissionState], StepResult]

SKILLS: dict[State, SkillFn] = {
    State.NAVIGATE: navigate.navigate,
    State.LOCATE_CONTAINER: locate_container.locate_container,
    State.OBSERVE_CONTENT: observe_content.observe_content,
    State.PICK: pick.pick,
    State.VERIFY_GRASP: verify_grasp.verify_grasp,
    State.RECOGNIZE: recognize.recognize,
    State.PLACE: place.place,
    State.RETURN_PART: return_part.return_part,
    State.DELIVER: deliver.deliver,
}
"""The skill of every non-terminal state."""


class KittingSkills:
    """The skills of one mission on ``robot`` in ``scenario``'s supermarket, bound to one shared
    :class:`SkillContext` (``ctx``).

    ``robot`` frames are posed by :meth:`pose_estimate` if the robot takes an estimator
    (``SimRobot.base_pose_estimate``); the caller wires that up.
    """

    def __init__(
        self,
        scenario: Scenario,
        robot: RobotInterface,
        rng: np.random.Generator,
        params: SkillParams | None = None,
        recognizer: VariantRecognizer | None = None,
        events: EventSink | None = None,
    ) -> None:
        self.ctx = SkillContext(scenario, robot, rng, params, recognizer, events)

    def pose_estimate(self) -> F64:
        """The base pose estimate (x, y m, yaw rad) in the map (= world) frame."""
        return self.ctx.pose_estimate()

    def T_world_base(self) -> F64:
        """The base pose estimate as a (4, 4) transform."""
        return self.ctx.T_world_base()

    def skills(self) -> dict[State, Skill]:
        """The skill of every non-terminal state, for :func:`~kittingbot.mission.run_mission`."""
        return {state: self._bound(fn) for state, fn in SKILLS.items()}

    def _bound(self, fn: SkillFn) -> Skill:
        def skill(robot: RobotInterface, task: PickTask | None, ms: MissionState) -> StepResult:
            return fn(self.ctx, task, ms)

        skill.__name__ = fn.__name__
        return skill


__all__ = [
    "FINGER_CLEARANCE_M",
    "SKILLS",
    "KittingSkills",
    "SkillContext",
    "SkillParams",
    "TaskMemory",
    "layout_points",
]
