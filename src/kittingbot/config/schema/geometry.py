"""Planar geometry of the scenario checks: oriented rectangles in the world plane."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kittingbot.config.schema.fields import EPS, F64
from kittingbot.core.transforms import rot_z


@dataclass(frozen=True)
class PlanarRect:
    """An oriented rectangle in the world plane: centre (2,) m, yaw rad, half extents (2,) m."""

    centre: F64
    yaw: float
    half: F64

    @property
    def R(self) -> F64:
        """Rotation (2, 2) of the rectangle's axes in the world plane."""
        return rot_z(self.yaw)[:2, :2]

    def corners(self) -> F64:
        """Corners (4, 2) in m, counter-clockwise from (+x, +y)."""
        signs = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
        return self.centre + (signs * self.half) @ self.R.T

    def inflated(self, margin: float) -> PlanarRect:
        """The rectangle grown by ``margin`` m on every side."""
        return PlanarRect(self.centre, self.yaw, self.half + margin)

    def overhang(self, points: F64, margin: float = 0.0) -> float:
        """Largest distance in m by which ``points`` (n, 2) leave the rectangle shrunk by margin."""
        local = (np.atleast_2d(points) - self.centre) @ self.R
        return float(max(0.0, np.max(np.abs(local) - (self.half - margin))))

    def overlaps(self, other: PlanarRect) -> bool:
        """Whether the interiors intersect (separating-axis test; touching is no overlap)."""
        a, b = self.corners(), other.corners()
        for axis in np.vstack([self.R.T, other.R.T]):
            pa, pb = a @ axis, b @ axis
            if pa.max() <= pb.min() + EPS or pb.max() <= pa.min() + EPS:
                return False
        return True

    def hit_by_segment(self, p: F64, q: F64) -> bool:
        """Whether the segment p → q (each (2,) m) enters the interior (Liang–Barsky clipping)."""
        lp, lq = (np.stack([p, q]) - self.centre) @ self.R
        d = lq - lp
        t0, t1 = 0.0, 1.0
        for k in range(2):
            for num, den in ((lp[k] + self.half[k], -d[k]), (self.half[k] - lp[k], d[k])):
                if abs(den) < EPS:
                    if num <= EPS:
                        return False
                    continue
                t = num / den
                if den < 0:
                    t0 = max(t0, t)
                else:
                    t1 = min(t1, t)
        return t1 - t0 > EPS


def fmt_m(x: float) -> str:
    """A length for messages: two decimals and the unit."""
    return f"{x:.2f} m"
