"""Content that no grown cluster reached goes to the pipe whose hose volume holds it
(``_claim_leftovers``), on hand-made box-frame point maps: pixel (v, u) lies at x = u mm,
y = v mm, at a height chosen per test; centre lines are given straight."""

from __future__ import annotations

import numpy as np

from kittingbot.assets.parts.cad import PIPE
from kittingbot.perception.segmentation import CentreLine, SegmentationParams
from kittingbot.perception.segmentation.segment import _bridge_gaps, _claim_leftovers

H, W = 240, 400
R = PIPE.outer_radius
AXIS_Z = 0.05
P_DEFAULT = SegmentationParams()


def _points(z: float | np.ndarray) -> np.ndarray:
    """(H, W, 3) float32 map: x = u mm, y = v mm, z as given (scalar or (H, W))."""
    v, u = np.mgrid[0:H, 0:W]
    z_map = np.broadcast_to(np.asarray(z, float), (H, W))
    return np.stack([u * 1e-3, v * 1e-3, z_map], axis=-1).astype(np.float32)


def _line(x0: float, x1: float, y: float, step: float = 0.02, z: float = AXIS_Z) -> CentreLine:
    """A straight centre line along x at ``y``, points every ``step`` m (axis height ``z``)."""
    x = np.arange(x0, x1 + 1e-9, step)
    pts = np.column_stack([x, np.full_like(x, y), np.full_like(x, z)])
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    return CentreLine(pts, s, np.full(len(x), 2 * R), np.zeros(len(x)))


def _strip(u0: int, u1: int, v0: int, v1: int) -> np.ndarray:
    left = np.zeros((H, W), bool)
    left[v0:v1, u0:u1] = True
    return left


def _claimed(out: list[np.ndarray], left: np.ndarray) -> list[float]:
    """Share of the ``left`` pixels each segment took."""
    n = left.sum()
    return [float(np.isin(np.flatnonzero(left), o).sum() / n) for o in out]


def test_strip_on_the_hose_top_goes_to_it():
    # a 10 mm wide strip over the axis at the hose's top height: a hose seen between two others
    P = _points(AXIS_Z + R)
    left = _strip(150, 190, 55, 65)
    out = _claim_leftovers(P, left, [_line(0.0, 0.38, 0.06)], P_DEFAULT)
    assert _claimed(out, left) == [1.0]


def test_strip_of_a_hose_lying_on_it_or_beside_it_stays_out():
    line = [_line(0.0, 0.38, 0.06)]
    left = _strip(150, 190, 55, 65)
    on_top = _claim_leftovers(_points(AXIS_Z + 3 * R), left, line, P_DEFAULT)
    assert _claimed(on_top, left) == [0.0]
    below_axis = _claim_leftovers(_points(AXIS_Z - 0.01), left, line, P_DEFAULT)
    assert _claimed(below_axis, left) == [0.0]
    beside = _strip(150, 190, 55 + 35, 65 + 35)  # a neighbour's top, a diameter away
    out = _claim_leftovers(_points(AXIS_Z + R), beside, line, P_DEFAULT)
    assert _claimed(out, beside) == [0.0]


def test_component_two_hoses_could_hold_stays_out():
    # two parallel centre lines 20 mm apart: a strip between them fits both volumes
    P = _points(AXIS_Z + R)
    left = _strip(150, 190, 58, 62)
    lines = [_line(0.0, 0.38, 0.05), _line(0.0, 0.38, 0.07)]
    assert _claimed(_claim_leftovers(P, left, lines, P_DEFAULT), left) == [0.0, 0.0]
    one = _claim_leftovers(P, left, [lines[0], None], P_DEFAULT)
    assert _claimed(one, left) == [1.0, 0.0]


