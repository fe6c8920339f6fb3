"""Physical numbers the scenario checks rely on, each with its source: KLT sizes, the robot's
joint ranges and footprint, a person's size and reach."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

_KLT_FOOTPRINTS_MM: Mapping[str, tuple[tuple[float, float], tuple[float, float]]] = {
    # nominal size digit → (outer L × W, inner L × W) in mm: VDA KLT table of REFERENCE.md
    "3": ((297.0, 198.0), (243.0, 162.0)),
    "4": ((396.0, 297.0), (346.0, 265.0)),
    "6": ((594.0, 396.0), (544.0, 364.0)),
}
_KLT_HEIGHTS_MM = (147.0, 213.0, 280.0)  # normal, 213 mm, high: REFERENCE.md


@dataclass(frozen=True)
class KltSize:
    """Dimensions of one KLT model in m: ``outer_m`` (length, width, height), ``inner_m`` (L, W)."""

    outer_m: tuple[float, float, float]
    inner_m: tuple[float, float]


KLT_MODELS: Mapping[str, KltSize] = {
    f"RL-KLT {digit}{height:.0f}": KltSize(
        outer_m=(outer[0] / 1000.0, outer[1] / 1000.0, height / 1000.0),
        inner_m=(inner[0] / 1000.0, inner[1] / 1000.0),
    )
    for digit, (outer, inner) in _KLT_FOOTPRINTS_MM.items()
    for height in _KLT_HEIGHTS_MM
}
"""Known KLT models (names follow REFERENCE.md: RL-KLT 3147 = 300 × 200 × 147 mm). The geometry of
``kittingbot.assets.containers`` must use the same names and outer dimensions."""
KLT_NAMES: tuple[str, ...] = tuple(KLT_MODELS)

IIWA_JOINT_LIMITS_DEG: tuple[float, ...] = (170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0)
"""Symmetric joint ranges A1…A7 of the LBR iiwa 14 R820 (datasheet, REFERENCE.md)."""
ARM_HOME_DEG: tuple[float, float, float, float, float, float, float] = (
    0.0,
    0.0,
    0.0,
    -90.0,
    0.0,
    90.0,
    0.0,
)
"""Default arm configuration: the ``home`` keyframe of MuJoCo Menagerie's ``kuka_iiwa_14``
(upper arm up, forearm level, flange pointing down)."""
ROBOT_FOOTPRINT_M: tuple[float, float] = (1.08, 0.63)
"""KMR iiwa base footprint (length, width) in m, as ``kittingbot.assets.robot.BASE_FOOTPRINT``."""
PTU_PAN_LIMIT_DEG = 170.0
PTU_TILT_RANGE_DEG: tuple[float, float] = (-30.0, 90.0)
"""Pan ±170°, tilt −30…+90° (positive looks down), as ``kittingbot.assets.robot.PTU_LIMITS``."""
WORKER_RADIUS_M = 0.25
"""Radius of a walking person's footprint in m (assumption: shoulder width about 0.5 m)."""
WORKER_REACH_M = 1.0
"""Largest horizontal distance in m from a person's standing point to the centre of the container
they reach into (assumption: arm about 0.7 m plus leaning over the table edge)."""
