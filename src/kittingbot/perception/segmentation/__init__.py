"""Part segmentation inside a detected container (paper §4.2), from one wrist RGB-D frame:
:func:`segment_content` (``segment``), the container's content (``content``), the hose pieces
of a pipe pile (``hose_pieces``), the height map of the content (``height_map``), settings
(``params``), records (``records``) and the numba kernels (``kernels``)."""

from kittingbot.perception.segmentation.content import extract_content
from kittingbot.perception.segmentation.height_map import HeightMap, height_map
from kittingbot.perception.segmentation.params import SegmentationParams
from kittingbot.perception.segmentation.records import (
    CentreLine,
    ContainerContent,
    Cylinder,
    PartSegment,
    SegmentationFailure,
    SegmentationResult,
    SegmentKind,
)
from kittingbot.perception.segmentation.segment import segment_content

__all__ = [
    "CentreLine",
    "ContainerContent",
    "Cylinder",
    "HeightMap",
    "PartSegment",
    "SegmentKind",
    "SegmentationFailure",
    "SegmentationParams",
    "SegmentationResult",
    "extract_content",
    "height_map",
    "segment_content",
]
