"""Records of part segmentation: part kinds, segments with their fitted cylinders, the container's
content, and the result with its failure reasons (frames: ``box`` the container frame, world)."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from kittingbot.assets.containers import ContainerModel, SlotInsert

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]
B8 = NDArray[np.bool_]
I32 = NDArray[np.int32]


class SegmentKind(StrEnum):
    """What a segment is: the container's part kind, or not a part at all."""

    SUPPORT = "support"
    PIPE = "pipe"
    UNKNOWN = "unknown"


class SegmentationFailure(StrEnum):
    """Why a view gave no part segment."""

    INVALID_INPUT = "invalid_input"
    NO_VALID_DEPTH = "no_valid_depth"
    EMPTY_CONTAINER = "empty_container"
    ONLY_UNKNOWN = "only_unknown"


@dataclass(frozen=True)
class CentreLine:
    """A pipe's fitted centre line in the box frame.

    ``points_box`` (n, 3) m: hose axis at bin centres, in order along the principal axis;
    ``s`` (n,) arc length from the first point (m); ``width`` (n,) m: visible width across the
    line per bin; ``curvature`` (n,) 1/m: turn rate of the heading in the box's xy plane.
    """

    points_box: F64
    s: F64
    width: F64
    curvature: F64

    @property
    def length(self) -> float:
        """Arc length (m) of the visible centre line."""
        return float(self.s[-1]) if self.s.size else 0.0


@dataclass(frozen=True)
class Cylinder:
    """A straight piece of a pipe: axis from ``p0_world`` to ``p1_world`` (3,) m, ``radius`` m."""

    p0_world: F64
    p1_world: F64
    radius: float

    @property
    def centroid_world(self) -> F64:
        """Axis midpoint (3,) in world, m."""
        out: F64 = 0.5 * (self.p0_world + self.p1_world)
        return out

    @property
    def length(self) -> float:
        """Axis length in m."""
        return float(np.linalg.norm(self.p1_world - self.p0_world))


@dataclass(frozen=True)
class PartSegment:
    """One segmented part.

    ``kind``: what it was recognised as (``UNKNOWN``: its geometry fits no part of the box's
    kind; ``reason`` says why). ``points_world``/``points_box`` (n, 3) m: its content points.
    ``mask`` (h, w) bool: its pixels in the frame (holes without depth closed). ``centroid_world``
    (3,) m; ``axes_world`` (3, 3): principal axes as columns, largest variance first, of the
    points' horizontal spread (columns 0, 1 horizontal in the box frame, 2 = box z);
    ``extent`` (3,) m: robust extent along those axes. ``top_z_box`` (m): height of its top
    surface in the box frame (see ``SegmentationParams.top_band``).
    ``centre_line``/``cylinders``: pipes only.
    """

    kind: SegmentKind
    points_world: F64
    points_box: F64
    mask: B8
    centroid_world: F64
    axes_world: F64
    extent: F64
    top_z_box: float
    centre_line: CentreLine | None = None
    cylinders: tuple[Cylinder, ...] = ()
    reason: str = ""


@dataclass(frozen=True)
class ContainerContent:
    """The extracted content of a container as an organized cloud.

    ``points_box`` (h, w, 3) float32 m in the box frame (meaningful where ``valid``; smoothed
    for pipes); ``content`` (h, w) bool: pixels whose point lies inside the inner volume (flying
    pixels removed); ``valid`` (h, w):
    finite depth; ``labels`` (h, w) int32: cluster id per content pixel (−1 elsewhere) of the
    clusters kept (at least ``min_points``), before the pieces of one hose are joined.
    """

    points_box: F32
    content: B8
    valid: B8
    labels: I32


@dataclass(frozen=True)
class SegmentationResult:
    """Segments of one view: ``segments`` (parts of the expected kind, highest first) and
    ``unknown`` (clusters that fit no part). ``failure`` is set when there is no part segment
    (``detail`` explains). ``T_world_box`` (4, 4), ``container``, ``insert`` as given;
    ``time_s`` wall time of the segmentation."""

    segments: tuple[PartSegment, ...]
    unknown: tuple[PartSegment, ...]
    content: ContainerContent | None
    T_world_box: F64
    container: ContainerModel
    insert: SlotInsert | None
    expected: SegmentKind
    failure: SegmentationFailure | None = None
    detail: str = ""
    time_s: float = 0.0
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """At least one part segment."""
        return self.failure is None
