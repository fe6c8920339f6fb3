"""Navigation of the omnidirectional base: mapping, localization, planning, control, docking.

Pure numpy/numba; never imports mujoco. Records are in :mod:`kittingbot.navigation.records`.
"""

from kittingbot.navigation.costmap import (
    Costmap,
    CostmapParams,
    build_costmap,
    footprint_collides,
    with_obstacle_points,
)
from kittingbot.navigation.docking import (
    DockingController,
    DockingParams,
    DockingStep,
    corner_circles,
    match_segments,
    pose_at_edge,
    raycast_circles,
    raycast_segments,
    segments_from_boxes,
    staging_pose,
)
from kittingbot.navigation.global_planner import PlannerParams, plan
from kittingbot.navigation.grid import (
    LogOddsMapper,
    LogOddsParams,
    downsample,
    mark_boxes,
    raycast,
)
from kittingbot.navigation.local_planner import LocalPlanner, LocalPlannerParams
from kittingbot.navigation.localization import (
    LikelihoodField,
    Localizer,
    LocalizerParams,
    ScanMatch,
    build_likelihood_field,
    match_scan,
)
from kittingbot.navigation.map_io import load_map, save_map
from kittingbot.navigation.mapping import OnlineMapper
from kittingbot.navigation.navigator import (
    Navigator,
    NavigatorParams,
    NavState,
    NavStep,
    keepout_outline,
    points_near_base,
)
from kittingbot.navigation.picking import PickingPose, picking_pose, picking_poses
from kittingbot.navigation.records import (
    BaseCommand,
    CommandMode,
    Footprint,
    LocalizationEstimate,
    MotionLimits,
    OccupancyGrid,
    Path2D,
    PathPlanResult,
    PathPlanStatus,
)
from kittingbot.navigation.scenario_map import ScenarioMap, build_scenario_map
from kittingbot.navigation.tracking import MovingObstacles, TrackerParams

__all__ = [
    "BaseCommand",
    "CommandMode",
    "Costmap",
    "CostmapParams",
    "DockingController",
    "DockingParams",
    "DockingStep",
    "Footprint",
    "LikelihoodField",
    "LocalPlanner",
    "LocalPlannerParams",
    "LocalizationEstimate",
    "Localizer",
    "LocalizerParams",
    "LogOddsMapper",
    "LogOddsParams",
    "MotionLimits",
    "MovingObstacles",
    "NavState",
    "NavStep",
    "Navigator",
    "NavigatorParams",
    "OccupancyGrid",
    "OnlineMapper",
    "Path2D",
    "PathPlanResult",
    "PathPlanStatus",
    "PickingPose",
    "PlannerParams",
    "ScanMatch",
    "ScenarioMap",
    "TrackerParams",
    "build_costmap",
    "build_likelihood_field",
    "build_scenario_map",
    "corner_circles",
    "downsample",
    "footprint_collides",
    "keepout_outline",
    "load_map",
    "mark_boxes",
    "match_scan",
    "match_segments",
    "picking_pose",
    "picking_poses",
    "plan",
    "points_near_base",
    "pose_at_edge",
    "raycast",
    "raycast_circles",
    "raycast_segments",
    "save_map",
    "segments_from_boxes",
    "staging_pose",
    "with_obstacle_points",
]
