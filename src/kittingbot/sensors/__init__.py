"""Sensor models (numpy/numba, no MuJoCo): clean simulator data in, realistic sensor data out.

RGB-D cameras (:mod:`.depth_noise`), planar laser scanners (:mod:`.laser`), Mecanum wheel
odometry (:mod:`.odometry`), joint encoders (:mod:`.encoders`); a robot description names the
model of each of its sensors (``camera_model``, ``laser_model``, ``odometry_model``,
``encoder_model``). Every stochastic call takes an ``np.random.Generator``; each model has a
clean preset under which it is the identity.
"""

from kittingbot.sensors.depth_noise import (
    CLEAN_CAMERA,
    PTSS_CAMERA,
    WRIST_CAMERA,
    CameraNoiseParams,
    ColorNoiseParams,
    DepthNoiseParams,
    Material,
    MaterialResponse,
    corrupt_color,
    corrupt_depth,
    corrupt_frame,
    corrupt_rgbd,
    surface_geometry,
)
from kittingbot.sensors.encoders import (
    CLEAN_ENCODER,
    GRIPPER_ENCODER,
    IIWA_ENCODER,
    PTU_ENCODER,
    EncoderModel,
    EncoderParams,
)
from kittingbot.sensors.laser import (
    CLEAN_LASER,
    SICK_S300,
    LaserParams,
    beam_angles,
    beam_directions_laser,
    corrupt_scan,
    reflectivity_from_material,
)
from kittingbot.sensors.odometry import (
    CLEAN_ODOMETRY,
    KMP200_ODOMETRY,
    OdometryModel,
    OdometryParams,
    integrate_se2,
)

__all__ = [
    "CLEAN_CAMERA",
    "CLEAN_ENCODER",
    "CLEAN_LASER",
    "CLEAN_ODOMETRY",
    "GRIPPER_ENCODER",
    "IIWA_ENCODER",
    "KMP200_ODOMETRY",
    "PTSS_CAMERA",
    "PTU_ENCODER",
    "SICK_S300",
    "WRIST_CAMERA",
    "CameraNoiseParams",
    "ColorNoiseParams",
    "DepthNoiseParams",
    "EncoderModel",
    "EncoderParams",
    "LaserParams",
    "Material",
    "MaterialResponse",
    "OdometryModel",
    "OdometryParams",
    "beam_angles",
    "beam_directions_laser",
    "corrupt_color",
    "corrupt_depth",
    "corrupt_frame",
    "corrupt_rgbd",
    "corrupt_scan",
    "integrate_se2",
    "reflectivity_from_material",
    "surface_geometry",
]
