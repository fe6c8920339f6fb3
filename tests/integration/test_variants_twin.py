"""Variant recognition on twin renders: the render pipeline and the shipped weights."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from kittingbot.apps.variant_data import CLASSES, RenderJob, render_job
from kittingbot.assets.parts.cad import SupportSpec, support_mesh
from kittingbot.bench.recognition_suite import distractor_specs
from kittingbot.core.transforms import invert
from kittingbot.perception.variants.crop import CropParams, tcp_pixel
from kittingbot.perception.variants.data import Purpose, view_rng
from kittingbot.perception.variants.infer import UNKNOWN, recognize, shipped_recognizer
from kittingbot.perception.variants.shape import measure_part
from kittingbot.sim.outlier_shapes import (
    OutlierShape,
    Solid,
    exposure_specs,
    family,
    like_a_support,
    outlier_mesh,
)
from kittingbot.sim.variant_renders import (
    BORDER_PX,
    FIELD_M,
    WIDE_FIELD_M,
    WIDE_WINDOW_PX,
    WINDOW_PX,
    VariantScene,
    VariantView,
    sample_view,
)

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def scene() -> Iterator[VariantScene]:
    s = VariantScene()
    yield s
    s.close()


def test_scene_places_the_part_at_its_grasp(scene: VariantScene) -> None:
    """The TCP reported by the scene is the commanded one, the part sits at its grasp in the
    TCP frame, and the TCP projects near the window centre (the PTSS aims at it)."""
    rng = np.random.default_rng(4)
    for shape in ("es1", "es2", "pipe"):
        v = sample_view(shape, rng)
        view = scene.render(v, rng, noisy=False)
        np.testing.assert_allclose(view.T_world_tcp, v.T_world_tcp, atol=1e-9)
        T_world_part = scene.data.body(f"shape_{shape}").xpos
        np.testing.assert_allclose(T_world_part, (v.T_world_tcp @ v.T_tcp_part)[:3, 3], atol=1e-9)
        uv, z = tcp_pixel(view.frame, view.T_world_tcp)
        assert 0.6 - 0.05 < z < 1.5 + 0.05
        # the rendered window is centred on the TCP's pixel and spans FIELD_M at its depth
        # (near views, whose field would not fit, render the whole WINDOW_PX window)
        info = view.frame.info
        assert info.width == info.height == view.frame.depth.shape[0] <= WINDOW_PX
        if info.width < WINDOW_PX:
            np.testing.assert_allclose(uv, (info.width - 1) / 2, atol=0.5 + 1e-9)
            border = (2 * BORDER_PX + 3) * z / info.fx
            assert info.width * z / info.fx == pytest.approx(FIELD_M, abs=border)
        # the gripper is in front of the camera near the TCP: depth there within 0.15 m of it
        u, r = round(uv[0]), round(uv[1])
        patch = view.frame.depth[r - 15 : r + 16, u - 15 : u + 16]
        assert np.nanmin(np.abs(patch - z)) < 0.15


def test_sub_window_is_the_full_image_cropped(scene: VariantScene) -> None:
    """A view's sub-window render has the same clean depth as the same pixels of the full
    ``WINDOW_PX`` window (the pinhole sub-image is exact), at near and far distances."""
    rng = np.random.default_rng(8)
    full_info = scene.info
    checked = 0
    for shape in ("es1", "es2", "pipe", "es1", "es2"):
        v = sample_view(shape, rng)
        sub = scene.render(v, rng, noisy=False).frame
        if sub.info.width == full_info.width:
            continue  # near views render the whole window
        checked += 1
        scene._set_window(full_info)
        full = scene._renderer.depth_ids(scene.data, scene.CAMERA, full_info.width)[0]
        u0 = round(full_info.cx - sub.info.cx)
        v0 = round(full_info.cy - sub.info.cy)
        h, w = full.shape
        rows = slice(max(v0, 0), min(v0 + sub.info.height, h))
        cols = slice(max(u0, 0), min(u0 + sub.info.width, w))
        ref = full[rows, cols]
        got = sub.depth[rows.start - v0 : rows.stop - v0, cols.start - u0 : cols.stop - u0]
        assert ref.size > 0.8 * sub.depth.size
        np.testing.assert_array_equal(np.isfinite(got), np.isfinite(ref))
        np.testing.assert_allclose(got, ref, atol=1e-5, equal_nan=True)
        assert np.isfinite(got).mean() > 0.05  # the part and the gripper are in view
    assert checked >= 3


def test_exposure_shapes_are_solid_and_not_supports() -> None:
    """Training outliers: seeded, watertight, none within the supports' envelope, of all
    families, and of another generator than the benchmark's distractors (mutants keep a
    support's hole pattern or re-draw it; the distractors have no bosses)."""
    specs = exposure_specs(60, np.random.default_rng(3))
    again = exposure_specs(60, np.random.default_rng(3))
    assert specs == again and len({s.code for s in specs}) == 60
    mutants = [s for s in specs if isinstance(s, SupportSpec) and family(s) == "mutant"]
    shapes = [s for s in specs if isinstance(s, OutlierShape)]
    assert 5 <= len(mutants) <= 30
    assert {family(s) for s in exposure_specs(400, np.random.default_rng(4))} == {
        "mutant",
        "kin",
        "cut",
        "plate",
        "angle",
        "block",
        "ring",
        "tube",
        "csg",
    }
    for s in mutants:
        assert not like_a_support(s)
    for s in specs:
        if isinstance(s, SupportSpec):
            assert support_mesh(s).is_watertight
    for s in shapes:
        mesh = outlier_mesh(s)
        assert mesh.is_watertight and mesh.volume > 0.0
        assert 0.005 < float(np.ptp(mesh.vertices, axis=0).max()) < 0.6
    assert any(s.bosses for s in mutants)
    distractors = distractor_specs(40, np.random.default_rng(3))
    assert not any(d.bosses for d in distractors)


