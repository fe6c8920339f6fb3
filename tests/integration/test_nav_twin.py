"""The navigation stack driving the twin's base (noisy scans, drifting odometry), against ground
truth: a run from the showcase's start pose to a picking pose, and the mapping run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rich.console import Console
from scipy.ndimage import distance_transform_edt

from kittingbot.bench.nav_suite import draw_problem, run_episode
from kittingbot.config import load_scenario
from kittingbot.core.rng import make_rng
from kittingbot.navigation import load_map
from kittingbot.navigation.navigator import NavState
from kittingbot.navigation.picking import picking_pose
from kittingbot.navigation.scenario_map import build_scenario_map

pytestmark = pytest.mark.integration


def test_showcase_start_to_the_es2_picking_pose() -> None:
    sc = load_scenario("showcase")  # with its two walking workers
    goal = picking_pose(sc, "es2_box")
    ep = run_episode(sc, goal, seed=3, rng=make_rng(3), time_limit=60.0)
    assert ep.state == NavState.SUCCEEDED.value, ep.reason
    assert ep.final_xy_m <= 0.02
    assert np.rad2deg(ep.final_yaw_rad) <= 1.0
    assert not ep.contacts
    assert np.median(ep.loc_err_m) < 0.03
    # it drove there: 4.3 m from the room centre to the table's front, at most 0.8 m/s
    assert ep.travel_s > (goal.pose_world[0] - sc.robot.start.x_m) / 0.8


def test_benchmark_problems_are_seeded_and_valid() -> None:
    a = draw_problem(2, make_rng(5))
    b = draw_problem(2, make_rng(5))
    assert a is not None and b is not None
    assert a[1] == b[1] and np.array_equal(a[2].pose_world, b[2].pose_world)
    assert a[1].tables != load_scenario("showcase").tables  # the "moved" layout moved them


def test_mapping_run_builds_the_showcase_map(tmp_path: Path) -> None:
    from kittingbot.apps.mapping_run import map_scenario

    sc = load_scenario("showcase")
    r = map_scenario(sc, 0, tmp_path, Console(quiet=True))
    assert r.yaml_path.is_file() and r.yaml_path.with_suffix(".pgm").is_file()
    g = load_map(r.yaml_path)
    truth = build_scenario_map(sc, resolution=g.resolution).grid
    assert g.shape == truth.shape and g.origin == truth.origin
    occ_t, occ = truth.occupied(), g.occupied()
    d_truth = distance_transform_edt(~occ_t) * g.resolution
    d_built = distance_transform_edt(~occ) * g.resolution
    assert (d_truth[occ] <= 0.05).mean() > 0.98  # nothing mapped where nothing is
    face = occ_t & ~(
        np.roll(occ_t, 1, 0) & np.roll(occ_t, -1, 0) & np.roll(occ_t, 1, 1) & np.roll(occ_t, -1, 1)
    )
    xy = g.cell_to_world(np.stack(np.nonzero(face)[::-1], axis=1))
    inside = np.all(np.abs(xy) < np.asarray(sc.room.size_m) / 2 + g.resolution, axis=1)
    seen = d_built[face][inside]
    assert (seen <= 0.05).mean() > 0.9  # the walls' inner faces and the legs were mapped
    assert r.final_pose_error_m < 0.05
