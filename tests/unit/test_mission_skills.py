"""Pieces of the mission's skills that need no simulator: the known layout, the kit slots."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from kittingbot.config import load_scenario
from kittingbot.config.robot import load_robot
from kittingbot.core.errors import InputError
from kittingbot.mission.skills import layout_points
from kittingbot.mission.skills.pick import hang, pick, straight_moves
from kittingbot.mission.skills.place import place, place_pose
from kittingbot.mission.skills.recognize import recognize
from kittingbot.navigation import build_scenario_map
from kittingbot.planning.robot_model import site_pose
from kittingbot.planning.robots import kit_slots_in_base


def test_layout_points_lie_on_walls_tables_and_legs() -> None:
    sc = load_scenario("showcase")
    smap = build_scenario_map(sc)
    p = layout_points(sc, smap, step=0.05)
    sx, sy = sc.room.size_m
    on_wall = (np.abs(np.abs(p[:, 0]) - sx / 2) < 1e-6) | (np.abs(np.abs(p[:, 1]) - sy / 2) < 1e-6)
    assert p[on_wall, 2].max() == pytest.approx(sc.room.wall_height_m)
    rest = p[~on_wall]
    # every other point is on a table top (at its height, inside its rectangle) or a leg column
    for t in sc.tables:
        c = np.asarray(t.centre_m)
        top = rest[np.abs(rest[:, 2] - t.size_m[2]) < 1e-9]
        near = top[np.linalg.norm(top[:, :2] - c, axis=1) < 1.0]
        assert near.shape[0] > 100
        assert np.all(np.linalg.norm(near[:, :2] - c, axis=1) <= np.hypot(*t.size_m[:2]) / 2 + 0.05)
    legs = smap.leg_circles
    below = rest[rest[:, 2] < min(t.size_m[2] for t in sc.tables) - 1e-6]
    d = np.min(np.linalg.norm(below[:, None, :2] - legs[None, :, :2], axis=2) - legs[None, :, 2], 1)
    assert np.all(np.abs(d) < 1e-6)
    # nothing in the middle of the room (containers, parts and people are sensed, not known)
    assert not np.any(np.linalg.norm(p[:, :2], axis=1) < 2.0)


def test_kit_slots_lie_in_the_kit_boxes_behind_the_arm() -> None:
    T = kit_slots_in_base(load_robot())
    assert T.shape == (3, 4, 4)
    np.testing.assert_allclose(T[:, :3, :3], np.broadcast_to(np.eye(3), (3, 3, 3)))
    assert np.all(T[:, 0, 3] < 0.0)  # behind the arm's mount at x = +0.28 m
    np.testing.assert_allclose(np.diff(T[:, 1, 3]), -0.205, atol=1e-9)


def test_site_pose_errors_name_the_file_and_the_problem(tmp_path) -> None:
    xml = tmp_path / "r.xml"
    xml.write_text(
        "<mujoco><worldbody><body name='b'><body name='c' pos='1 0 0'><joint name='j'/>"
        "<site name='s' pos='0 1 0'/></body><site name='t' pos='0 0 2'/></body></worldbody>"
        "</mujoco>"
    )
    np.testing.assert_allclose(site_pose(xml, "b", "t")[:3, 3], [0.0, 0.0, 2.0])
    with pytest.raises(InputError, match="moves with joints"):
        site_pose(xml, "b", "s")
    with pytest.raises(InputError, match="no site named 'u'"):
        site_pose(xml, "b", "u")
    with pytest.raises(InputError, match="no body named 'x'"):
        site_pose(xml, "x", "s")


def test_straight_moves_stay_in_the_joint_limits_when_an_encoder_reads_beyond() -> None:
    """Regression: a joint resting at its limit read just beyond it (encoder noise) made the
    straight-line move command a trajectory outside the limits, which the twin refuses."""
    from kittingbot.core.rng import make_rng
    from kittingbot.execution.fake_robot import FakeRobot
    from kittingbot.mission.skills import KittingSkills
    from kittingbot.planning import fk_tip

    sc = load_scenario("compact")
    robot = FakeRobot(q_arm=np.radians([10.0, 40.0, 0.0, -80.0, 0.0, 60.0, 0.0]))
    skills = KittingSkills(sc, robot, make_rng(0)).ctx
    m = skills.model
    q = robot.arm_state().position.copy()
    q[6] = m.upper[6] + 2e-4
    robot.hold_arm(q)
    T_goal = fk_tip(m, m.clip(q), skills.T_world_base())
    T_goal[2, 3] -= 0.05
    assert skills.motion.move_linear(T_goal) == ""
    traj = robot._traj
    assert traj is not None and m.within_limits(traj.positions)
    np.testing.assert_allclose(
        fk_tip(m, traj.positions[-1], skills.T_world_base()), T_goal, atol=1e-3
    )


def test_a_straight_move_along_a_joint_limit_is_not_refused() -> None:
    """Regression (mission seed 2): the IK points of a straight move lay within the limits, but
    the spline through them overshot a joint resting at its limit (by up to 3 mrad in 66 of
    263 random moves) and the controller refused the trajectory."""
    from kittingbot.core.rng import make_rng
    from kittingbot.execution.fake_robot import FakeRobot
    from kittingbot.mission.skills import KittingSkills
    from kittingbot.planning import fk_tip

    sc = load_scenario("compact")
    q0 = np.array([1.5333, -0.9826, 2.0107, -1.6642, -0.8753, -1.3184, 3.0517])  # a7 near limit
    robot = FakeRobot(q_arm=q0)
    skills = KittingSkills(sc, robot, make_rng(0)).ctx
    T_goal = fk_tip(skills.model, q0, skills.T_world_base())
    T_goal[:3, 3] += [-0.0262, -0.0702, 0.1044]
    assert skills.motion.move_linear(T_goal) == ""
    traj = robot._traj
    assert traj is not None and skills.model.within_limits(traj.positions)
    T_end = fk_tip(skills.model, traj.positions[-1], skills.T_world_base())
    np.testing.assert_allclose(T_end[:3, 3], T_goal[:3, 3], atol=2e-3)  # the IK's tolerances
    np.testing.assert_allclose(T_end[:3, :3], T_goal[:3, :3], atol=2e-2)


def test_a_held_motion_that_starts_tilted_first_turns_the_part_upright() -> None:
    """Regression: after a replan that did not keep the upright constraint, every held motion
    failed at once (start outside the path constraint) and the part was never placed."""
    from kittingbot.core.rng import make_rng
    from kittingbot.execution.arm_motion import HeldModel
    from kittingbot.execution.fake_robot import FakeRobot
    from kittingbot.mission.skills import KittingSkills
    from kittingbot.planning import PoseGoal, fk_tip

    robot = FakeRobot(q_arm=np.radians([10.0, 40.0, 0.0, -80.0, 0.0, 20.0, 0.0]))
    skills = KittingSkills(load_scenario("compact"), robot, make_rng(0)).ctx
    motion = skills.motion
    assert motion.tilt() > skills.p.motion.upright_max_angle
    T_up = motion.upright_here()
    T_now = fk_tip(skills.model, robot.arm_state().position, skills.T_world_base())
    np.testing.assert_allclose(T_up[:3, 3], T_now[:3, 3])
    np.testing.assert_allclose(T_up[:3, 2], [0.0, 0.0, -1.0])
    np.testing.assert_allclose(T_up[:3, :3] @ T_up[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(T_up[:3, :3]) > 0
    calls: list[bool] = []
    held_move = motion.move

    def record(goal: PoseGoal, held: HeldModel | None = None) -> str:
        calls.append(held is not None)
        return "blocked" if held is None else held_move(goal, held)

    motion.move = record  # type: ignore[method-assign]
    assert motion.move(PoseGoal(T_up), held=skills.held_model()) == (
        "turning the part upright: blocked"
    )
    assert calls == [True, False]


@pytest.mark.parametrize(
    ("held_width", "part_in_view", "outcome", "reason"),
    [
        (0.03, True, "ok", ""),
        (None, True, "ok", "slipped out before the release, but in the compartment"),
        (None, False, "part_lost", "released, but the compartment looks empty"),
        (0.03, False, "part_lost", "released, but the compartment looks empty"),
    ],
)
def test_a_part_counts_as_kitted_only_when_the_wrist_camera_sees_it_in_the_compartment(
    monkeypatch, held_width, part_in_view, outcome, reason
) -> None:
    """Regression: seed 2 reported a part kitted whose compartment was empty; seed 4 reported
    a part lost that had slipped into its compartment while lowering, and kitted a second."""
    from types import SimpleNamespace

    import kittingbot.mission.skills.place as skills_module
    from kittingbot.core.rng import make_rng
    from kittingbot.core.transforms import transform_points
    from kittingbot.execution.fake_robot import FakeRobot
    from kittingbot.mission.fsm import MissionState, State
    from kittingbot.mission.plan import PickTask
    from kittingbot.mission.skills import KittingSkills

    robot = FakeRobot(q_arm=np.radians([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0]), held_width=None)
    robot.held_width = held_width
    skills = KittingSkills(load_scenario("compact"), robot, make_rng(0)).ctx
    skills.mem.task = 0
    skills.mem.T_world_box = np.eye(4)
    skills.mem.grasp = SimpleNamespace(T_world_grasp=np.eye(4), opening=0.05)  # type: ignore[assignment]
    skills.mem.part = SimpleNamespace(  # type: ignore[assignment]
        axes_world=np.eye(3), centroid_world=np.zeros(3), cylinders=()
    )
    skills.motion.move = lambda goal, held=None: ""  # type: ignore[method-assign]
    skills.motion.move_linear = lambda T, steps=12: ""  # type: ignore[method-assign]
    robot.command_gripper(0.0)
    robot.wait(0.1)
    T_world_slot = skills.T_world_base() @ skills.T_base_slots[1]
    u, v = np.meshgrid(np.linspace(-0.1, 0.1, 40), np.linspace(-0.07, 0.07, 30))
    cloud = np.c_[u.ravel(), v.ravel(), np.zeros(u.size)]
    if part_in_view:
        cloud[np.abs(cloud[:, 0]) < 0.04, 2] = 0.05
    monkeypatch.setattr(
        skills_module, "depth_points", lambda robot, camera: transform_points(T_world_slot, cloud)
    )
    res = place(skills, PickTask("es1", "es1_box", 2), MissionState(State.PLACE))
    assert res.outcome.value == outcome
    assert res.reason.startswith(reason)
    # regression (seed 0): opened only as far as the grasp, a support stayed wedged between
    # the fingers; the release opens the gripper fully
    assert robot.gripper_state().width == pytest.approx(skills.robot_description.gripper.stroke_m)


def test_a_failed_straight_retreat_after_the_release_is_planned_instead(monkeypatch) -> None:
    """Regression (seed 0): the straight retreat left the joint ranges; the retry placed the
    released part again and its planner saw the (absent) part in collision with the kit."""
    from types import SimpleNamespace

    import kittingbot.mission.skills.place as skills_module
    from kittingbot.core.rng import make_rng
    from kittingbot.core.transforms import transform_points
    from kittingbot.execution.fake_robot import FakeRobot
    from kittingbot.mission.fsm import MissionState, State
    from kittingbot.mission.plan import PickTask
    from kittingbot.mission.skills import KittingSkills

    robot = FakeRobot(q_arm=np.radians([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0]), held_width=0.03)
    skills = KittingSkills(load_scenario("compact"), robot, make_rng(0)).ctx
    skills.mem.task = 0
    skills.mem.T_world_box = np.eye(4)
    skills.mem.grasp = SimpleNamespace(T_world_grasp=np.eye(4), opening=0.05)  # type: ignore[assignment]
    skills.mem.part = SimpleNamespace(  # type: ignore[assignment]
        axes_world=np.eye(3), centroid_world=np.zeros(3), cylinders=()
    )
    moves: list[bool] = []

    def move_arm(goal, held=None):
        moves.append(held is not None)
        return ""

    straight: list[np.ndarray] = []

    def move_linear(T, steps=12):  # lowering works, the straight retreat does not
        straight.append(T)
        return "" if len(straight) == 1 else "the arm refused: leaves the joint ranges"

    skills.motion.move = move_arm  # type: ignore[method-assign]
    skills.motion.move_linear = move_linear  # type: ignore[method-assign]
    robot.command_gripper(0.0)
    robot.wait(0.1)
    T_world_slot = skills.T_world_base() @ skills.T_base_slots[1]
    u, v = np.meshgrid(np.linspace(-0.1, 0.1, 40), np.linspace(-0.07, 0.07, 30))
    cloud = np.c_[u.ravel(), v.ravel(), np.where(np.abs(u.ravel()) < 0.04, 0.05, 0.0)]
    monkeypatch.setattr(
        skills_module, "depth_points", lambda robot, camera: transform_points(T_world_slot, cloud)
    )
    res = place(skills, PickTask("es1", "es1_box", 2), MissionState(State.PLACE))
    assert res.outcome.value == "ok"
    assert moves == [True, False]  # carried with the part, retreated without it
    # regression (seed 3): a pipe rests on the rims; from the usual retreat height it lay above
    # the check's ceiling (under the fingers) and the compartment looked empty
    assert straight[1][2, 3] >= T_world_slot[2, 3] + 0.135 + 0.08 + 0.03


CLASSES = ("es1", "es2")


class ScriptedRecognizer:
    """Answers view after view with ``answer(k, robot)`` -> (class probabilities, outline
    vector or None), the rest of the probability "none"; a class needs 0.4, an outline longer
    than 0.2 m is unknown. ``robot`` is set by :func:`_recognize`."""

    classes = CLASSES

    def __init__(self, answer) -> None:
        self.answer = answer
        self.robot = None
        self.views = 0

    def label_of(self, probs: np.ndarray, distance: float, shape=None) -> str:
        from kittingbot.perception.variants.infer import UNKNOWN

        if probs.max() < 0.4 or (shape is not None and shape[0] > 0.2):
            return UNKNOWN
        return CLASSES[int(np.argmax(probs))]

    def recognize(self, frame, T_world_tcp):
        from types import SimpleNamespace

        from kittingbot.perception.variants.crop import Crop
        from kittingbot.perception.variants.infer import VariantPrediction

        probs, outline = self.answer(self.views, self.robot)
        self.views += 1
        probs = np.asarray(probs, dtype=float)
        crop = Crop(True, np.zeros((64, 64), np.float32), np.array([320.0, 240.0]), 99, 1.2, 1)
        shape = None if outline is None else SimpleNamespace(ok=True, vector=lambda: outline)
        label = self.label_of(probs, np.nan, outline)
        return VariantPrediction(
            label,
            probs,
            probs.max(),
            CLASSES,
            crop,
            "",
            1 - probs.sum(),
            np.nan,
            shape,  # type: ignore[arg-type]
        )


def _recognize(recognizer: ScriptedRecognizer, task_kind: str = "es1"):
    """The RECOGNIZE skill on a FakeRobot holding a part; arm moves arrive at once (a joint goal
    is held). Returns the skills and the step's result."""
    from types import SimpleNamespace

    from kittingbot.core.rng import make_rng
    from kittingbot.execution.fake_robot import FakeRobot
    from kittingbot.mission.fsm import MissionState, State
    from kittingbot.mission.plan import PickTask
    from kittingbot.mission.skills import KittingSkills

    robot = FakeRobot(q_arm=np.radians([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0]), held_width=0.03)
    recognizer.robot = robot
    skills = KittingSkills(load_scenario("compact"), robot, make_rng(0), recognizer=recognizer).ctx  # type: ignore[arg-type]
    skills.mem.task = 0
    skills.mem.grasp = SimpleNamespace(T_world_grasp=np.eye(4))  # type: ignore[assignment]

    def move_arm(goal, held=None):
        assert held is not None
        if hasattr(goal, "q"):
            robot.hold_arm(goal.q)
        return ""

    skills.motion.move = move_arm  # type: ignore[method-assign]
    res = recognize(skills, PickTask(task_kind, "box", 1), MissionState(State.RECOGNIZE))
    return skills, res


