"""The paper's Fig. 9 experiment: the arm moves from the observation pose to above the kit
boxes, a box is inserted on its way during execution, the system detects the predicted
collision, replans and avoids it.

Writes ``paths.png`` (the PTSS view with the initial end-effector path in red and the executed,
replanned one in blue, and a top view of both with the box) and ``frames/frame_XXX.png`` (the
PTSS view during the motion with the same overlay); prints the replanning time.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray
from rich.console import Console

from kittingbot.apps.replan_experiment import Context, Episode, make_context, run_episode
from kittingbot.core.records import RGBDFrame
from kittingbot.core.rng import make_rng
from kittingbot.core.transforms import invert, transform_points

F64 = NDArray[np.float64]
RED = (0, 0, 230)  # BGR
BLUE = (230, 80, 0)
YELLOW = (0, 200, 230)
FRAME_EVERY = 3
"""monitor cycles between two saved frames."""
TOP_SIZE = 480  # px, the top view's side


def _draw_path(img: NDArray[np.uint8], frame: RGBDFrame, p_world: F64, colour: tuple) -> None:
    if p_world.shape[0] < 2:
        return
    p_cam = transform_points(invert(frame.T_world_cam), p_world)
    ok = p_cam[:, 2] > 0.05
    uv = frame.info.project(np.where(ok[:, None], p_cam, 1.0))
    for a, b, oa, ob in zip(uv[:-1], uv[1:], ok[:-1], ok[1:], strict=True):
        if oa and ob:
            cv2.line(img, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), colour, 3, cv2.LINE_AA)


def _overlay(frame: RGBDFrame, red: F64, blue: F64) -> NDArray[np.uint8]:
    img = np.ascontiguousarray(frame.color[:, :, ::-1])
    _draw_path(img, frame, red, RED)
    _draw_path(img, frame, blue, BLUE)
    return img


def _top_view(ep: Episode, T_world_base: F64) -> NDArray[np.uint8]:
    """Top view (x, y of the base frame) of both paths and the box, 1.6 m across."""
    img = np.full((TOP_SIZE, TOP_SIZE, 3), 255, np.uint8)
    span = 1.6
    inv = invert(T_world_base)

    def px(p_world: F64) -> NDArray[np.int64]:
        q = transform_points(inv, p_world)[:, :2]
        u = (0.5 - q[:, 1] / span) * TOP_SIZE  # base y to the left
        v = (0.5 - (q[:, 0] - 0.25) / span) * TOP_SIZE  # base x up
        return np.stack([u, v], axis=1).astype(np.int64)

    c = ep.obstacle.p_start
    h = ep.obstacle.size
    corners = np.array([[c[0] + sx * h[0], c[1] + sy * h[1], c[2]] for sx, sy in
                        ((-1, -1), (1, -1), (1, 1), (-1, 1))])  # fmt: skip
    cv2.fillPoly(img, [px(corners).reshape(-1, 1, 2).astype(np.int32)], YELLOW)
    for path, colour in ((ep.initial_tcp, RED), (ep.executed_tcp, BLUE)):
        cv2.polylines(img, [px(path).reshape(-1, 1, 2).astype(np.int32)], False, colour, 2,
                      cv2.LINE_AA)  # fmt: skip
    base = px(T_world_base[:3, 3][None])[0]
    cv2.circle(img, (int(base[0]), int(base[1])), 6, (0, 0, 0), -1)
    cv2.putText(img, "top view: initial (red), replanned (blue), box (yellow)", (8, 20),
                cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)  # fmt: skip
    return img


def run_replan_demo(seed: int, out_dir: Path, console: Console) -> int:
    """Run the experiment on seed ``seed``, write the pictures to ``out_dir``; 0 if the arm
    reached the goal without contact after a replan, 1 otherwise."""
    out_dir = Path(out_dir)
    (out_dir / "frames").mkdir(parents=True, exist_ok=True)
    console.print("building the twin and warming up the planner …")
    ctx: Context = make_context(seed, workers=False)  # the experiment alone, nobody walking by
    rng = make_rng(seed)
    frames: list[tuple[int, RGBDFrame]] = []
    cycle = [0]

    def record(_t: float) -> None:
        cycle[0] += 1
        if cycle[0] % FRAME_EVERY == 0:
            frames.append((len(ctx.robot.trace_tcp), ctx.robot.rgbd("ptss_rgbd")))

    ep = run_episode(ctx, "box", rng, on_cycle=record, slot=2, u_range=(0.6, 0.75))
    if ep is None:
        console.print(f"[red]the episode did not run: {ctx.skipped}[/red]")
        return 1
    r = ep.result
    for ev in r.events:
        extra = f" ({1e3 * ev.replan_s:.1f} ms)" if np.isfinite(ev.replan_s) else ""
        console.print(f"t = {ev.t:6.2f} s  {ev.action:8s} {ev.reason[:90]}{extra}")
    if np.isfinite(ep.detection_latency_s):
        console.print(f"obstacle detected {1e3 * ep.detection_latency_s:.0f} ms after it appeared")
    for k, s in enumerate(r.replan_s):
        console.print(f"[bold]replanning time {k + 1}: {1e3 * s:.1f} ms[/bold] (paper: 390 ms)")
    T = ctx.sim.T_world_base()
    for i, (n, fr) in enumerate(frames):
        cv2.imwrite(str(out_dir / "frames" / f"frame_{i:03d}.png"),
                    _overlay(fr, ep.initial_tcp, ep.executed_tcp[:n]))  # fmt: skip
    final = ctx.robot.rgbd("ptss_rgbd")
    view = _overlay(final, ep.initial_tcp, ep.executed_tcp)
    top = _top_view(ep, T)
    cv2.imwrite(str(out_dir / "paths.png"), np.concatenate([view, top], axis=1))
    ok = r.success and not ep.collided
    console.print(
        f"{'goal reached' if r.success else 'goal NOT reached: ' + r.reason}; "
        f"contacts: {len(ctx.robot.contacts)}; smallest clearance to the box "
        f"{ep.min_clearance_m:.3f} m; stops {r.stops}"
    )
    console.print(f"wrote {out_dir / 'paths.png'} and {len(frames)} frames in {out_dir / 'frames'}")
    return 0 if ok and r.replan_s else 1
