"""Part segmentation on analytic wrist frames: supports in slots, piled pipes, bad input.

Scenes are ray-cast here (cuboids via ``synthetic_rgbd.render``, hoses as dense sphere chains
along ``PIPE.centerline``) from the wrist camera at :func:`observation_pose`; the ground-truth
mask of an object is where its own depth is the scene's depth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from synthetic_rgbd import Cuboid, render

from kittingbot.assets.containers import SlotInsert, klt
from kittingbot.assets.parts.cad import ES1, ES2, PIPE, SupportSpec
from kittingbot.config.robot import load_robot
from kittingbot.core.records import RGBDFrame
from kittingbot.core.transforms import T_from_Rt, invert, rot_x, rot_z, se2_to_T
from kittingbot.perception.observation import T_TCP_WRIST_CAM, observation_pose
from kittingbot.perception.segmentation import (
    CentreLine,
    SegmentationFailure,
    SegmentationParams,
    SegmentKind,
    segment_content,
)
from kittingbot.perception.segmentation.hose_pieces import centre_line, fit_cylinders

WRIST = load_robot().wrist_camera

BOX = klt("RL-KLT 6147")
T_WORLD_BOX = se2_to_T(0.3, -0.1, 0.25, 0.78 + BOX.height)
INFO = WRIST.info
OBS = observation_pose(T_WORLD_BOX, BOX, INFO, WRIST.depth_max_m)
INSERT = SlotInsert(slot_count=6, pitch=0.08, slot_width=0.014, height=0.045)
GREY = np.array([0.5, 0.5, 0.5])


def _T(x: float, y: float, z: float, R: np.ndarray | None = None) -> np.ndarray:
    return T_from_Rt(np.eye(3) if R is None else R, np.array([x, y, z]))


def _cuboid(T_box_obj: np.ndarray, half: list[float] | np.ndarray) -> Cuboid:
    return Cuboid(T_WORLD_BOX @ T_box_obj, np.asarray(half, float), GREY)


def container_cuboids(insert: SlotInsert | None) -> list[Cuboid]:
    boxes = list(BOX.boxes()) + (list(insert.boxes(BOX)) if insert else [])
    return [_cuboid(_T(*b.center), b.half_size) for b in boxes]


def support_cuboids(spec: SupportSpec, T_box_part: np.ndarray) -> list[Cuboid]:
    """Plate, flange and bosses of a support as cuboids (holes and ribs left out)."""
    L, H, t = spec.plate_length / 2, spec.plate_height, spec.plate_thickness / 2
    fl, ft = spec.flange_length, spec.flange_thickness
    parts = [((0, 0, H / 2), (L, t, H / 2)), ((0, t + fl / 2, H - ft / 2), (L, fl / 2, ft / 2))]
    for b in spec.bosses:
        parts.append(
            ((b.x, -t - b.height / 2, b.z), (b.diameter / 2, b.height / 2, b.diameter / 2))
        )
    return [_cuboid(T_box_part @ _T(*c), h) for c, h in parts]


@dataclass(frozen=True)
class Spheres:
    """A hose as a chain of spheres: centres (n, 3) in world, radius in m."""

    centres: np.ndarray
    radius: float


def pipe_spheres(T_box_pipe: np.ndarray, spacing: float = 0.006) -> Spheres:
    c = PIPE.centerline(int(PIPE.length / spacing) + 1)
    return Spheres(
        c @ (T_WORLD_BOX @ T_box_pipe)[:3, :3].T + (T_WORLD_BOX @ T_box_pipe)[:3, 3],
        PIPE.outer_radius,
    )


def _render_spheres(s: Spheres, T_world_cam: np.ndarray) -> np.ndarray:
    T_cam_world = invert(T_world_cam)
    c = s.centres @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
    uv = INFO.project(c)
    pad = INFO.fx * s.radius / c[:, 2].min() + 2
    u0, v0 = np.maximum(np.floor(uv.min(axis=0) - pad).astype(int), 0)
    u1 = min(int(np.ceil(uv[:, 0].max() + pad)), INFO.width - 1)
    v1 = min(int(np.ceil(uv[:, 1].max() + pad)), INFO.height - 1)
    depth = np.full((INFO.height, INFO.width), np.inf)
    vv, uu = np.mgrid[v0 : v1 + 1, u0 : u1 + 1]
    d = np.stack([(uu - INFO.cx) / INFO.fx, (vv - INFO.cy) / INFO.fy, np.ones(uu.shape)], -1)
    d = d.reshape(-1, 3)
    best = np.full(len(d), np.inf)
    a = np.einsum("ij,ij->i", d, d)
    for k in range(0, len(c), 16):
        cc = c[k : k + 16]
        b = d @ cc.T  # (n, m) = d·c
        disc = b**2 - a[:, None] * (np.einsum("ij,ij->i", cc, cc) - s.radius**2)[None, :]
        with np.errstate(invalid="ignore"):
            t = np.where(disc >= 0, (b - np.sqrt(np.maximum(disc, 0))) / a[:, None], np.inf)
        best = np.minimum(best, np.where(t > 0, t, np.inf).min(axis=1))
    depth[v0 : v1 + 1, u0 : u1 + 1] = best.reshape(uu.shape)  # d has z = 1: t is the depth
    return depth


def render_scene(
    objects: list[list[Cuboid] | Spheres],
    background: list[Cuboid],
    rng: np.random.Generator | None = None,
    sigma: float = 0.0015,
    dropout: float = 0.05,
) -> tuple[RGBDFrame, list[np.ndarray]]:
    """Frame from the observation pose and the true visible mask of every object."""
    T = OBS.T_world_cam
    depths = []
    for obj in objects:
        if isinstance(obj, Spheres):
            depths.append(_render_spheres(obj, T))
        else:
            depths.append(np.nan_to_num(render(obj, INFO, T)[1].astype(float), nan=np.inf))
    color, bg = render(background, INFO, T)
    scene = np.minimum.reduce([np.nan_to_num(bg.astype(float), nan=np.inf), *depths])
    masks = [np.isfinite(d) & (d <= scene + 1e-9) for d in depths]
    z = np.where(np.isfinite(scene), scene, np.nan)
    if rng is not None:
        z = z + rng.normal(0.0, sigma, z.shape)
        z[rng.random(z.shape) < dropout] = np.nan
    return RGBDFrame(color, z.astype(np.float32), INFO, T, 0.0, "wrist_rgbd"), masks


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def support_scene(
    slots: tuple[int, ...], spec: SupportSpec = ES1, seed: int = 0
) -> tuple[RGBDFrame, list[np.ndarray], list[np.ndarray]]:
    rng = np.random.default_rng(seed)
    T_slots = INSERT.T_box_slots(BOX)
    poses = [T_slots[k] @ T_from_Rt(rot_x(rng.uniform(-0.04, 0.04)), np.zeros(3)) for k in slots]
    frame, masks = render_scene(
        [support_cuboids(spec, T) for T in poses], container_cuboids(INSERT), rng, dropout=0.2
    )
    return frame, masks, poses


def pipe_scene(seed: int = 0) -> tuple[RGBDFrame, list[np.ndarray], list[np.ndarray]]:
    """Three hoses: one alone, and one lying across another (which it cuts in two)."""
    r = PIPE.outer_radius
    z0 = BOX.floor_z + r
    poses = [
        _T(-0.12, 0.09, z0, rot_z(0.1)),
        _T(0.05, -0.07, z0, rot_z(-0.05)),
        _T(0.08, -0.02, z0 + 2 * r, rot_z(1.4)),
    ]
    frame, masks = render_scene(
        [pipe_spheres(T) for T in poses], container_cuboids(None), np.random.default_rng(seed)
    )
    return frame, masks, poses


def _match(segments, masks) -> list[float]:  # type: ignore[no-untyped-def]
    """Best IoU of every true mask over the segments."""
    return [max((iou(s.mask, m) for s in segments), default=0.0) for m in masks]


def test_observation_pose_looks_down_at_the_box_centre() -> None:
    T_cam = OBS.T_world_cam
    assert np.allclose(T_cam[:3, 2], [0, 0, -1])  # looking down
    assert np.allclose(T_cam[:2, 3], T_WORLD_BOX[:2, 3])  # above the centre
    assert np.allclose(T_cam[:3, 0], T_WORLD_BOX[:3, 0])  # image x along the box length
    assert np.allclose(OBS.T_world_tcp @ T_TCP_WRIST_CAM, T_cam)
    assert OBS.floor_distance <= WRIST.depth_max_m
    # With an unlimited range the whole inner rim is in the image.
    far = observation_pose(T_WORLD_BOX, BOX, INFO, depth_max=5.0)
    assert far.full_view and far.height_above_rim > OBS.height_above_rim
    hx, hy = BOX.inner_length / 2, BOX.inner_width / 2
    rim = np.array([[sx * hx, sy * hy, 0.0, 1.0] for sx in (-1, 1) for sy in (-1, 1)])
    p_cam = (invert(far.T_world_cam) @ T_WORLD_BOX @ rim.T).T[:, :3]
    uv = INFO.project(p_cam)
    assert np.all((uv >= 0) & (uv <= [INFO.width - 1, INFO.height - 1]))


def test_supports_are_found_one_segment_each() -> None:
    frame, masks, poses = support_scene((0, 2, 3, 5))
    res = segment_content(frame, T_WORLD_BOX, BOX, SegmentKind.SUPPORT, INSERT)
    assert res.ok and len(res.segments) == 4 and not res.unknown
    assert min(_match(res.segments, masks)) > 0.9  # masks grown back over dropouts and edges
    for s in res.segments:
        assert s.kind is SegmentKind.SUPPORT
        # the long axis runs along the slot (container y) and the centroid lies on a slot
        long_box = T_WORLD_BOX[:3, :3].T @ s.axes_world[:, 0]
        assert abs(long_box[1]) > np.cos(np.deg2rad(5))
        d = [np.linalg.norm(s.centroid_world[:2] - (T_WORLD_BOX @ T)[:2, 3]) for T in poses]
        assert min(d) < 0.03


def test_pipes_are_separated_and_an_occluded_hose_is_joined() -> None:
    frame, masks, _ = pipe_scene()
    res = segment_content(frame, T_WORLD_BOX, BOX, SegmentKind.PIPE)
    assert res.ok and len(res.segments) == 3
    assert min(_match(res.segments, masks)) > 0.9  # creases between hoses given back
    assert res.segments[0].top_z_box > res.segments[1].top_z_box  # highest first
    top = res.segments[0]
    assert top.centre_line is not None and top.cylinders
    # the top hose's axis lies one radius below its top surface, 2 radii above the lower one
    assert np.median(top.centre_line.points_box[:, 2]) == pytest.approx(
        BOX.floor_z + 3 * PIPE.outer_radius, abs=0.004
    )


def test_a_short_visible_piece_of_a_hidden_hose_is_a_fragment_not_a_part() -> None:
    # hose 1 lies under a board except for its last 6 cm: that end could belong to any hose
    r = PIPE.outer_radius
    z0 = BOX.floor_z + r
    poses = [_T(0.0, 0.09, z0), _T(0.0, -0.07, z0)]
    board = [_cuboid(_T(-0.045, -0.07, z0 + r + 0.02), [0.16, 0.06, 0.003])]
    frame, masks = render_scene(
        [*(pipe_spheres(T) for T in poses), board],
        container_cuboids(None),
        np.random.default_rng(2),
    )
    res = segment_content(frame, T_WORLD_BOX, BOX, SegmentKind.PIPE)
    assert res.ok and len(res.segments) == 1
    assert iou(res.segments[0].mask, masks[0]) > 0.9
    end = [u for u in res.unknown if iou(u.mask, masks[1]) > 0.5]
    assert len(end) == 1 and "fragment" in end[0].reason
    # without the length limit the fragment would be reported as a hose
    keep = segment_content(
        frame, T_WORLD_BOX, BOX, SegmentKind.PIPE, params=SegmentationParams(pipe_min_length=0.0)
    )
    assert max(iou(sg.mask, masks[1]) for sg in keep.segments) > 0.5


def test_centre_line_and_cylinders_of_known_shapes() -> None:
    rng = np.random.default_rng(1)
    # top half of a straight hose along x at axis height 0.05
    s = rng.uniform(-0.15, 0.15, 4000)
    phi = rng.uniform(0.2, np.pi - 0.2, 4000)
    r = PIPE.outer_radius
    pts = np.column_stack([s, r * np.cos(phi), 0.05 + r * np.sin(phi)])
    axes = np.eye(3)
    line = centre_line(pts, axes, pts.mean(axis=0), SegmentationParams())
    assert np.allclose(line.points_box[:, 1], 0.0, atol=0.005)
    assert np.allclose(line.points_box[:, 2], 0.05, atol=0.002)
    assert np.median(line.width) == pytest.approx(2 * r * np.cos(0.2), abs=0.004)
    assert len(fit_cylinders(line, 0.006)) == 1
    # an L-shaped centre line splits into two pieces at the corner
    q = np.array(
        [[x, 0.0, 0.0] for x in np.linspace(0, 0.1, 6)]
        + [[0.1, y, 0.0] for y in np.linspace(0.02, 0.1, 5)]
    )
    L = CentreLine(q, np.zeros(len(q)), np.zeros(len(q)), np.zeros(len(q)))
    pieces = fit_cylinders(L, 0.006)
    assert len(pieces) == 2 and np.allclose(pieces[0][1], [0.1, 0.0, 0.0])


def test_empty_box_no_depth_and_unknown_objects_are_typed_failures() -> None:
    frame, _ = render_scene([], container_cuboids(None), np.random.default_rng(0))
    res = segment_content(frame, T_WORLD_BOX, BOX, SegmentKind.PIPE)
    assert not res.ok and res.failure is SegmentationFailure.EMPTY_CONTAINER
    blind = RGBDFrame(frame.color, np.full_like(frame.depth, np.nan), INFO, frame.T_world_cam, 0.0)
    res = segment_content(blind, T_WORLD_BOX, BOX, SegmentKind.SUPPORT, INSERT)
    assert res.failure is SegmentationFailure.NO_VALID_DEPTH
    cube = [_cuboid(_T(0.0, 0.0, BOX.floor_z + 0.04), [0.04, 0.04, 0.04])]
    frame, _ = render_scene([cube], container_cuboids(None), np.random.default_rng(0))
    for kind in (SegmentKind.PIPE, SegmentKind.SUPPORT):
        res = segment_content(frame, T_WORLD_BOX, BOX, kind)
        assert res.failure is SegmentationFailure.ONLY_UNKNOWN
        assert len(res.unknown) == 1 and res.unknown[0].reason
    res = segment_content(frame, np.full((4, 4), np.nan), BOX, SegmentKind.PIPE)
    assert res.failure is SegmentationFailure.INVALID_INPUT


def test_es2_support_is_a_support() -> None:
    frame, masks, _ = support_scene((1, 4), ES2, seed=3)
    res = segment_content(frame, T_WORLD_BOX, BOX, SegmentKind.SUPPORT, INSERT)
    assert len(res.segments) == 2 and min(_match(res.segments, masks)) > 0.8
    top_section = ES2.plate_thickness + ES2.flange_length
    assert top_section - 0.008 < res.segments[0].extent[1] < top_section + ES2.bosses[0].height