@pytest.mark.parametrize(
    ("task_kind", "answers", "outcome"),
    [
        # the first view is unsure, the turned one names the variant
        ("es2", [(0.0, 0.0), (0.0, 0.97)], "ok"),
        # averaged: es1 0.8, then es2 0.7 (es1 0.40 / es2 0.35: es1), then es2 0.9 (0.27 / 0.53)
        ("es2", [(0.8, 0.0), (0.0, 0.7), (0.0, 0.9)], "ok"),
        # the pipe task: a part that is no support must come out unknown
        ("pipe", [(0.0, 0.0)], "ok"),
        ("es1", [(0.0, 0.0), (0.0, 0.02), (0.01, 0.0)], "wrong_variant"),
    ],
)
def test_recognition_turns_the_part_between_views_and_averages_them(
    task_kind, answers, outcome
) -> None:
    """Regression (mission seed 2): every ES2 came out unknown, looked at twice from one pose
    per pick (the second look only resampled the noise); eight picks, then the task was handed
    to a worker."""
    q7: list[float] = []

    def answer(k, robot):
        q7.append(float(robot.arm_state().position[6]))
        return answers[k], None

    skills, res = _recognize(ScriptedRecognizer(answer), task_kind)
    assert res.outcome.value == outcome
    assert len(q7) == len(answers)
    np.testing.assert_allclose(np.degrees(np.subtract(q7, q7[0])), [0, 45, -45][: len(q7)])
    assert len(skills.mem.rejected) == (outcome != "ok")
    if outcome != "ok":
        views = [v.split(":")[0] for v in res.reason.removeprefix("views ").split("; ")]
        assert views == ["+0°", "+45°", "-45°"]


