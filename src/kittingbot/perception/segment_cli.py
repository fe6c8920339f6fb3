"""``kittingbot segment``: a container's content in one RGB-D frame — the container detected as by
``detect-container`` (the best detection), its parts of one kind segmented and their grasps
ranked. Prints the container, every segment (kind, points, centroid, extent; clusters that fit
no part with the reason) and every grasp, and writes the frame with the segments tinted to
``out_dir``. Grasps are for the default robot's gripper. Exit code 0 with at least one part, 1
with none (the reason printed), 2 on bad input (one sentence).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from rich.console import Console

from kittingbot.assets.containers import klt
from kittingbot.config.robot import load_robot
from kittingbot.core.errors import InputError
from kittingbot.core.records import RGBDFrame
from kittingbot.perception.container_params import DetectorParams
from kittingbot.perception.containers import detect_containers
from kittingbot.perception.detect_cli import container_from_size
from kittingbot.perception.grasps import GraspParams, plan_grasps
from kittingbot.perception.segmentation import PartSegment, SegmentKind, segment_content

OVERLAY_NAME = "segments_overlay.png"
_TINTS = ((230, 25, 25), (25, 150, 230), (240, 190, 25), (75, 200, 75), (180, 75, 230))


def _v(p: np.ndarray) -> str:
    return "(" + ", ".join(f"{x:.4f}" for x in p) + ")"


def _describe(k: int, s: PartSegment, where: str) -> str:
    text = (
        f"{where} {k + 1}: {s.kind.value}, {s.points_world.shape[0]} points, centroid "
        f"{_v(s.centroid_world)} m, extent {_v(s.extent)} m"
    )
    return f"{text} ({s.reason})" if s.reason else text


def segment_frame(
    frame: RGBDFrame,
    model_name: str | None,
    size: Sequence[float] | None,
    kind: str,
    in_world: bool,
    out_dir: Path,
    console: Console,
    seed: int = 0,
) -> int:
    """Detect the container (a built-in ``model_name`` or an outer ``size``), segment its parts
    of ``kind`` ("support" or "pipe") and rank their grasps; print them — in the world if
    ``in_world``, else in the camera's optical frame — and write the overlay; the exit code."""
    try:
        if (model_name is None) == (size is None):
            raise InputError("give either a container model name or a size L,W,H")
        if kind not in (SegmentKind.SUPPORT.value, SegmentKind.PIPE.value):
            raise InputError(f"part kind {kind!r}: use 'support' or 'pipe'")
        model = klt(model_name) if model_name is not None else container_from_size(size or ())
    except InputError as e:
        console.print(f"error: {e}", markup=False)
        return 2
    cv2.setNumThreads(1)
    where = "world" if in_world else "camera optical frame"
    res = detect_containers(frame, [model], DetectorParams(), np.random.default_rng(seed))
    if not res.ok:
        assert res.no_detection is not None
        console.print(f"no container: {res.no_detection.message}", markup=False)
        return 1
    det = res.detections[0]
    console.print(
        f"container: {det.model_name}, confidence {det.confidence:.2f}, rim centre "
        f"{_v(det.T_world_box[:3, 3])} m in the {where}",
        markup=False,
    )
    seg = segment_content(frame, det.T_world_box, model, SegmentKind(kind))
    grasps = plan_grasps(seg, GraspParams(stroke=load_robot().gripper.stroke_m))
    for k, s in enumerate(seg.segments):
        console.print(_describe(k, s, "part"), markup=False)
    for k, s in enumerate(seg.unknown):
        console.print(_describe(k, s, "not a part"), markup=False)
    for k, g in enumerate(grasps.grasps):
        console.print(
            f"grasp {k + 1}: part {g.segment + 1}, score {g.score:.3f}, TCP "
            f"{_v(g.T_world_grasp[:3, 3])} m, width {g.width * 1e3:.1f} mm",
            markup=False,
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    overlay = frame.color.astype(np.float64)
    for k, s in enumerate((*seg.segments, *seg.unknown)):
        tint = np.array(_TINTS[k % len(_TINTS)] if k < len(seg.segments) else (128, 128, 128))
        overlay[s.mask] = 0.4 * overlay[s.mask] + 0.6 * tint
    path = out_dir / OVERLAY_NAME
    cv2.imwrite(str(path), cv2.cvtColor(overlay.astype(np.uint8), cv2.COLOR_RGB2BGR))
    if not seg.ok:
        console.print(f"no {kind}: {seg.detail}", markup=False)
    console.print(f"wrote {path}", markup=False)
    return 0 if seg.ok else 1
