"""Suite ``recording``: showcase missions recorded as ROS 2 bags (``demo --record``), each bag read
back with ``rosbags`` and checked against what the mission did.

The twin's robot under the recorder counts its own calls (:class:`CallCounter`); the bag must
hold one message per reading and command on its topic (colour, depth and camera info per camera
frame, a scan per scanner and ``laser_scans`` call, joint states, odometry, velocity and arm
commands), two ``/mission/state`` messages per FSM step, the map, the static TF and the robot
description once, the TF, base paths and the detection, segment, grasp and arm-trajectory
markers; every message must deserialize, log times never decrease, and the first frame of each
camera must come back (depth to the mm, the JPEG colour within 4 grey levels on average), and
the TF logged up to the last PTSS frame must pose its optical frame in the map where the mission
had it (``T_world_cam``, 1e-6). Metrics: ``bag_mb`` (size of the ``.mcap``; target ≤ 300),
messages, PTSS frames, problems found (0 = every check passed), mission outcome and wall time
(recording included).
"""

from __future__ import annotations

import tempfile
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rosbags.highlevel import AnyReader

from kittingbot.apps.twin_mission import TwinMission, Wrapper
from kittingbot.bench.results import SuiteResult, summary
from kittingbot.config import load_scenario
from kittingbot.config.robot import load_robot
from kittingbot.core.records import RGBDFrame
from kittingbot.execution.interface import RobotInterface
from kittingbot.io import ros_msgs as rm
from kittingbot.io.mission_recorder import camera_topics, scan_topic
from kittingbot.io.urdf import OPTICAL_SUFFIX
from kittingbot.mission.fsm import MissionState, State
from kittingbot.mission.plan import PickTask
from kittingbot.mission.runner import Skill, StepResult

DEFAULT_N = 1
ROBOT = load_robot()
CAMERAS = tuple(c.name for c in ROBOT.cameras)
SCENE = ROBOT.scene_camera.name
ONCE = ("/tf_static", "/map", "/robot_description")
SOME = ("/tf", "/plan", "/markers/containers", "/markers/segments", "/markers/grasps")
COUNTED = (
    "arm_state", "odometry", "gripper_state", "ptu_state", "hold_arm", "command_base_velocity",
    "follow_arm_trajectory", "laser_scans",
)  # fmt: skip


class CallCounter:
    """Counts the calls ``robot`` gets (its methods replaced on the instance by counting ones)
    and keeps each camera's first frame and the scanners' names."""

    def __init__(self, robot: Any) -> None:
        self.calls: Counter[str] = Counter()
        self.first: dict[str, RGBDFrame] = {}
        self.last: dict[str, RGBDFrame] = {}
        self.scanners: set[str] = set()
        for name in COUNTED:
            setattr(robot, name, self._counted(name, getattr(robot, name)))
        rgbd = robot.rgbd

        def counted_rgbd(camera: str) -> RGBDFrame:
            frame = rgbd(camera)
            self.calls[f"rgbd:{camera}"] += 1
            self.first.setdefault(camera, frame)
            self.last[camera] = frame
            return frame

        robot.rgbd = counted_rgbd

    def _counted(self, name: str, fn: Any) -> Any:
        def call(*args: Any, **kwargs: Any) -> Any:
            self.calls[name] += 1
            out = fn(*args, **kwargs)
            if name == "laser_scans":
                self.scanners |= {s.name for s in out}
            return out

        return call


@dataclass(frozen=True)
class BagCheck:
    """A bag read back: messages per topic, their types, and every disagreement found."""

    counts: dict[str, int]
    types: dict[str, str]
    problems: tuple[str, ...]


