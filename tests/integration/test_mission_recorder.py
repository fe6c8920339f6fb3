"""The recorder on the kinematic FakeRobot: every call through RecordingRobot lands in the bag
once, the bag check finds a call that bypassed the recorder, events become markers and paths,
and a recording is read back by rosbags from the folder and from the .mcap alone."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from kittingbot.bench.recording_suite import CallCounter, check_bag
from kittingbot.config import load_scenario
from kittingbot.config.robot import load_robot
from kittingbot.core.events import (
    BasePathPlanned,
    ContainersDetected,
    ContainerSeen,
    ContentSegmented,
    GraspSeen,
    PartSeen,
)
from kittingbot.core.records import JointTrajectory
from kittingbot.core.transforms import se2_to_T
from kittingbot.execution.fake_robot import FakeRobot
from kittingbot.io import ros_msgs as rm
from kittingbot.io.mission_recorder import open_recording, report_steps
from kittingbot.io.recording_robot import RecordingRobot
from kittingbot.io.urdf import description_tree
from kittingbot.mission.fsm import MissionState, Outcome, State
from kittingbot.mission.runner import StepResult

ROBOT = load_robot()
ESTIMATE = np.array([1.01, 2.0, 0.3])
"""The base pose estimate the session's frames are posed by (the odometry starts at 1.0)."""


def _session(tmp_path, bypass: bool, posed: bool = True):  # type: ignore[no-untyped-def]
    """A step of calls through the recorder on the FakeRobot (its frames posed in the map as
    SimRobot poses them if ``posed``, else left at identity), ``bypass``: one reading more that
    does not go through the recorder."""
    fake = FakeRobot(base_pose=np.array([1.0, 2.0, 0.3]))
    if posed:
        tree, unposed, ptu_state = description_tree(ROBOT), fake.rgbd, fake.ptu_state  # not counted

        def rgbd(camera: str):  # type: ignore[no-untyped-def]
            ptu = tree.link_poses(dict(zip(ROBOT.ptu.joints, ptu_state().position, strict=True)))
            T = se2_to_T(*ESTIMATE) @ ptu[f"{camera}_optical_frame"]
            return replace(unposed(camera), T_world_cam=T)

        fake.rgbd = rgbd  # type: ignore[method-assign]
    counter = CallCounter(fake)
    rec = open_recording(tmp_path / "bag", load_scenario("compact"), fake.now)
    robot = RecordingRobot(fake, rec, pose_estimate=lambda: ESTIMATE)

    def skill(r, task, ms):  # type: ignore[no-untyped-def]
        for _ in range(3):
            r.rgbd("ptss_rgbd")
            r.laser_scans()
            r.odometry()
            r.command_base_velocity(np.array([0.1, 0.0, 0.0]))
            r.wait(0.1)
        r.rgbd("wrist_rgbd")
        q = r.arm_state().position
        z = np.zeros((2, 7))
        r.follow_arm_trajectory(
            JointTrajectory(ROBOT.arm.joint_names, np.array([0.0, 1.0]), np.stack([q, q + 0.1]), z)
        )
        r.hold_arm(q)
        r.command_gripper(0.05, 30.0)
        r.gripper_state()
        r.point_ptu(0.1, 0.5)
        r.ptu_state()
        return StepResult(Outcome.OK)

    step = report_steps(rec, State.NAVIGATE, skill)
    assert step(robot, None, MissionState(State.NAVIGATE, 0)).outcome is Outcome.OK
    if bypass:
        fake.arm_state()  # a reading the recorder did not see
    t = fake.now()
    box = np.eye(4)
    box[:3, 3] = (2.0, 1.0, 0.8)
    rec.emit(ContainersDetected(t, (ContainerSeen("RL-KLT 6147", box, np.array([0.6, 0.4, 0.147]),
                                                  0.9),)))  # fmt: skip
    grasp = box.copy()
    rec.emit(ContentSegmented(t, (PartSeen("support", np.random.default_rng(0).random((50, 3))),),
                              (GraspSeen(grasp, 0.8, 0.03),)))  # fmt: skip
    rec.emit(BasePathPlanned(t, np.array([[0.0, 0.0, 0.0], [1.0, 0.5, 0.2]])))
    rec.close()
    return counter, tmp_path / "bag"


def test_every_call_through_the_recorder_is_in_the_bag_and_a_bypass_is_found(tmp_path) -> None:
    counter, bag = _session(tmp_path / "a", bypass=False)
    check = check_bag(bag, counter, 1)
    assert check.problems == ()
    assert check.counts["/ptss/depth/image_raw"] == 3 and check.counts["/scan/front_left"] == 3
    counter, bag = _session(tmp_path / "b", bypass=True)
    problems = check_bag(bag, counter, 1).problems
    assert problems == ("/lbr/joint_states: 1 messages for 2 calls",)
    counter, bag = _session(tmp_path / "c", bypass=False, posed=False)
    problems = check_bag(bag, counter, 1).problems
    assert problems == ("/tf: map → PTSS optical frame is not the last PTSS frame's pose",)


def test_events_and_the_robot_description_read_back(tmp_path) -> None:
    _, bag = _session(tmp_path, bypass=False)
    msgs: dict[str, list] = {}
    with AnyReader([next(bag.glob("*.mcap"))], default_typestore=rm.TYPESTORE) as reader:
        for conn, _, raw in reader.messages():
            msgs.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    (containers,) = msgs["/markers/containers"]
    cube = containers.markers[1]  # after the DELETEALL
    assert cube.type == cube.CUBE and cube.pose.position.z == pytest.approx(0.8 - 0.147 / 2)
    assert [m.type for m in msgs["/markers/grasps"][0].markers][1:] == [cube.ARROW]
    assert len(msgs["/markers/segments"][0].markers[1].points) == 50
    (path,) = msgs["/plan"]
    assert [p.pose.position.x for p in path.poses] == [0.0, 1.0]
    states = [json.loads(m.data) for m in msgs["/mission/state"]]
    assert [(s["state"], s["outcome"]) for s in states] == [("navigate", ""), ("navigate", "ok")]
    urdf = msgs["/robot_description"][0].data
    assert urdf.startswith("<?xml") and "file://" in urdf and 'name="iiwa_joint_1"' in urdf
    (grid,) = msgs["/map"]
    assert grid.info.width * grid.info.height == len(grid.data) > 0
    # map → odom: the localization's correction of the drifting odometry
    tf = [t for m in msgs["/tf"] for t in m.transforms if t.child_frame_id == "odom"]
    assert tf and tf[0].header.frame_id == "map"
    T = rm.transform_of(tf[0].transform)
    assert abs(T[0, 3]) > 0.0  # the estimate (1.01) is not the odometry (1.0)
