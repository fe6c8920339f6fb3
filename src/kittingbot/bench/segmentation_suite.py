"""Suite ``segmentation``: part segmentation and grasps from the wrist camera, judged in physics.

Scene ``seed + k`` (seeded, reproducible): kind by ``k % 3`` (ES1, ES2, pipes); supports 1 … all
slots (seeded slots, lean, shift and yaw; the rest empty), or 1 … ``MAX_PIPES`` pipes dropped in
a pile, in a :class:`FreeGripperWorld` (KLT 6147 on a table, free gripper with the robot's wrist
camera). The robot's estimate of the box pose before it looks (PTSS detection, base
localization) is the true pose off by up to ``PRIOR_POSITION_ERROR`` and ``PRIOR_YAW_ERROR``;
the wrist camera looks from :func:`detection_pose` above that estimate, the container detector
(:func:`detect_containers`) finds the box in that noisy wrist frame, and from the detected pose
the gripper moves to :func:`observation_pose`. That second wrist frame is segmented and grasped
with the mission's code and the detected box pose (timed: segmentation + grasp planning per
view, after JIT warm-up). Frames are rendered and corrupted by ``sim.wrist_views`` with the
wrist camera's noise model; ground truth: per-part masks from the segmentation render. A scene
whose box is not detected counts its visible parts as missed and its grasp as failed.

* ``segmentation_precision``/``_recall``: a visible part (≥ ``MIN_VISIBLE_PX`` px) is found
  when a part segment has IoU ≥ ``MIN_IOU`` with its mask; segments mostly on parts that are
  not visible are ignored, every other unmatched segment is a false positive.
* grasp success: the best-ranked grasp is executed (pregrasp → grasp → close → lift 20 cm →
  hold ``HOLD_TIME``) with ``grasp_suite.grasp_lift_hold``; held = both pads on the part it
  was meant for and drift ≤ 10 mm. For pipe scenes the paper's rule (centroid of the highest
  cylinder) is executed too, in a fresh copy of the same scene.
* ``box_detected_rate``; ``box_position_error_mm_*``/``box_rotation_error_deg_*``: the detected
  box pose against the truth (modulo the rim's 180° symmetry).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from rich.console import Console

from kittingbot.bench.grasp_suite import HoldTrial, grasp_lift_hold
from kittingbot.bench.results import SuiteResult, summary
from kittingbot.config.robot import load_robot
from kittingbot.core.rng import make_rng, spawn
from kittingbot.core.transforms import T_from_Rt, invert, rot_z, rotation_angle
from kittingbot.perception.container_params import DetectorParams
from kittingbot.perception.containers import detect_containers
from kittingbot.perception.grasps import Grasp, GraspParams, GraspResult, paper_grasp, plan_grasps
from kittingbot.perception.observation import ObservationPose, detection_pose, observation_pose
from kittingbot.perception.segmentation import SegmentationResult, SegmentKind, segment_content
from kittingbot.sim.free_gripper import (
    FreeGripperWorld,
    PartTruth,
    TrueGrasp,
    pipe_of,
    showcase_insert,
)
from kittingbot.sim.wrist_views import WristCamera, WristView, place_tcp

ROBOT = load_robot()
"""The robot the suite measures (the showcase's)."""
GRASPS = GraspParams(stroke=ROBOT.gripper.stroke_m)
"""Grasp settings for its gripper."""

KINDS = ("es1", "es2", "pipe")
MAX_PIPES = 8
"""Most pipes in a pile."""
MIN_VISIBLE_PX = 1500
"""A part with fewer visible pixels in the wrist frame is not required to be found."""
MIN_IOU = 0.7
HOLD_TIME = 3.0
"""s held in the air."""
PRIOR_POSITION_ERROR = 0.015
"""m, largest error per horizontal axis of the box pose known before the wrist look."""
PRIOR_YAW_ERROR = np.deg2rad(2.0)
"""rad, largest yaw error of that estimate."""

__all__ = [
    "Observation",
    "SceneOutcome",
    "observe",
    "prior_box_pose",
    "run",
    "run_scene",
    "scene",
]


@dataclass(frozen=True)
class Observation:
    """What the robot saw of one scene. ``T_world_box`` (4, 4): the detected box pose (the
    prior estimate when detection failed); ``pose`` the observation pose computed from it;
    ``view`` the wrist frame from there with the true masks. When the box was not detected,
    ``failure`` says why and ``view`` (from the prior's observation pose) serves only to count
    the visible parts; ``position_error`` (m) and ``rotation_error`` (rad) of the
    detected pose against the truth (modulo the rim's 180° symmetry)."""

    T_world_box: np.ndarray
    pose: ObservationPose
    view: WristView
    position_error: float
    rotation_error: float
    failure: str = ""


@dataclass(frozen=True)
class SceneOutcome:
    """One scene: its ``kind``, ``count`` of parts, ``visible`` parts, ``found`` of them,
    ``segments`` reported, ``false_positives``; ``time_s`` (wall) and ``cpu_s`` (this process's
    CPU time: the machine is shared) of segmentation + grasps; the executed ``ranked`` trial
    (and ``paper`` trial for pipes; None when no grasp existed, with ``no_grasp`` the reason);
    the box pose errors of the detection (m, rad of rotation; NaN when not detected)."""

    seed: int
    kind: str
    count: int
    visible: int
    found: int
    segments: int
    false_positives: int
    time_s: float
    cpu_s: float
    ranked: HoldTrial | None
    paper: HoldTrial | None
    no_grasp: str = ""
    box_position_error: float = float("nan")
    box_rotation_error: float = float("nan")


def scene(seed: int) -> tuple[str, int]:
    """Part kind and count of scene ``seed``."""
    kind = KINDS[seed % 3]
    rng = make_rng(seed)
    if kind == "pipe":
        return kind, int(rng.integers(1, MAX_PIPES + 1))
    return kind, int(rng.integers(1, showcase_insert(kind).slot_count + 1))


def prior_box_pose(T_world_box_true: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The box pose the robot believes before the wrist look: the truth shifted by up to
    ``PRIOR_POSITION_ERROR`` in x and y and turned by up to ``PRIOR_YAW_ERROR``."""
    dx, dy = rng.uniform(-PRIOR_POSITION_ERROR, PRIOR_POSITION_ERROR, 2)
    yaw = float(rng.uniform(-PRIOR_YAW_ERROR, PRIOR_YAW_ERROR))
    T = T_from_Rt(rot_z(yaw), np.zeros(3)) @ T_world_box_true
    T[:2, 3] += (dx, dy)
    return T


def _pose_error(T_est: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    flip = np.diag([-1.0, -1.0, 1.0])
    rot = min(
        rotation_angle(T_est[:3, :3], T_true[:3, :3]),
        rotation_angle(T_est[:3, :3] @ flip, T_true[:3, :3]),
    )
    return float(np.linalg.norm(T_est[:3, 3] - T_true[:3, 3])), rot


def observe(world: FreeGripperWorld, camera: WristCamera, rng: np.random.Generator) -> Observation:
    """Look from above the prior box estimate, detect the box in that wrist frame, move to the
    observation pose of the detected box and take the frame to segment."""
    r_prior, r_noise, r_det = spawn(rng, 3)
    depth_max = ROBOT.wrist_camera.depth_max_m
    prior = prior_box_pose(world.T_world_box, r_prior)
    look = detection_pose(prior, world.container, camera.info, depth_max)
    first = camera.capture(look.T_world_tcp, r_noise)
    det = detect_containers(first.frame, [world.container], DetectorParams(), r_det)
    if not det.ok:
        assert det.no_detection is not None
        why = f"container not detected: {det.no_detection.message}"
        pose = observation_pose(prior, world.container, camera.info, depth_max)
        view = camera.capture(pose.T_world_tcp, r_noise)
        return Observation(prior, pose, view, float("nan"), float("nan"), why)
    T_box = det.detections[0].T_world_box
    if T_box[:3, 0] @ prior[:3, 0] < 0:  # the rim's 180° symmetry: keep the prior's x
        T_box = T_box @ np.diag([-1.0, -1.0, 1.0, 1.0])
    pose = observation_pose(T_box, world.container, camera.info, depth_max)
    view = camera.capture(pose.T_world_tcp, r_noise)
    return Observation(T_box, pose, view, *_pose_error(T_box, world.T_world_box))


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = int(np.count_nonzero(a | b))
    return int(np.count_nonzero(a & b)) / union if union else 0.0


def score_segments(
    seg: SegmentationResult | None, masks: dict[str, np.ndarray]
) -> tuple[int, int, int, list[str | None]]:
    """(visible parts, found, false positives, true part of each segment or None); ``seg`` None:
    nothing was segmented."""
    visible = {b for b, m in masks.items() if np.count_nonzero(m) >= MIN_VISIBLE_PX}
    found: set[str] = set()
    fp = 0
    owners: list[str | None] = []
    for s in seg.segments if seg is not None else ():
        overlap = {b: int(np.count_nonzero(s.mask & m)) for b, m in masks.items()}
        best = max(overlap, key=lambda b: overlap[b]) if overlap else None
        owners.append(best if best is not None and overlap[best] > 0 else None)
        if best is not None and best in visible and _iou(s.mask, masks[best]) >= MIN_IOU:
            found.add(best)
        elif best is None or best in visible or overlap[best] == 0:
            fp += 1
    return len(visible), len(found & visible), fp, owners


def _true_grasp(world: FreeGripperWorld, g: Grasp, body: str) -> tuple[PartTruth, TrueGrasp]:
    """The simulator's handles for executing ``g`` on part ``body``."""
    part = world.part(body)
    grip_body = body
    if part.kind == "pipe":
        p = g.T_world_grasp[:3, 3]
        segs = pipe_of(world, body).segments
        grip_body = min(segs, key=lambda s: np.linalg.norm(world.T_world_body(s)[:3, 3] - p))
    point = (invert(world.T_world_body(grip_body)) @ np.append(g.T_world_grasp[:3, 3], 1.0))[:3]
    return part, TrueGrasp(g.T_world_grasp, g.width, g.label, grip_body, point)


def execute(world: FreeGripperWorld, g: Grasp, body: str | None, seed: int) -> HoldTrial | None:
    """Run ``g`` in ``world`` on the part ``body`` it was planned for (None: it is on no part)."""
    if body is None:
        return None
    part, tg = _true_grasp(world, g, body)
    return grasp_lift_hold(
        world, part, tg, 0.5 * (g.opening - g.width), hold_time=HOLD_TIME, seed=seed
    )


def run_scene(seed: int) -> SceneOutcome:
    """Build, observe, segment, grasp and execute scene ``seed``."""
    kind, count = scene(seed)
    world = FreeGripperWorld.build(kind, seed, count=count)
    with WristCamera(world) as camera:
        ob = observe(world, camera, make_rng(seed))
    if ob.failure:
        visible, *_ = score_segments(None, ob.view.masks)
        return SceneOutcome(
            seed, kind, count, visible, 0, 0, 0, float("nan"), float("nan"), None, None, ob.failure
        )
    frame, masks = ob.view.frame, ob.view.masks
    expected = SegmentKind.PIPE if kind == "pipe" else SegmentKind.SUPPORT
    insert = None if kind == "pipe" else showcase_insert(kind)
    t0, c0 = time.perf_counter(), time.process_time()
    seg = segment_content(frame, ob.T_world_box, world.container, expected, insert)
    plan: GraspResult = plan_grasps(seg, GRASPS)
    elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
    visible, found, fp, owners = score_segments(seg, masks)
    ranked = paper = None
    if plan.ok:
        g = plan.grasps[0]
        ranked = execute(world, g, owners[g.segment], seed)
    if kind == "pipe":
        rule = paper_grasp(seg, GRASPS)
        if rule.ok:
            fresh = FreeGripperWorld.build(kind, seed, count=count)
            place_tcp(fresh, ob.pose.T_world_tcp)
            paper = execute(fresh, rule.grasps[0], owners[rule.grasps[0].segment], seed)
    return SceneOutcome(
        seed,
        kind,
        count,
        visible,
        found,
        len(seg.segments),
        fp,
        elapsed,
        cpu,
        ranked,
        paper,
        "" if plan.ok else f"{plan.reason}: {plan.detail}",
        ob.position_error,
        ob.rotation_error,
    )


def _rate(trials: list[HoldTrial | None]) -> float:
    return sum(bool(t and t.held) for t in trials) / len(trials) if trials else float("nan")


def run(n: int | None, seed: int, console: Console) -> SuiteResult:
    """``n`` scenes (default 60: 20 of each kind; 5–9 min on one core of the shared 2-core
    machine), seeds seed … seed + n − 1."""
    n = n or 60
    warm = FreeGripperWorld.build("es1", seed, count=2)  # JIT warm-up, not timed or scored
    with WristCamera(warm) as camera:
        ob = observe(warm, camera, make_rng(seed))
    if not ob.failure:
        for kind in (SegmentKind.SUPPORT, SegmentKind.PIPE):
            plan_grasps(
                segment_content(ob.view.frame, ob.T_world_box, warm.container, kind), GRASPS
            )
    outcomes = []
    for k in range(n):
        o = run_scene(seed + k)
        outcomes.append(o)
        r = "-" if o.ranked is None else ("held" if o.ranked.held else o.ranked.failure.value)
        console.print(
            f"scene {o.seed} {o.kind}×{o.count}: found {o.found}/{o.visible}, "
            f"fp {o.false_positives}, {o.time_s * 1e3:.0f} ms, grasp {r} {o.no_grasp}"
        )
    visible = sum(o.visible for o in outcomes)
    found = sum(o.found for o in outcomes)
    tp_fp = found + sum(o.false_positives for o in outcomes)
    sup = [o for o in outcomes if o.kind != "pipe" and o.visible]
    pip = [o for o in outcomes if o.kind == "pipe" and o.visible]
    seen = [o for o in outcomes if np.isfinite(o.time_s)]  # the box was detected
    times = summary([o.time_s * 1e3 for o in seen])
    cpu = summary([o.cpu_s * 1e3 for o in seen])
    box_mm = summary([o.box_position_error * 1e3 for o in seen])
    box_deg = summary([np.rad2deg(o.box_rotation_error) for o in seen])
    metrics: dict[str, float | int] = {
        "segmentation_precision": found / tp_fp if tp_fp else float("nan"),
        "segmentation_recall": found / visible if visible else float("nan"),
        "support_grasp_success_rate": _rate([o.ranked for o in sup]),
        "pipe_grasp_success_rate": _rate([o.ranked for o in pip]),
        "pipe_grasp_success_rate_top1_unranked": _rate([o.paper for o in pip]),
        "time_ms_median": times["median"],
        "time_ms_p95": times["p95"],
        "time_ms_max": times["max"],
        "cpu_ms_median": cpu["median"],
        "cpu_ms_p95": cpu["p95"],
        "box_detected_rate": len(seen) / len(outcomes),
        "box_position_error_mm_median": box_mm["median"],
        "box_position_error_mm_max": box_mm["max"],
        "box_rotation_error_deg_median": box_deg["median"],
        "box_rotation_error_deg_max": box_deg["max"],
        "support_scenes": len(sup),
        "pipe_scenes": len(pip),
        "visible_parts": visible,
    }
    details: dict[str, object] = {
        "min_iou": MIN_IOU,
        "min_visible_px": MIN_VISIBLE_PX,
        "hold_s": HOLD_TIME,
        "scenes": [
            {
                "seed": o.seed,
                "kind": o.kind,
                "count": o.count,
                "visible": o.visible,
                "found": o.found,
                "false_positives": o.false_positives,
                "time_ms": o.time_s * 1e3,
                "cpu_ms": o.cpu_s * 1e3,
                "ranked": None if o.ranked is None else o.ranked.failure.value or "held",
                "paper": None if o.paper is None else o.paper.failure.value or "held",
                "no_grasp": o.no_grasp,
                "box_position_error_mm": o.box_position_error * 1e3,
                "box_rotation_error_deg": float(np.rad2deg(o.box_rotation_error)),
            }
            for o in outcomes
        ],
    }
    return SuiteResult("segmentation", n, seed, metrics, details)