def test_hidden_stretch_only_up_to_the_chord_length():
    # joined pieces 0–0.08 m and beyond the gap: the strip lies on the chord across the gap
    P = _points(AXIS_Z + R)
    left = _strip(150, 170, 55, 65)
    pts = np.concatenate([_line(0.0, 0.08, 0.06).points_box, _line(0.0, 0.08, 0.06).points_box])
    for gap, taken in ((0.15, 1.0), (0.30, 0.0)):
        both = pts.copy()
        both[5:, 0] += 0.08 + gap
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(both, axis=0), axis=1))])
        line = CentreLine(both, s, np.full(len(both), 2 * R), np.zeros(len(both)))
        left = _strip(int((0.08 + gap / 2) * 1e3) - 10, int((0.08 + gap / 2) * 1e3) + 10, 55, 65)
        out = _claim_leftovers(P, left, [line], P_DEFAULT)
        assert _claimed(out, left) == [taken], gap


def test_only_whole_components_big_enough_and_mostly_inside():
    line = [_line(0.0, 0.38, 0.06)]
    P = _points(AXIS_Z + R)
    tiny = _strip(150, 153, 58, 62)  # 12 px < claim_min_px
    assert _claimed(_claim_leftovers(P, tiny, line, P_DEFAULT), tiny) == [0.0]
    # one component: 10 mm on the hose top and 40 mm of floor-level content joined to it
    z = np.full((H, W), AXIS_Z + R)
    z[:, 200:] = AXIS_Z - 0.03
    left = _strip(160, 240, 55, 65)
    out = _claim_leftovers(_points(z), left, line, P_DEFAULT)
    assert _claimed(out, left) == [0.0]
    z[:, 200:] = AXIS_Z + R
    assert _claimed(_claim_leftovers(_points(z), left, line, P_DEFAULT), left) == [1.0]
    # two separate components: each is judged alone
    two = _strip(150, 170, 55, 65) | _strip(200, 220, 55 + 35, 65 + 35)
    out = _claim_leftovers(P, two, line, P_DEFAULT)
    assert np.isin(np.flatnonzero(_strip(150, 170, 55, 65)), out[0]).all()
    assert not np.isin(np.flatnonzero(_strip(200, 220, 90, 100)), out[0]).any()


def test_nothing_left_gives_empty_claims():
    out = _claim_leftovers(_points(0.0), np.zeros((H, W), bool), [_line(0, 0.3, 0.06)], P_DEFAULT)
    assert [len(o) for o in out] == [0]


def test_a_bent_hidden_stretch_is_bridged_along_the_pieces_headings():
    # pieces heading along +x, then (after a 0.2 m hidden gap) along −x back at y + 0.2 m: a
    # U-turn under a crossing hose; the strip lies on the turn, 45 mm off the straight chord
    first = _line(0.0, 0.08, 0.01).points_box
    back = _line(0.0, 0.08, 0.21).points_box[::-1]
    pts = np.concatenate([first, back])
    bridged = _bridge_gaps(pts, 0.04, 0.22)
    assert np.allclose(bridged[:5], first) and np.allclose(bridged[-5:], back)
    assert len(bridged) > len(pts) + 5
    tip = bridged[np.argmax(bridged[:, 0])]
    assert tip[0] > 0.12 and abs(tip[1] - 0.11) < 0.01  # swings out beyond both ends
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    line = CentreLine(pts, s, np.full(len(pts), 2 * R), np.zeros(len(pts)))
    u, v = round(tip[0] * 1e3), round(tip[1] * 1e3)
    left = _strip(u - 8, u, v - 4, v + 4)
    assert (u - 8) * 1e-3 - 0.08 > R + P_DEFAULT.claim_tol  # outside the chord's volume
    out = _claim_leftovers(_points(AXIS_Z + R), left, [line], P_DEFAULT)
    assert _claimed(out, left) == [1.0]
    # too long a hidden stretch is not bridged (and as a straight piece not used)
    far = pts.copy()
    far[5:, 1] += 0.05
    assert len(_bridge_gaps(far, 0.04, 0.22)) == len(far)
    line = CentreLine(far, s, np.full(len(far), 2 * R), np.zeros(len(far)))
    out = _claim_leftovers(_points(AXIS_Z + R), _strip(80, 90, 125, 135), [line], P_DEFAULT)
    assert len(out[0]) == 0