def test_the_occluded_share_counts_what_lies_in_front_of_the_part_in_the_crop_window() -> None:
    from types import SimpleNamespace

    from kittingbot.mission.skills.recognize import OCCLUDER_M, occluded_share

    depth = np.full((480, 640), 1.2, np.float32)
    frame = SimpleNamespace(depth=depth)
    im = np.zeros((64, 64), np.float32)
    crop = SimpleNamespace(center_px=np.array([320.0, 240.0]), side_px=100.0, z_tcp=1.2, image=im)
    assert occluded_share(frame, crop) == 0.0  # type: ignore[arg-type]
    depth[190:291, 270:300] = 1.2 - OCCLUDER_M - 0.05  # a 30 px wide arm in front, 101 px high
    depth[190:291, 300:310] = np.nan  # holes are no occluder
    depth[0:100, 0:100] = 0.3  # outside the window
    assert occluded_share(frame, crop) == pytest.approx(30 / 101, abs=1e-6)  # type: ignore[arg-type]
    depth[190:291, 310:340] = 1.2 - OCCLUDER_M + 0.05  # the gripper, just nearer than the TCP
    assert occluded_share(frame, crop) == pytest.approx(30 / 101, abs=1e-6)  # type: ignore[arg-type]
    off = SimpleNamespace(center_px=np.array([np.nan, np.nan]), side_px=0.0, z_tcp=-1.0, image=im)
    assert occluded_share(frame, off) == 0.0  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("task_kind", "blocked", "outcome", "frames"),
    [
        ("es1", [0.5, 0.4, 0.0], "ok", 3),  # someone hides the part for 2 s, then it is seen
        ("es1", [0.5] * 40, "failed", 3 * 11),  # every view stays blocked: retry, not put back
        ("pipe", [0.5] * 40, "ok", 1),  # a pipe hanging towards the PTSS is not its own occluder
    ],
)
def test_a_view_blocked_by_someone_in_front_is_waited_out_not_taken_for_a_wrong_part(
    monkeypatch, task_kind, blocked, outcome, frames
) -> None:
    """Regression (mission seed 2, ES1): ten picks of the right part in a row came out
    unknown (none 1.00 in every view), then the same pick succeeded — each was put back and
    its place skipped; and (seed 5) a pipe whose own near end filled 19 % of the window was
    waited for as if occluded and handed to a worker."""
    import kittingbot.mission.skills.recognize as skills_module

    seen: list[float] = []

    def answer(k, robot):
        seen.append(robot.now())
        return ((0.0, 0.0) if blocked[k] > 0.1 else (0.9, 0.0)), None

    monkeypatch.setattr(skills_module, "occluded_share", lambda frame, crop: blocked[len(seen) - 1])
    skills, res = _recognize(ScriptedRecognizer(answer), task_kind)
    assert res.outcome.value == outcome
    assert len(seen) == frames
    assert skills.mem.rejected == []
    if frames == 3:
        assert seen[2] - seen[0] >= 2.0
    if outcome == "failed":
        assert res.reason.count("occluded (50% of the window in front)") == 3