def test_outlier_shapes_hang_from_the_fingers() -> None:
    """A procedural outlier is held at its top section: the TCP lies within the shape's top
    15 mm (in the part frame), the finger opening fits its width there, and the render shows
    the shape near the TCP."""
    specs = tuple(
        s for s in exposure_specs(30, np.random.default_rng(5)) if isinstance(s, OutlierShape)
    )
    scene = VariantScene(specs[:6])
    rng = np.random.default_rng(6)
    try:
        for s in specs[:6]:
            v = sample_view(s.code, rng, scene.distractors)
            p_part_tcp = (invert(v.T_tcp_part) @ np.array([0.0, 0.0, 0.0, 1.0]))[:3]
            verts = outlier_mesh(s).vertices
            z_top = verts[:, 2].max()
            assert z_top - 0.02 - 1e-9 <= p_part_tcp[2] <= z_top - 0.008 + 1e-9
            top = verts[verts[:, 2] >= z_top - 0.015]
            assert top[:, 1].min() - 1e-9 <= p_part_tcp[1] <= top[:, 1].max() + 1e-9
            assert 0.0 < v.width <= np.ptp(top[:, 1]) + 0.001 + 1e-9
            view = scene.render(v, rng, noisy=False)
            uv, z = tcp_pixel(view.frame, view.T_world_tcp)
            u, r = round(uv[0]), round(uv[1])
            patch = view.frame.depth[r - 20 : r + 21, u - 20 : u + 21]
            assert np.nanmin(np.abs(patch - z)) < 0.05
    finally:
        scene.close()


def test_same_seed_same_renders() -> None:
    job = RenderJob("es2", 5, Purpose.VALIDATION, 10, 3, CropParams())
    a, kinds_a, ok_a, shapes_a = render_job(job)
    b, _, ok_b, _ = render_job(job)
    np.testing.assert_array_equal(a, b)
    assert list(kinds_a) == ["es2"] * 3 and ok_a.all() and ok_b.all()
    assert np.isnan(shapes_a).all()  # not measured
    c, _, _, _ = render_job(RenderJob("es2", 6, Purpose.VALIDATION, 10, 3, CropParams()))
    assert not np.array_equal(a, c)
    # measured jobs render the wide field: same crops' statistics, and a measurement per view
    wide = RenderJob("es2", 5, Purpose.VALIDATION, 10, 3, CropParams(), measure=True)
    d, _, ok_d, shapes_d = render_job(wide)
    d2, _, _, shapes_d2 = render_job(wide)
    np.testing.assert_array_equal(d, d2)
    np.testing.assert_array_equal(shapes_d, shapes_d2)
    assert ok_d.all() and np.isfinite(shapes_d[:, 0]).all()


@pytest.fixture(scope="module")
def wide_scene() -> Iterator[VariantScene]:
    """Both supports and a long plate (0.30 × 0.10 m, 8 mm), rendered over the wide field."""
    s = VariantScene((LONG_PLATE,), WIDE_WINDOW_PX)
    yield s
    s.close()


LONG_PLATE = OutlierShape(
    "long plate", "long", "plate", (Solid("box", (0.30, 0.008, 0.10), (0.0, 0.0, 0.05)),)
)


