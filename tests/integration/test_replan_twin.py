"""Execution monitoring on the twin: a box inserted on the arm's path is seen by the PTSS,
predicted as a collision, and avoided (replanned or stopped and resumed) without contact; a
person walking by slows or stops the arm without a separation violation; the executor's
switch keeps the arm on a continuous command."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from kittingbot.bench.replanning_suite import make_context, run_episode
from kittingbot.core.rng import make_rng

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def ctx():
    return make_context(0)


def test_box_on_the_path_is_detected_and_avoided(ctx):
    ep = run_episode(ctx, "box", make_rng(0), slot=2, u_range=(0.6, 0.75))
    assert ep is not None
    r = ep.result
    assert r.success, r.reason
    assert not ep.collided, ctx.robot.contacts[:3]
    # the box was really on the initial path: the initial TCP path passes through it
    c, h = ep.obstacle.p_start, ep.obstacle.size
    inside = np.all(np.abs(ep.initial_tcp - c) <= h + 0.12, axis=1)
    assert inside.any()
    # detected within three PTSS periods of its appearance (the robot clock also carries the
    # monitor's own compute time, which grows on a loaded machine), and avoided
    assert 0.0 <= ep.detection_latency_s <= 3 / 15 + 0.05
    assert len(r.replan_s) >= 1  # a new plan around it was switched to (moving or from rest)
    assert ep.min_clearance_m > 0.0
    # the arm reached the goal of the initial plan
    assert np.linalg.norm(ep.executed_tcp[-1] - ep.initial_tcp[-1]) < 0.02


@pytest.mark.slow
def test_person_walking_by_is_respected(ctx):
    ep = run_episode(ctx, "person", make_rng(3))
    assert ep is not None
    assert ep.result.success, ep.result.reason
    assert not ep.collided
    # the walker inserted by the episode (the twin's own workers are counted apart)
    assert ep.violations_by.get("person", 0) == 0