def test_without_occluders_makes_holes_of_what_lies_in_front_of_the_tcp_only() -> None:
    from kittingbot.core.records import CameraInfo, RGBDFrame
    from kittingbot.mission.skills.recognize import OCCLUDER_M, without_occluders

    depth = np.full((4, 4), 1.2, np.float32)
    depth[0, :2] = 1.2 - OCCLUDER_M - 0.01  # a worker's arm in front
    depth[1, :2] = 1.2 - OCCLUDER_M + 0.01  # the gripper and the part
    info = CameraInfo(4, 4, 1.0, 1.0, 2.0, 2.0)
    frame = RGBDFrame(np.zeros((4, 4, 3), np.uint8), depth, info, np.eye(4), 0.0, "ptss_rgbd")
    out = without_occluders(frame, 1.2)
    assert np.isnan(out.depth[0, :2]).all() and np.isfinite(out.depth[1:]).all()
    assert np.isfinite(frame.depth).all()  # the robot's frame is left as it was
    assert without_occluders(frame, float("nan")) is frame


@pytest.mark.parametrize(
    ("lengths", "outcome"),
    [([0.30, 0.16, 0.31], "wrong_variant"), ([0.30, 0.16, 0.16], "ok"), ([0.16], "ok")],
)
def test_the_views_size_measurements_are_fused_by_their_median(lengths, outcome) -> None:
    """One view that measures the part too long does not reject a support, nor one that
    measures it support-sized accept a long plate: the size check sees the views' median."""
    rec = ScriptedRecognizer(lambda k, robot: ((0.9, 0.0), np.array([lengths[k], 0.1])))
    _, res = _recognize(rec)
    assert res.outcome.value == outcome
    assert rec.views == len(lengths)


