"""Physical numbers the scenario checks rely on, each with its source: KLT sizes, a person's size
and reach (the robot's numbers are its description's, ``kittingbot.config.robot``)."""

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

WORKER_RADIUS_M = 0.25
"""Radius of a walking person's footprint in m (assumption: shoulder width about 0.5 m)."""
WORKER_REACH_M = 1.0
"""Largest horizontal distance in m from a person's standing point to the centre of the container
they reach into (assumption: arm about 0.7 m plus leaning over the table edge)."""
