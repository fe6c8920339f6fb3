"""Perception: container detection and pose (§4.1; edges, lines, ICP and the rim of the
container model :class:`kittingbot.assets.containers.ContainerModel`), part segmentation and
grasps (§4.2). Variant recognition (§4.3) is :mod:`kittingbot.perception.variants`."""

from kittingbot.perception.container_model import (
    ModelCloud,
    from_wall,
    longest_rim_edge,
    model_cloud,
    rim_edges,
    rim_spacings_x,
    rim_spacings_y,
    shortest_rim_edge,
)
from kittingbot.perception.container_params import DetectorParams
from kittingbot.perception.containers import (
    ContainerDetection,
    ContainerDetectionResult,
    NoDetection,
    NoDetectionReason,
    detect_containers,
    overlay_image,
)
from kittingbot.perception.edges import EdgeKind, EdgeParams, EdgePoints, detect_edges
from kittingbot.perception.grasps import (
    Grasp,
    GraspParams,
    GraspResult,
    NoGraspReason,
    paper_grasp,
    plan_grasps,
)
from kittingbot.perception.icp import IcpResult, icp_point_to_point
from kittingbot.perception.lines import (
    Line3D,
    LineParams,
    LineSegment,
    SegmentParams,
    detect_lines,
    validate_segments,
)
from kittingbot.perception.observation import ObservationPose, observation_pose
from kittingbot.perception.segmentation import (
    PartSegment,
    SegmentationFailure,
    SegmentationParams,
    SegmentationResult,
    SegmentKind,
    segment_content,
)

__all__ = [
    "ContainerDetection",
    "ContainerDetectionResult",
    "DetectorParams",
    "EdgeKind",
    "EdgeParams",
    "EdgePoints",
    "Grasp",
    "GraspParams",
    "GraspResult",
    "IcpResult",
    "Line3D",
    "LineParams",
    "LineSegment",
    "ModelCloud",
    "NoDetection",
    "NoDetectionReason",
    "NoGraspReason",
    "ObservationPose",
    "PartSegment",
    "SegmentKind",
    "SegmentParams",
    "SegmentationFailure",
    "SegmentationParams",
    "SegmentationResult",
    "detect_containers",
    "detect_edges",
    "detect_lines",
    "from_wall",
    "icp_point_to_point",
    "longest_rim_edge",
    "model_cloud",
    "observation_pose",
    "overlay_image",
    "paper_grasp",
    "plan_grasps",
    "rim_edges",
    "rim_spacings_x",
    "rim_spacings_y",
    "segment_content",
    "shortest_rim_edge",
    "validate_segments",
]