def test_a_held_pipe_is_modelled_along_its_fitted_cylinders_and_carried_in_over_the_rims() -> None:
    """Regression (seeds 0, 1): with one 5 cm sphere for a 0.38 m pipe, the PTSS points on the
    pipe's ends were obstacles to the arm holding it (the move to the show pose was blocked)."""
    from types import SimpleNamespace

    from kittingbot.core.rng import make_rng
    from kittingbot.core.transforms import T_from_Rt, rot_x, transform_points
    from kittingbot.execution.fake_robot import FakeRobot
    from kittingbot.mission.fsm import MissionState, State
    from kittingbot.mission.plan import PickTask
    from kittingbot.mission.skills import KittingSkills
    from kittingbot.perception.segmentation import Cylinder

    robot = FakeRobot(q_arm=np.radians([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0]), held_width=0.03)
    skills = KittingSkills(load_scenario("compact"), robot, make_rng(0)).ctx
    T_grasp = T_from_Rt(rot_x(np.pi), np.array([1.0, 0.5, 0.8]))  # tool axis down
    axis = np.array([[0.81, 0.46, 0.78], [0.95, 0.5, 0.78], [1.05, 0.5, 0.78], [1.19, 0.54, 0.78]])
    pipe = SimpleNamespace(
        cylinders=tuple(Cylinder(a, b, 0.0175) for a, b in itertools.pairwise(axis)),
        points_world=axis + np.array([0.0, 0.0, 0.0175]),
        axes_world=np.eye(3),
        centroid_world=axis.mean(axis=0),
    )
    g = SimpleNamespace(
        T_world_grasp=T_grasp, T_world_pregrasp=T_grasp, T_world_lift=T_grasp, opening=0.05
    )
    skills.mem.task = 0
    skills.mem.T_world_box = np.eye(4)
    skills.mem.grasps, skills.mem.parts = (g,), (pipe,)  # type: ignore[assignment]
    moves: list[tuple[np.ndarray, bool]] = []

    def move_arm(goal, held=None):
        moves.append((goal.T_world_tip, held is not None))
        return ""

    skills.motion.move = move_arm  # type: ignore[method-assign]
    skills.motion.move_linear = lambda T, steps=12: ""  # type: ignore[method-assign]
    task = PickTask("pipe", "pipe_box", 3)
    assert pick(skills, task, MissionState(State.PICK)).outcome.value == "ok"
    assert skills.mem.hang == pytest.approx(0.8 - 0.7975)  # to the lowest point seen
    sph = skills.held_model().padded.spheres_tip
    np.testing.assert_allclose(sph[0], skills.p.held_sphere_tip)  # between the fingers
    s = np.linspace(0.0, 1.0, 50)[:, None]
    for a, b in itertools.pairwise(axis):  # the hose (axis ± radius) is inside
        for off in ([0, 0, 0.0175], [0, 0, -0.0175], [0, 0.0175, 0]):
            p = transform_points(np.linalg.inv(T_grasp), a + s * (b - a) + off)
            d = np.linalg.norm(p[:, None] - sph[None, :, :3], axis=2) - sph[None, :, 3]
            assert np.all(d.min(axis=1) <= 0.0)
    slim = skills.held_model().bare.spheres_tip  # the same spheres, not grown by the pad
    np.testing.assert_allclose(slim[1:, :3], sph[1:, :3])
    assert np.all(slim[1:, 3] < sph[1:, 3] - 0.01)  # √((r + pad)² + (gap/2)²) → √(r² + …)
    # a pipe's held model reaches below the TCP: it is carried in above the kit box's rims
    robot.command_gripper(0.0)
    robot.wait(0.1)
    place(skills, task, MissionState(State.PLACE))
    T_above, held = moves[-1]
    T_world_slot = skills.T_world_base() @ skills.T_base_slots[2]
    lowest = T_above[2, 3] - np.max(sph[1:, 2] + sph[1:, 3])
    assert (
        held
        and lowest
        > T_world_slot[2, 3] + skills.robot_description.kit.floor_below_rim_m + skills.model.margin
    )