def check_bag(bag: Path, counter: CallCounter, n_steps: int) -> BagCheck:
    """Read ``bag`` with rosbags and check it against ``counter`` and ``n_steps`` FSM steps (see
    the module docstring)."""
    counts: Counter[str] = Counter()
    first: dict[str, Any] = {}
    problems: list[str] = []
    tf: list[tuple[int, Any]] = []
    ptss_ns = -1
    last_ns = -1
    with AnyReader([bag], default_typestore=rm.TYPESTORE) as reader:
        for conn, t_ns, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if t_ns < last_ns:
                problems.append(f"{conn.topic}: log time {t_ns} ns after {last_ns} ns")
            last_ns = max(last_ns, t_ns)
            counts[conn.topic] += 1
            first.setdefault(conn.topic, msg)
            if conn.topic in ("/tf", "/tf_static"):
                tf.append((t_ns, msg))
            elif conn.topic == camera_topics(SCENE)[0]:
                ptss_ns = t_ns
        types = {c.topic: c.msgtype for c in reader.connections}
    c = counter.calls

    def expect(topic: str, n: int) -> None:
        if counts[topic] != n:
            problems.append(f"{topic}: {counts[topic]} messages for {n} calls")

    for cam in CAMERAS:
        n = c[f"rgbd:{cam}"]
        for topic in camera_topics(cam):
            expect(topic, n)
        if n and cam in counter.first:
            color, depth, info = camera_topics(cam)
            frame = counter.first[cam]
            z = rm.depth_mm(frame.depth).astype(np.float32) * np.float32(0.001)
            z[z == 0] = np.nan
            if not np.array_equal(rm.depth_from_msg(first[depth], depth), z, equal_nan=True):
                problems.append(f"{depth}: the first frame's depth does not come back")
            diff = np.abs(rm.color_from_msg(first[color], color).astype(int) - frame.color)
            if np.mean(diff) >= 4.0:
                problems.append(f"{color}: JPEG off by {np.mean(diff):.1f} grey levels")
            if rm.camera_info_from_msg(first[info]) != frame.info:
                problems.append(f"{info}: intrinsics differ from the frame's")
    if SCENE in counter.last and ptss_ns >= 0:
        T = _tf_chain(tf, ptss_ns, "map", SCENE + OPTICAL_SUFFIX)
        if T is None or not np.allclose(T, counter.last[SCENE].T_world_cam, atol=1e-6):
            problems.append("/tf: map → PTSS optical frame is not the last PTSS frame's pose")
    for s in counter.scanners:
        expect(scan_topic(s), c["laser_scans"])
    expect("/lbr/joint_states", c["arm_state"])
    expect("/odom", c["odometry"])
    expect("/gripper/joint_states", c["gripper_state"])
    expect("/ptu/joint_states", c["ptu_state"])
    expect("/cmd_vel", c["command_base_velocity"])
    expect(
        "/lbr/joint_trajectory_controller/joint_trajectory",
        c["follow_arm_trajectory"] + c["hold_arm"],
    )
    expect("/markers/arm_trajectory", c["follow_arm_trajectory"])
    expect("/mission/state", 2 * n_steps)
    for topic in ONCE:
        expect(topic, 1)
    problems += [f"{t}: no message" for t in SOME if counts[t] == 0]
    return BagCheck(dict(counts), types, tuple(problems))


def _tf_chain(tf: list[tuple[int, Any]], t_ns: int, root: str, frame: str) -> Any:
    """The pose (4, 4) of ``frame`` in ``root`` from the transforms logged up to ``t_ns`` (each
    edge its latest), or None if the chain breaks."""
    edges: dict[str, tuple[str, Any]] = {}
    for t, msg in tf:
        if t <= t_ns:
            for e in msg.transforms:
                edges[e.child_frame_id] = (e.header.frame_id, rm.transform_of(e.transform))
    T = np.eye(4)
    while frame != root:
        if frame not in edges:
            return None
        frame, T = edges[frame][0], edges[frame][1] @ T
    return T


