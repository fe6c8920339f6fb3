"""Execution monitoring on the twin: a box inserted on the arm's path is seen by the PTSS,
predicted as a collision, and avoided (replanned or stopped and resumed) without contact; a
person walking by slows or stops the arm without a separation violation; the executor's
switch keeps the arm on a continuous command. Episodes are seeded from (seed, index) only, so
``--jobs`` runs the same episodes as a serial run."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

from kittingbot.apps.replan_experiment import (
    BOX_HALF,
    GEOM_CAPSULE,
    MIN_VIEW_M,
    SEEN_MIN_POINTS,
    START_PHASES,
    _geoms_distance,
    _worker_geoms,
    episode_rng,
    make_context,
    new_episode_sim,
    run_episode,
    seen_points,
)
from kittingbot.config.robot import load_robot
from kittingbot.core.rng import make_rng, spawn
from kittingbot.execution.arm_executor import EDGE_JUMP, PIXEL_STRIDE, depth_points
from kittingbot.perception.depth_filters import drop_flying_pixels
from kittingbot.planning.kinematics import sphere_centers
from kittingbot.sim.obstacles import Obstacle

pytestmark = pytest.mark.integration

ROBOT = load_robot()

WARMUP_STREAM = (1 << 30) + 1
"""Random stream of the throwaway warm-up episode (the suite's episodes use 0 … n − 1)."""


@pytest.fixture(scope="module")
def ctx():
    """The suite's context after one throwaway episode: on a fresh clone (numba caches cold) the
    first episode's compile time is charged to the robot clock as compute (the suite runs its
    stopping-time measurement first). Regression: the box test failed twice in fresh-clone CI,
    with a 0.47 s detection latency and with a 60 s wait."""
    c = make_context(0)
    run_episode(c, "box", episode_rng(0, WARMUP_STREAM), slot=2, u_range=(0.6, 0.75))
    return c


BOX_STREAMS = (0, 2, 5)
"""Random streams of the box test (late on a short path to kit box 2: a tight setting; on streams
1, 3, 4 and 6 no place there is seen by the PTSS beyond ``MIN_VIEW_M`` or by the wrist camera,
and the suite would not run the episode)."""


@pytest.mark.parametrize("stream", BOX_STREAMS)
def test_box_on_the_path_is_detected_and_avoided(ctx, stream):
    # until the placement tested what the cameras see when the box appears, streams 1 to 4 put
    # the box where no camera saw it (too close to the PTSS, below its image), a contact
    ep = run_episode(ctx, "box", make_rng(stream), slot=2, u_range=(0.6, 0.75))
    assert ep is not None, ctx.skipped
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


def test_seen_points_matches_the_rendered_camera(ctx):
    """The placement's visibility test casts rays: for a box behind the gripper (on the line
    from the PTSS through it) and with the arm turned away, it counts the box pixels that the
    rendered PTSS frame shows (at the monitor's stride, flying pixels dropped) less those at
    grazing angles or near the robot; the gripper hides part of the box; a box out of the
    PTSS's image is not seen by it."""
    new_episode_sim(ctx, 0)
    sim, model = ctx.sim, ctx.model
    q = sim.arm.position(sim.data)
    cam = ctx.robot.rgbd("ptss_rgbd").T_world_cam
    c = sphere_centers(model, q[None], sim.T_world_base())[0]
    wrist = c[model.sphere_link == model.sphere_link.max()].mean(axis=0)  # the gripper
    ray = (wrist - cam[:3, 3]) / np.linalg.norm(wrist - cam[:3, 3])
    box = Obstacle("box", "box", BOX_HALF, 0.0, wrist + 0.3 * ray, wrist + 0.3 * ray)
    away = q + np.array([1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # the arm swung aside
    import mujoco

    m, d = sim.model, sim.data
    adr = [int(m.joint(j).qposadr[0]) for j in ROBOT.arm.joint_names]
    k = int(m.body_mocapid[m.body("obstacle_box").id])
    counts = []
    for qa in (q, away):
        rays = seen_points(ctx, box, qa, cameras=("ptss_rgbd",))
        d.qpos[adr] = qa
        d.mocap_pos[k] = box.p_end
        mujoco.mj_forward(m, d)
        clean = sim.render_clean("ptss_rgbd", segmentation=True)
        assert clean.object_id is not None
        depth = drop_flying_pixels(clean.depth[::PIXEL_STRIDE, ::PIXEL_STRIDE], EDGE_JUMP)
        on_box = clean.object_id[::PIXEL_STRIDE, ::PIXEL_STRIDE] == m.geom("obstacle_box").id
        rendered = int((on_box & np.isfinite(depth) & (depth > MIN_VIEW_M) & (depth < 3.0)).sum())
        # never more than the frame shows; fewer by the grazing faces and robot points dropped
        assert 0.6 * rendered <= rays <= rendered + 5, (rays, rendered)
        counts.append(rays)
    assert counts[1] > SEEN_MIN_POINTS and counts[0] < 0.9 * counts[1]
    below = cam[:3, 3] + 0.5 * cam[:3, 1] + 0.3 * cam[:3, 2]  # far below the image centre line
    out = Obstacle("box", "box", BOX_HALF, 0.0, below, below)
    assert seen_points(ctx, out, away, cameras=("ptss_rgbd",)) == 0
    new_episode_sim(ctx, 0)


@pytest.mark.slow
def test_person_walking_by_is_respected(ctx):
    ep = run_episode(ctx, "person", make_rng(3))
    assert ep is not None
    assert ep.result.success, ep.result.reason
    assert not ep.collided
    # the walker inserted by the episode (the twin's own workers are counted apart)
    assert ep.violations_by.get("person", 0) == 0


def _draws(seed_index: tuple[int, int]) -> list[float]:
    return list(episode_rng(*seed_index).random(4))


def test_episode_streams_depend_on_seed_and_index_only():
    """The stream of episode k is the same for any episode count, in this process and in a
    spawned worker (what ``--jobs`` uses), and differs between episodes and seeds."""
    here = [_draws((0, k)) for k in range(3)]
    assert here == [list(g.random(4)) for g in spawn(make_rng(0), 3)]
    assert here[:2] == [list(g.random(4)) for g in spawn(make_rng(0), 200)[:2]]
    with ProcessPoolExecutor(2, get_context("spawn")) as pool:
        there = list(pool.map(_draws, [(0, 2), (0, 0), (0, 1)]))
    assert there == [here[2], here[0], here[1]]
    assert here[0] != here[1] and here[0] != _draws((1, 0))


def test_episode_sensor_noise_is_seeded_per_episode(ctx):
    """A fresh episode simulation with the same sensor seed sees the same noisy depth whatever
    ran before it; another seed, other noise."""
    new_episode_sim(ctx, 7)
    first = depth_points(ctx.robot)
    ctx.sim.step(0.3)
    depth_points(ctx.robot)  # the camera's noise stream moves on
    new_episode_sim(ctx, 7)
    again = depth_points(ctx.robot)
    new_episode_sim(ctx, 8)
    other = depth_points(ctx.robot)
    np.testing.assert_array_equal(first, again)
    assert first.shape != other.shape or not np.array_equal(first, other)


def test_worker_distance_matches_a_sampled_capsule(ctx):
    """The ground-truth distance of the arm's spheres to the twin's workers' capsules and
    spheres, against sampling each geom's axis densely."""
    sim = ctx.sim
    ids = np.array([g for gs in _worker_geoms(sim).values() for g in gs])
    rng = np.random.default_rng(0)
    centres = rng.uniform([-3.0, -2.0, 0.0], [3.0, 2.0, 2.0], (40, 3))
    radii = rng.uniform(0.02, 0.12, 40)
    d = _geoms_distance(sim, ids, centres, radii)
    for g, dg in zip(ids, d, strict=True):
        half = sim.model.geom_size[g, 1] if sim.model.geom_type[g] == GEOM_CAPSULE else 0.0
        axis = sim.data.geom_xmat[g].reshape(3, 3)[:, 2] * half
        pts = sim.data.geom_xpos[g] + np.linspace(-1, 1, 2001)[:, None] * axis
        ref = np.linalg.norm(centres[:, None] - pts[None], axis=2).min(axis=1) - radii
        assert dg == pytest.approx(ref.min() - sim.model.geom_size[g, 0], abs=1e-3)


def test_episodes_start_with_the_walker_anywhere_on_their_walk(ctx):
    """The start states put the twin's walker at different places (so that they do not pass the
    robot at the same moment of every episode); the idle picker is not in the suite's world."""
    assert len(ctx.starts) == START_PHASES
    xs = []
    for k in range(START_PHASES):
        new_episode_sim(ctx, 0, k)
        xs.append(float(ctx.sim.data.xpos[ctx.sim.model.body("worker_walker").id][0]))
    assert max(xs) - min(xs) > 4.0
    names = [ctx.sim.model.body(b).name for b in range(ctx.sim.model.nbody)]
    assert not any(n.startswith("worker_picker") for n in names)