def test_a_pre_grasp_in_collision_with_the_coarse_scene_is_tried_higher_on_its_line() -> None:
    """Mission seeds 13, 14, 18: the pipe's pre-grasp (10 cm above the grasp) was in collision
    with the arm planner's 4 cm field of the pile, and the next-ranked grasp was taken."""
    from types import SimpleNamespace

    from kittingbot.core.rng import make_rng
    from kittingbot.core.transforms import T_from_Rt, rot_x
    from kittingbot.execution.fake_robot import FakeRobot
    from kittingbot.mission.fsm import MissionState, State
    from kittingbot.mission.skills import KittingSkills

    robot = FakeRobot(q_arm=np.radians([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0]))
    skills = KittingSkills(load_scenario("compact"), robot, make_rng(0)).ctx
    T_grasp = T_from_Rt(rot_x(np.pi), np.array([1.0, 0.5, 0.8]))  # tool axis down
    T_pre = T_grasp.copy()
    T_pre[2, 3] += 0.10
    g = SimpleNamespace(
        T_world_grasp=T_grasp, T_world_pregrasp=T_pre, T_world_lift=T_pre, opening=0.05
    )
    skills.mem.task = 0
    part = SimpleNamespace(points_world=np.array([[1.0, 0.5, 0.8]]), cylinders=())
    skills.mem.grasps, skills.mem.parts = (g,), (part,)  # type: ignore[assignment]
    goals: list[np.ndarray] = []
    lines: list[np.ndarray] = []

    def move_arm(goal, held=None):
        goals.append(goal.T_world_tip)
        return "goal: all 12 IK solutions are invalid: in collision" if len(goals) == 1 else ""

    skills.motion.move = move_arm  # type: ignore[method-assign]
    skills.motion.move_linear = lambda T, steps=12: lines.append(T) or ""  # type: ignore[method-assign]
    assert pick(skills, None, MissionState(State.PICK)).outcome.value == "ok"
    assert [G[2, 3] for G in goals] == pytest.approx([0.9, 0.95])  # then 5 cm higher, same line
    np.testing.assert_allclose(goals[1][:2, 3], T_grasp[:2, 3])
    np.testing.assert_allclose(lines[0], T_grasp)  # straight down to the grasp from there
    # a plan that fails for another reason than its goal is not retried higher
    goals.clear()
    skills.motion.move = lambda goal, held=None: goals.append(goal) or "planning: no solution"  # type: ignore[method-assign]
    res = pick(skills, None, MissionState(State.PICK))
    assert res.outcome.value == "failed" and len(goals) == 1


def test_a_support_hangs_below_the_grasp_by_its_cad_height_not_by_what_the_slot_lets_show() -> None:
    """Regression (seed 5, ES2): lowered by the visible 4 cm of a 10 cm plate standing in its
    slot, the support was pushed into the compartment's floor and out of the fingers."""
    from types import SimpleNamespace

    from kittingbot.assets.parts import SUPPORTS

    g = SimpleNamespace(T_world_grasp=np.eye(4))
    g.T_world_grasp[2, 3] = 0.80
    rng = np.random.default_rng(0)
    top = np.c_[rng.uniform(-0.08, 0.08, (200, 2)), rng.uniform(0.772, 0.812, 200)]  # 4 cm seen
    part = SimpleNamespace(points_world=top)
    H = SUPPORTS["es2"].plate_height
    below = hang(g, part, "es2")  # type: ignore[arg-type]
    assert below == pytest.approx(H - (top[:, 2].max() - 0.80))  # the plate's bottom, 8.8 cm
    assert hang(g, part, "pipe") == pytest.approx(0.80 - top[:, 2].min())  # type: ignore[arg-type]
    tall = SimpleNamespace(points_world=np.r_[top, [[0.0, 0.0, 0.60]]])  # seen lower than CAD
    assert hang(g, tall, "es2") == pytest.approx(0.20)  # type: ignore[arg-type]


