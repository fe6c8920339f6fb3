"""What the skills report to the mission's :class:`~kittingbot.core.events.EventSink`: their
perception results as the sink's plain events."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from kittingbot.assets.containers import ContainerModel
from kittingbot.core.events import (
    ContainersDetected,
    ContainerSeen,
    ContentSegmented,
    GraspSeen,
    PartSeen,
)
from kittingbot.perception.containers import ContainerDetectionResult
from kittingbot.perception.grasps import Grasp
from kittingbot.perception.segmentation import SegmentationResult


def containers_detected(
    stamp: float, res: ContainerDetectionResult, model: ContainerModel
) -> ContainersDetected:
    """The detections of one frame of containers of ``model``."""
    size = np.array([model.outer_length, model.outer_width, model.height])
    return ContainersDetected(
        stamp,
        tuple(
            ContainerSeen(d.model_name, d.T_world_box, size, d.confidence) for d in res.detections
        ),
    )


def content_segmented(
    stamp: float, seg: SegmentationResult, grasps: Sequence[Grasp]
) -> ContentSegmented:
    """The parts of one view (recognised ones, then unknown clusters) and the grasps kept."""
    parts = tuple(PartSeen(s.kind.value, s.points_world) for s in (*seg.segments, *seg.unknown))
    return ContentSegmented(
        stamp, parts, tuple(GraspSeen(g.T_world_grasp, g.score, g.width) for g in grasps)
    )
