"""The planning robot model: records, MJCF/URDF/SRDF loaders and collision spheres.

``load_mjcf`` / ``load_urdf`` read any serial arm (mesh collision geometry becomes covering
spheres, fitted once and cached); ``with_collision_pairs`` chooses the self-collision pairs.
"""

from kittingbot.planning.primitives import (
    PRIM_BOX,
    PRIM_CAPSULE,
    PRIM_CYLINDER,
    PRIM_HALFSPACE,
    PRIM_SPHERE,
    Primitives,
)
from kittingbot.planning.robot_model.mesh_spheres import MeshSphereParams, fit_mesh_spheres
from kittingbot.planning.robot_model.mjcf import load_mjcf, site_pose
from kittingbot.planning.robot_model.model import HINGE, SLIDE, JointLimits, RobotModel
from kittingbot.planning.robot_model.self_collision import with_collision_pairs
from kittingbot.planning.robot_model.spheres import spheres_along, spheres_from_primitive
from kittingbot.planning.robot_model.srdf import read_disabled_pairs
from kittingbot.planning.robot_model.urdf import load_urdf

__all__ = [
    "HINGE",
    "PRIM_BOX",
    "PRIM_CAPSULE",
    "PRIM_CYLINDER",
    "PRIM_HALFSPACE",
    "PRIM_SPHERE",
    "SLIDE",
    "JointLimits",
    "MeshSphereParams",
    "Primitives",
    "RobotModel",
    "fit_mesh_spheres",
    "load_mjcf",
    "load_urdf",
    "read_disabled_pairs",
    "site_pose",
    "spheres_along",
    "spheres_from_primitive",
    "with_collision_pairs",
]