@pytest.mark.parametrize("half_turns", [0, 1])
def test_a_part_is_placed_long_side_along_the_compartment_centroid_over_its_centre(
    half_turns,
) -> None:
    """Regression (seed 5, ES2): the support stood across the container (its slots run along
    y); mapped as it was onto the kit box, its 165 mm went across the 162 mm compartment, it
    hit the walls while lowered and was pushed out of the fingers."""
    from types import SimpleNamespace

    from kittingbot.core.rng import make_rng
    from kittingbot.core.transforms import T_from_Rt, rot_x, rot_z
    from kittingbot.execution.fake_robot import FakeRobot
    from kittingbot.mission.skills import KittingSkills

    robot = FakeRobot(q_arm=np.radians([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0]))
    skills = KittingSkills(load_scenario("compact"), robot, make_rng(0)).ctx
    skills.mem.T_world_box = T_from_Rt(rot_z(0.3), np.array([2.0, 1.0, 0.7]))
    T_grasp = T_from_Rt(rot_z(0.3 + np.pi / 2) @ rot_x(np.pi), np.array([2.1, 1.0, 0.8]))
    along_y = skills.mem.T_world_box[:3, :3] @ np.array([0.0, 1.0, 0.0])  # the slot's direction
    centroid = T_grasp[:3, 3] + np.array([0.01, 0.03, -0.05])
    skills.mem.grasp = SimpleNamespace(T_world_grasp=T_grasp)  # type: ignore[assignment]
    skills.mem.part = SimpleNamespace(  # type: ignore[assignment]
        axes_world=np.column_stack([along_y, np.cross([0, 0, 1.0], along_y), [0, 0, 1.0]]),
        centroid_world=centroid,
    )
    T_world_slot = skills.T_world_base() @ skills.T_base_slots[1]
    T = place_pose(skills, T_world_slot, half_turns, 1.0)
    R_move = T[:3, :3] @ T_grasp[:3, :3].T  # how the part turns from the grasp to the place
    axis_slot = T_world_slot[:3, :3].T @ (R_move @ along_y)
    np.testing.assert_allclose(axis_slot, [1.0 - 2 * half_turns, 0.0, 0.0], atol=1e-9)
    c = T[:3, 3] + R_move @ (centroid - T_grasp[:3, 3])
    np.testing.assert_allclose(c[:2], T_world_slot[:2, 3], atol=1e-9)
    assert T[2, 3] == 1.0
    np.testing.assert_allclose(T[:3, 2], T_world_slot[:3, :3] @ [0, 0, -1.0], atol=1e-9)


def test_a_lift_with_no_straight_line_ik_lets_go_and_backs_out_of_the_box() -> None:
    """Regression (mission seeds 21, 22): the lift failed before it moved, the arm stayed down
    in the box holding the part, and every later plan started in collision (task lost)."""
    from types import SimpleNamespace

    from kittingbot.core.rng import make_rng
    from kittingbot.core.transforms import T_from_Rt, rot_x
    from kittingbot.execution.fake_robot import FakeRobot
    from kittingbot.mission.fsm import MissionState, State
    from kittingbot.mission.skills import KittingSkills

    robot = FakeRobot(q_arm=np.radians([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0]))
    skills = KittingSkills(load_scenario("compact"), robot, make_rng(0)).ctx
    T_grasp = T_from_Rt(rot_x(np.pi), np.array([1.0, 0.5, 0.8]))
    T_pre, T_lift = T_grasp.copy(), T_grasp.copy()
    T_pre[2, 3] += 0.10
    T_lift[2, 3] += 0.20
    g = SimpleNamespace(
        T_world_grasp=T_grasp, T_world_pregrasp=T_pre, T_world_lift=T_lift, opening=0.05
    )
    part = SimpleNamespace(points_world=np.array([[1.0, 0.5, 0.8]]), cylinders=())
    skills.mem.task = 0
    skills.mem.grasps, skills.mem.parts = (g,), (part,)  # type: ignore[assignment]
    skills.motion.move = lambda goal, held=None: ""  # type: ignore[method-assign]
    lines: list[np.ndarray] = []

    def move_linear(T, steps=12):
        lines.append(T)
        return "no straight-line IK (error 15.5 mm, 0.024 rad)" if T is T_lift else ""

    skills.motion.move_linear = move_linear  # type: ignore[method-assign]
    res = pick(skills, None, MissionState(State.PICK))
    assert res.outcome.value == "failed"
    assert res.reason == "lift: no straight-line IK (error 15.5 mm, 0.024 rad), backed out"
    assert [T[2, 3] for T in lines] == pytest.approx([0.8, 1.0, 0.9])  # down, (lift), back up
    assert robot.gripper_state().width == pytest.approx(0.05, abs=0.01)  # let go first


def test_a_pre_grasp_configuration_is_kept_only_if_the_approach_and_lift_track_from_it() -> None:
    """Mission seeds 6, 9 (the lift or the approach had no straight-line IK, found only once the
    arm was there): of two IK configurations of one pre-grasp far out at the side, the one with
    joint 1 near its limit runs it into the limit on the lift and is refused before moving; the
    other is kept, and so is the planner's goal."""
    from types import SimpleNamespace

    from kittingbot.core.rng import make_rng
    from kittingbot.execution.fake_robot import FakeRobot
    from kittingbot.mission.skills import KittingSkills
    from kittingbot.planning import PoseGoal, build_problem, fk_tip

    q_limit = np.array([-2.9121, -1.1417, 1.8591, -0.9266, 1.0605, 1.6139, 0.3469])
    q_other = np.array([0.2253, 1.4293, 1.2531, 0.9269, -1.4934, 1.9091, 0.2809])
    robot = FakeRobot(q_arm=q_other)
    skills = KittingSkills(load_scenario("compact"), robot, make_rng(0)).ctx
    T_wb = skills.T_world_base()
    T_pre = fk_tip(skills.model, q_limit, T_wb)
    np.testing.assert_allclose(fk_tip(skills.model, q_other, T_wb), T_pre, atol=2e-4)
    T_grasp, T_lift = T_pre.copy(), T_pre.copy()
    T_grasp[2, 3] -= 0.10
    T_lift[2, 3] += 0.10
    g = SimpleNamespace(T_world_grasp=T_grasp, T_world_lift=T_lift)
    test = straight_moves(skills.motion, g)  # type: ignore[arg-type]
    assert test(q_limit).startswith("lift from there: no straight-line IK")
    assert test(q_other) == ""
    pb = build_problem(
        skills.model, q_limit, PoseGoal(T_pre, accept=test), make_rng(1), T_world_root=T_wb
    )
    assert pb.goal_status.value == "success" and test(pb.q_goal) == ""


