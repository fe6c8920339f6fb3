"""The container's content in a wrist frame: the points inside the inner walls, above the floor
and a slotted insert's blocks, as an organized cloud in the container frame."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from kittingbot.assets.containers import ContainerModel, SlotInsert
from kittingbot.core.records import RGBDFrame
from kittingbot.core.transforms import invert
from kittingbot.perception.segmentation.kernels import _content_kernel
from kittingbot.perception.segmentation.params import SegmentationParams

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]
B8 = NDArray[np.bool_]
I32 = NDArray[np.int32]


def _inner_bounds(
    container: ContainerModel, insert: SlotInsert | None, p: SegmentationParams
) -> tuple[F64, F64]:
    floor = container.floor_z + p.floor_margin
    if insert is not None:
        floor = container.floor_z + insert.height + p.insert_margin
    lo = np.array(
        [
            -container.inner_length / 2 + p.wall_margin,
            -container.inner_width / 2 + p.wall_margin,
            floor,
        ]
    )
    hi = np.array(
        [
            container.inner_length / 2 - p.wall_margin,
            container.inner_width / 2 - p.wall_margin,
            p.max_above_rim,
        ]
    )
    return lo, hi


def extract_content(
    frame: RGBDFrame,
    T_world_box: F64,
    container: ContainerModel,
    insert: SlotInsert | None = None,
    params: SegmentationParams | None = None,
) -> tuple[F32, B8, B8, float]:
    """Organized box-frame cloud (h, w, 3), content mask, finite-depth mask and the share of the
    box opening's pixels with finite depth."""
    p = params or SegmentationParams()
    T_box_cam = invert(T_world_box) @ frame.T_world_cam
    h, w = frame.depth.shape
    P = np.empty((h, w, 3), np.float32)
    content = np.empty((h, w), np.bool_)
    valid = np.empty((h, w), np.bool_)
    lo, hi = _inner_bounds(container, insert, p)
    opening = np.array([container.inner_length / 2, container.inner_width / 2])
    info = frame.info
    n_finite, n_open = _content_kernel(
        np.ascontiguousarray(frame.depth, dtype=np.float32),
        info.fx,
        info.fy,
        info.cx,
        info.cy,
        np.ascontiguousarray(T_box_cam[:3, :3]),
        np.ascontiguousarray(T_box_cam[:3, 3]),
        lo,
        hi,
        opening,
        P,
        content,
        valid,
    )
    frac = n_finite / n_open if n_open else 0.0
    return P, content, valid, float(frac)