def _counting_steps(steps: list[str]) -> Wrapper:
    def wrap(state: State, skill: Skill) -> Skill:
        def run_skill(robot: RobotInterface, task: PickTask | None, ms: MissionState) -> StepResult:
            steps.append(state.value)
            return skill(robot, task, ms)

        return run_skill

    return wrap


@dataclass(frozen=True)
class RecordedRun:
    """One recorded mission: its outcome, times (s), the bag's size (MB) and its check."""

    seed: int
    state: str
    kitted: int
    robot_s: float
    wall_s: float
    bag_mb: float
    check: BagCheck

    def frames(self, camera: str) -> int:
        """Frames of ``camera`` in the bag."""
        return self.check.counts.get(camera_topics(camera)[0], 0)

    def detail(self) -> dict[str, object]:
        """The run as JSON-ready details."""
        return {
            "seed": self.seed, "state": self.state, "kitted": self.kitted,
            "robot_s": self.robot_s, "wall_s": self.wall_s, "bag_mb": self.bag_mb,
            "messages": sum(self.check.counts.values()), "counts": self.check.counts,
            "types": self.check.types, "problems": list(self.check.problems),
        }  # fmt: skip


def run_one(seed: int, out_dir: Path) -> RecordedRun:
    """The showcase mission of ``seed`` recorded into ``out_dir/bag_<seed>``, and its check."""
    w0 = time.perf_counter()
    bag = out_dir / f"bag_{seed}"
    tm = TwinMission(load_scenario("showcase"), seed, record=bag)
    counter = CallCounter(tm.robot)
    steps: list[str] = []
    try:
        out = tm.run(_counting_steps(steps))
    finally:
        tm.close()
    wall = time.perf_counter() - w0
    assert tm.recorder is not None
    size = tm.recorder.close().stat().st_size / 1e6
    check = check_bag(bag, counter, len(steps))
    return RecordedRun(seed, out.report.state.value, out.correct_compartments,
                       out.report.duration_s, wall, size, check)  # fmt: skip


def run(n: int | None, seed: int, console: Console) -> SuiteResult:
    """``n`` recorded showcase missions (default :data:`DEFAULT_N`, 4–8 min each) with seeds
    ``seed``, ``seed+1``…; their bags are written to a temporary folder and removed."""
    n = n or DEFAULT_N
    runs: list[RecordedRun] = []
    with tempfile.TemporaryDirectory(prefix="kittingbot_bags_") as tmp:
        for s in range(seed, seed + n):
            r = run_one(s, Path(tmp))
            runs.append(r)
            console.print(
                f"[{len(runs)}/{n}] seed {s}: {r.state}, {r.bag_mb:.0f} MB, "
                f"{sum(r.check.counts.values())} messages ({r.frames('ptss_rgbd')} PTSS, "
                f"{r.frames('wrist_rgbd')} wrist frames), {len(r.check.problems)} problems, "
                f"{r.robot_s:.0f} s robot, {r.wall_s:.0f} s wall"
            )
            for p in r.check.problems:
                console.print(f"    {p}")
    metrics: dict[str, float | int] = {
        "missions": len(runs),
        "mission_done_rate": sum(r.state == "done" for r in runs) / len(runs),
        "bag_mb_median": summary([r.bag_mb for r in runs])["median"],
        "bag_mb_max": summary([r.bag_mb for r in runs])["max"],
        "bag_mb_per_robot_min_median": float(
            np.median([60.0 * r.bag_mb / r.robot_s for r in runs])
        ),
        "messages_median": float(np.median([sum(r.check.counts.values()) for r in runs])),
        "ptss_frames_median": float(np.median([r.frames("ptss_rgbd") for r in runs])),
        "problems": sum(len(r.check.problems) for r in runs),
        "mission_wall_s_median": float(np.median([r.wall_s for r in runs])),
    }
    details: dict[str, object] = {"missions": [r.detail() for r in runs]}
    return SuiteResult("recording", len(runs), seed, metrics, details=details)