def _facing_views(scene: VariantScene, shape: str, n: int, seed: int) -> list[VariantView]:
    """``n`` noisy wide views of ``shape`` whose plate faces the PTSS (facing ≥ 0.6)."""
    rng = np.random.default_rng(seed)
    out: list[VariantView] = []
    while len(out) < n:
        v = sample_view(shape, rng, scene.distractors)
        T_tcp_cam = invert(v.T_world_tcp) @ v.T_world_cam
        if abs(T_tcp_cam[1, 3]) / np.linalg.norm(T_tcp_cam[:3, 3]) >= 0.6:
            out.append(scene.render(v, rng, field_m=WIDE_FIELD_M))
    return out


def test_size_check_measures_rendered_parts(wide_scene: VariantScene) -> None:
    """On noisy renders of parts facing the PTSS the tightest outline is never (much) more than
    the CAD plate (ES1, ES2: 165 × 100 mm) and the level outline is the swung plate's; the long
    plate (300 mm, grasped up to 90 mm off-centre: its far end may lie beyond the measured
    0.245 m) measures far longer."""
    for shape in (*CLASSES, "long"):
        for view in _facing_views(wide_scene, shape, 4, 21):
            s = measure_part(view.frame, view.T_world_tcp)
            assert s.ok and s.facing >= 0.6
            assert s.height <= 0.100 + 0.008
            if shape == "long":
                assert s.length > 0.23 and s.level_length > 0.23
                continue
            assert s.length <= 0.165 + 0.008
            R_tcp_part = view.params.T_tcp_part[:3, :3]
            swing = np.arctan2(-R_tcp_part[2, 0], R_tcp_part[0, 0])  # the plate axis in x–z
            c, si = abs(np.cos(swing)), abs(np.sin(swing))
            # between the plate's length and its swung bounding box's (corners are thin)
            assert 0.165 * c - 0.012 <= s.level_length <= 0.165 * c + 0.100 * si + 0.01
            # the top edge hides partly behind the fingers: down to the plate's top at the TCP
            assert 0.100 * c - 0.015 <= s.level_height <= 0.100 * c + 0.165 * si + 0.01


def test_shipped_size_gate_flags_a_long_plate(wide_scene: VariantScene) -> None:
    """The shipped recognizer calls a plate too long for the crop "unknown" by its size and
    lets the supports through its size gate."""
    rec = shipped_recognizer()
    assert rec.size_gate is not None
    for view in _facing_views(wide_scene, "long", 5, 22):
        pred = recognize(view.frame, view.T_world_tcp)
        assert pred.label == UNKNOWN
        assert pred.part_shape is not None
        assert rec.size_gate.flags(pred.part_shape.vector())[0]
    for shape in CLASSES:
        for view in _facing_views(wide_scene, shape, 5, 23):
            pred = recognize(view.frame, view.T_world_tcp)
            assert pred.part_shape is not None
            assert not rec.size_gate.flags(pred.part_shape.vector())[0]


def test_shipped_weights_classify_rendered_supports(wide_scene: VariantScene) -> None:
    """Fresh benchmark-stream views of both supports (seed unused by training) come out right;
    the pipe comes out unknown or at least not as a confident support most of the time."""
    rec = shipped_recognizer()
    assert rec.classes == CLASSES
    correct, n = 0, 0
    for k, variant in enumerate(CLASSES):
        for i in range(15):
            rng = view_rng(12345, Purpose.BENCHMARK, k, i)
            view = wide_scene.render(sample_view(variant, rng), rng, field_m=WIDE_FIELD_M)
            pred = recognize(view.frame, view.T_world_tcp)
            assert pred.crop.ok
            total = pred.probabilities.sum() + pred.reject_probability
            assert total == pytest.approx(1.0, abs=1e-5)
            assert pred.confidence == pytest.approx(pred.probabilities.max())
            correct += pred.label == variant
            n += 1
    assert correct >= n - 2
    unknown = 0
    for i in range(10):
        rng = view_rng(12345, Purpose.BENCHMARK, 2, i)
        view = wide_scene.render(sample_view("pipe", rng), rng, field_m=WIDE_FIELD_M)
        unknown += recognize(view.frame, view.T_world_tcp).label == UNKNOWN
    assert unknown >= 7


def test_recognizer_reports_a_missing_crop(scene: VariantScene) -> None:
    rng = np.random.default_rng(0)
    view = scene.render(sample_view("es1", rng), rng)
    T_behind = view.T_world_tcp.copy()
    T_behind[:3, 3] = (view.frame.T_world_cam @ np.array([0.0, 0.0, -1.0, 1.0]))[:3]
    pred = recognize(view.frame, T_behind)
    assert pred.label == UNKNOWN and not pred.crop.ok and "behind" in pred.reason
    assert np.isnan(pred.probabilities).all()
