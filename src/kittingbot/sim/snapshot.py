"""Write what every robot sensor sees at one moment of a scenario (the ``render`` command)."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from rich.console import Console
from rich.table import Table

from kittingbot.config import Scenario
from kittingbot.sensors.frame_io import write_rgbd, write_scan
from kittingbot.sim.simulation import Simulation
from kittingbot.sim.views import render_top_view, render_view
from kittingbot.sim.world import build_world


@dataclass
class SnapshotReport:
    """What was written and a summary of each sensor's reading."""

    out_dir: Path
    scenario: str
    seed: int
    sim_time: float
    build_seconds: float
    rows: list[tuple[str, str]] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)

    def print(self, console: Console) -> None:
        """A table of the sensors' readings and the files written."""
        table = Table(
            title=f"{self.scenario} (seed {self.seed}) at t = {self.sim_time:.2f} s — "
            f"world built in {self.build_seconds:.2f} s"
        )
        table.add_column("sensor", style="bold")
        table.add_column("reading")
        for name, text in self.rows:
            table.add_row(name, text)
        console.print(table)
        console.print(f"wrote {len(self.files)} files to [bold]{self.out_dir}[/bold]")


def snapshot(sim: Simulation, out_dir: Path, report: SnapshotReport) -> None:
    """Write every sensor's current reading into ``out_dir`` and summarize it in ``report``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    for cam in sim.cameras:
        frame = sim.rgbd(cam)
        paths = write_rgbd(frame, out_dir, cam)
        report.files += list(paths.values())
        valid = np.isfinite(frame.depth)
        z = frame.depth[valid]
        report.rows.append(
            (
                cam,
                f"{frame.info.width}×{frame.info.height}, fx {frame.info.fx:.1f} "
                f"px; valid depth {valid.mean():.0%}, "
                f"{z.min():.2f}–{z.max():.2f} m"
                if z.size
                else "no valid depth",
            )
        )
    for scan in sim.laser_scans():
        path = out_dir / f"{scan.name}_scan.json"
        write_scan(scan, path)
        report.files.append(path)
        r = scan.ranges[np.isfinite(scan.ranges)]
        report.rows.append(
            (
                scan.name,
                f"{scan.ranges.size} beams, {r.size} returns, nearest {r.min():.2f} m"
                if r.size
                else "no returns",
            )
        )
    arm = sim.arm_state()
    report.rows.append(
        ("arm encoders", "[" + ", ".join(f"{np.rad2deg(q):.1f}°" for q in arm.position) + "]")
    )
    odo = sim.odometry()
    report.rows.append(
        (
            "odometry",
            f"x {odo.pose[0]:.3f} m, y {odo.pose[1]:.3f} m, yaw {np.rad2deg(odo.pose[2]):.1f}°",
        )
    )
    g = sim.gripper_state()
    report.rows.append(("gripper", f"width {g.width * 1000:.1f} mm, force {g.force:.1f} N"))
    state = {
        "arm": arm.position.tolist(),
        "odometry": odo.pose.tolist(),
        "gripper": {"width": g.width, "force": g.force},
        "time": sim.time,
    }
    (out_dir / "proprioception.json").write_text(json.dumps(state, indent=2))
    report.files.append(out_dir / "proprioception.json")
    room = sim.world.scenario.room.size_m
    top = render_top_view(sim.model, sim.data, (room[0], room[1]))
    cv2.imwrite(str(out_dir / "top_view.png"), cv2.cvtColor(top, cv2.COLOR_RGB2BGR))
    report.files.append(out_dir / "top_view.png")


def render_scene(
    sc: Scenario, seed: int | None, out_dir: Path, noise: bool = True, settle_s: float = 0.0
) -> SnapshotReport:
    """Build a scenario's world, let ``settle_s`` seconds pass, and write every sensor's view."""
    t0 = time.perf_counter()
    world = build_world(sc, seed)
    build_s = time.perf_counter() - t0
    sim = Simulation(world, seed=world.seed, noise=noise)
    sim.step(settle_s)
    report = SnapshotReport(out_dir, sc.name, world.seed, sim.time, build_s)
    snapshot(sim, out_dir, report)
    sim.close()
    return report


def hero_image(sim: Simulation) -> np.ndarray:
    """The robot from behind, facing table 1 (the README picture)."""
    x, y, _ = sim.true_base_pose()
    return render_view(
        sim.model,
        sim.data,
        lookat=(x - 2.2, y, 0.7),
        distance=4.8,
        elevation_deg=-30.0,
        azimuth_deg=150.0,
        width=1200,
        height=600,
    )