def test_a_held_part_whose_model_starts_in_collision_goes_straight_up_out_of_it() -> None:
    """Regression (mission seed 13): the pipe lifted from a deep box still touched the scene
    with its padded model, every plan to the show pose started in collision, and the task was
    handed to a worker. Now the arm goes up, 5 cm at a time, while that frees it; with something
    just above as well, it does not move."""
    from kittingbot.core.rng import make_rng
    from kittingbot.execution.fake_robot import FakeRobot
    from kittingbot.mission.skills import KittingSkills
    from kittingbot.planning import DistanceField, fk_tip

    def setup(z_offsets: tuple[float, ...]):
        robot = FakeRobot(q_arm=np.radians([0.0, 40.0, 0.0, -80.0, 0.0, 60.0, 0.0]))
        skills = KittingSkills(load_scenario("compact"), robot, make_rng(0)).ctx
        T = fk_tip(skills.model, skills.motion.q(), skills.T_world_base())
        part = skills.held_model().padded  # nothing picked: the one sphere between the fingers
        c = T[:3, :3] @ part.spheres_tip[0, :3] + T[:3, 3]
        fld = DistanceField.around(c - 1.0, c + 1.0, 0.04)
        g = np.arange(-0.2, 0.2, 0.02)
        xy = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2) + c[:2]
        for dz in z_offsets:  # slabs of points below (and above) the held part
            fld.add_points(np.c_[xy, np.full(len(xy), c[2] + dz)])
        skills.motion.field = fld
        return skills, part, T[2, 3]

    skills, part, z0 = setup((-0.06,))
    assert skills.motion.clearance(skills.motion.q(), part) < 0.0
    assert skills.motion.escape_up(part) == ""
    z1 = fk_tip(skills.model, skills.motion.q(), skills.T_world_base())[2, 3]
    assert z1 - z0 == pytest.approx(0.05, abs=2e-3)  # one step was enough
    assert skills.motion.clearance(skills.motion.q(), part) >= 0.0
    skills, part, z0 = setup((-0.06, 0.06))
    assert skills.motion.escape_up(part).startswith("the clearance does not grow going up")
    assert fk_tip(skills.model, skills.motion.q(), skills.T_world_base())[2, 3] == pytest.approx(z0)


def test_only_a_held_motion_that_starts_in_collision_escapes_before_it_is_planned_again() -> None:
    """Going up first; where that does not free it, the held part's model without its pad."""
    from types import SimpleNamespace

    from kittingbot.core.rng import make_rng
    from kittingbot.execution.arm_motion import HeldModel
    from kittingbot.execution.fake_robot import FakeRobot
    from kittingbot.mission.skills import KittingSkills
    from kittingbot.planning import JointGoal, PlanStatus

    robot = FakeRobot(q_arm=np.radians([0.0, 40.0, 0.0, -80.0, 0.0, 60.0, 0.0]))
    skills = KittingSkills(load_scenario("compact"), robot, make_rng(0)).ctx
    stuck = SimpleNamespace(
        status=PlanStatus.START_IN_COLLISION, reason="start in collision", success=False,
        trajectory=None,
    )  # fmt: skip
    other = SimpleNamespace(status=PlanStatus.NO_VALID_SOLUTION, reason="no valid trajectory",
                            success=False, trajectory=None)  # fmt: skip
    plans: list[object] = []
    escapes: list[object] = []
    skills.motion.plan = lambda goal, part: (
        plans.append(part) or (stuck if len(plans) == 1 else other)
    )  # type: ignore[method-assign]
    skills.motion.escape_up = lambda part: escapes.append(part) or ""  # type: ignore[method-assign]
    goal = JointGoal(skills.motion.q())
    assert skills.motion.move(goal, held=skills.held_model()) == "planning: no valid trajectory"
    assert len(plans) == 2 and len(escapes) == 1  # went up, then planned again
    plans.clear()
    escapes.clear()
    assert skills.motion.move(goal) == "planning: start in collision"  # nothing held: no escape
    assert len(plans) == 1 and not escapes
    # not freed from below (mission seed 9): planned once more with the part's unpadded model
    plans.clear()
    skills.motion.escape_up = lambda part: "the clearance does not grow going up (-2 mm)"  # type: ignore[method-assign]
    held = HeldModel("padded", "unpadded")  # type: ignore[arg-type]
    assert skills.motion.move(goal, held=held) == "planning: no valid trajectory"
    assert plans == ["padded", "unpadded"]
