"""Command line: ``kittingbot demo | render | scenarios | validate | bench …``.

Bad input (a scenario file, a flag) prints one sentence naming what is wrong and exits with 2;
never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from rich.console import Console

from kittingbot.bench.runner import SUITES
from kittingbot.core.errors import InputError, KittingbotError
from kittingbot.core.records import RGBDFrame

console = Console()
err_console = Console(stderr=True)


class _Parser(argparse.ArgumentParser):
    """argparse whose usage errors are one sentence (and exit code 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise InputError(f"{self.prog}: {message}")


def _scenario(args: argparse.Namespace):
    from kittingbot.config import apply_overrides, load_scenario

    sc = load_scenario(args.scenario)
    return apply_overrides(sc, args.set) if args.set else sc


def _cmd_render(args: argparse.Namespace) -> int:
    from kittingbot.sim.snapshot import render_scene

    report = render_scene(_scenario(args), args.seed, Path(args.out), noise=not args.no_noise)
    report.print(console)
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from kittingbot.apps.demo import run_demo

    return run_demo(
        _scenario(args), args.seed, Path(args.out), console, args.replayable, args.record
    )


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from kittingbot.config import list_builtin_scenarios, load_scenario

    for name in list_builtin_scenarios():
        sc = load_scenario(name)
        console.print(f"[bold]{name}[/bold]: {sc.description}")
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from kittingbot.config import load_scenario

    sc = load_scenario(args.scenario)
    console.print(
        f"[green]ok[/green]: scenario '{sc.name}' ({len(sc.containers)} containers, "
        f"{len(sc.workers)} workers)"
    )
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    if args.suite == "report":
        from kittingbot.bench.report import update_readme

        suites = update_readme(Path("benchmarks/README.md"), Path("benchmarks/results"))
        console.print(f"updated benchmarks/README.md: {', '.join(suites) or 'nothing'}")
        return 0
    from kittingbot.bench.runner import run_suite

    if args.jobs < 1:
        raise InputError(f"option '--jobs': needs at least 1 process, got {args.jobs}")
    problem_set = {k: getattr(args, k) for k in ("robot", "srdf", "problems", "root", "tip")}
    if any(problem_set.values()):
        if args.suite != "planning" or not (args.robot and args.problems):
            raise InputError("options '--robot', '--srdf', '--problems', '--root', '--tip' go "
                             "with 'bench planning --robot URDF --problems DIR'")  # fmt: skip
        for k in ("robot", "srdf", "problems"):
            if problem_set[k] is not None and not Path(problem_set[k]).exists():
                raise InputError(f"option '--{k}': {problem_set[k]} does not exist")
    else:
        problem_set = {}
    return run_suite(
        args.suite, n=args.n, seed=args.seed, json_path=args.json, console=console, jobs=args.jobs,
        replayable=args.replayable, options=problem_set,
    )  # fmt: skip


def _cmd_map(args: argparse.Namespace) -> int:
    from kittingbot.apps.mapping_run import run_mapping

    seed = args.seed if args.seed is not None else 0
    path = run_mapping(_scenario(args), seed, Path(args.out), console, resolution=args.resolution)
    console.print(f"map written to [bold]{path}[/bold]")
    return 0


def _size(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise InputError(
            f"--size {text!r}: expected L,W,H in metres, e.g. 0.594,0.396,0.147"
        ) from None
    if len(values) != 3 or min(values) <= 0:
        raise InputError(f"--size {text!r}: expected three positive numbers L,W,H in metres")
    return (values[0], values[1], values[2])


def _frame(args: argparse.Namespace, command: str) -> tuple[RGBDFrame, bool]:
    """The RGB-D frame of ``--rgb/--depth/--camera-info`` or of ``--bag`` with its topics, and
    whether its pose in the world is known."""
    files = (args.rgb, args.depth, args.camera_info)
    topics = (args.rgb_topic, args.depth_topic, args.info_topic)
    if args.bag is None:
        if None in files:
            raise InputError(
                f"{command}: give --rgb, --depth and --camera-info, or --bag with "
                "--rgb-topic, --depth-topic and --info-topic"
            )
        from kittingbot.sensors.frame_io import read_rgbd_files

        return read_rgbd_files(Path(args.rgb), Path(args.depth), Path(args.camera_info),
                               args.depth_scale)  # fmt: skip
    if None in topics or any(f is not None for f in files):
        raise InputError(
            f"{command}: --bag needs --rgb-topic, --depth-topic and --info-topic "
            "(and no --rgb, --depth, --camera-info)"
        )
    from kittingbot.io.bag_reader import read_bag_frame

    frame = read_bag_frame(
        Path(args.bag), args.rgb_topic, args.depth_topic, args.info_topic, args.frame_index,
        args.depth_scale,
    )  # fmt: skip
    return frame, False


def _container(args: argparse.Namespace, command: str) -> tuple[float, float, float] | None:
    if (args.model is None) == (args.size is None):
        raise InputError(f"{command}: give exactly one of --model NAME and --size L,W,H")
    return _size(args.size) if args.size is not None else None


def _cmd_detect_container(args: argparse.Namespace) -> int:
    from kittingbot.perception.detect_cli import detect_container_frame

    size = _container(args, "detect-container")
    frame, in_world = _frame(args, "detect-container")
    return detect_container_frame(frame, args.model, size, in_world, Path(args.out), console)


def _cmd_segment(args: argparse.Namespace) -> int:
    from kittingbot.perception.segment_cli import segment_frame

    size = _container(args, "segment")
    frame, in_world = _frame(args, "segment")
    return segment_frame(frame, args.model, size, args.kind, in_world, Path(args.out), console)


def _cmd_export_urdf(args: argparse.Namespace) -> int:
    from kittingbot.config.robot import load_robot
    from kittingbot.io.urdf import description_tree, write_urdf

    path = write_urdf(description_tree(load_robot(args.robot)), Path(args.out), args.mesh_uri)
    console.print(f"URDF written to [bold]{path}[/bold] (meshes in {path.parent / 'meshes'})")
    return 0


def _cmd_train_recognizer(args: argparse.Namespace) -> int:
    from kittingbot.apps.train_recognizer import train_recognizer

    path = train_recognizer(args.samples_per_variant, args.seed, Path(args.out), console)
    console.print(f"weights written to [bold]{path}[/bold]")
    return 0


def _cmd_replan_demo(args: argparse.Namespace) -> int:
    from kittingbot.apps.replan_demo import run_replan_demo

    return run_replan_demo(args.seed, Path(args.out), console)


REPLAYABLE_HELP = (
    "a run its seed alone decides: compute is not charged to the robot's clock and the arm "
    "planners stop on iteration budgets"
)


def build_parser() -> argparse.ArgumentParser:
    """The CLI's argument parser (subcommands with their flags)."""
    p = _Parser(
        prog="kittingbot",
        description="Autonomous, collaborative kitting with a mobile manipulator "
        "(KMR iiwa) and its MuJoCo digital twin.",
    )
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def scenario_args(q: argparse.ArgumentParser) -> None:
        q.add_argument(
            "--scenario",
            default="showcase",
            help="built-in scenario name or a YAML file (default: showcase)",
        )
        q.add_argument(
            "--seed",
            type=int,
            default=None,
            help="random seed of the world (default: the scenario's)",
        )
        q.add_argument(
            "--set",
            action="append",
            default=[],
            metavar="FIELD=VALUE",
            help="override a scenario field, e.g. --set sensors.noise=false",
        )

    q = sub.add_parser("demo", help="the main job: run the showcase on the twin and report")
    scenario_args(q)
    q.add_argument("--replayable", action="store_true", help=REPLAYABLE_HELP)
    q.add_argument(
        "--record",
        action="store_true",
        help="record the mission as a ROS 2 bag (MCAP) in OUT/mission_bag/ (see docs/ros2.md)",
    )
    q.add_argument("--out", default="out/demo", help="output folder (default: out/demo)")
    q.set_defaults(func=_cmd_demo)

    q = sub.add_parser("render", help="render every robot sensor of a scenario to files")
    scenario_args(q)
    q.add_argument("--out", required=True, help="output folder")
    q.add_argument("--no-noise", action="store_true", help="clean sensors (no noise model)")
    q.set_defaults(func=_cmd_render)

    q = sub.add_parser("scenarios", help="list the built-in scenarios")
    q.set_defaults(func=_cmd_scenarios)

    q = sub.add_parser("validate", help="check a scenario file and report the first problem")
    q.add_argument("scenario", help="built-in name or YAML file")
    q.set_defaults(func=_cmd_validate)

    q = sub.add_parser("map", help="mapping run: drive the base and save a map_server map")
    scenario_args(q)
    q.add_argument("--out", default="out/map", help="output folder (default: out/map)")
    q.add_argument("--resolution", type=float, default=0.025, help="cell size in m")
    q.set_defaults(func=_cmd_map)

    def frame_args(q: argparse.ArgumentParser) -> None:
        q.add_argument("--rgb", default=None, help="colour image (PNG/JPEG)")
        q.add_argument("--depth", default=None, help="16-bit PNG (--depth-scale) or .npy in m")
        q.add_argument("--camera-info", default=None, help="JSON: fx, fy, cx, cy [, T_world_cam]")
        q.add_argument("--bag", default=None, help="or a ROS 2 bag (folder, .mcap or .db3) with")
        q.add_argument("--rgb-topic", default=None, help="its colour Image/CompressedImage topic,")
        q.add_argument("--depth-topic", default=None, help="its depth Image topic (16UC1, 32FC1),")
        q.add_argument("--info-topic", default=None, help="its CameraInfo topic")
        q.add_argument(
            "--frame-index", type=int, default=0, help="which colour message of the bag (default 0)"
        )
        q.add_argument(
            "--depth-scale", type=float, default=0.001, help="m per 16-bit depth unit (0.001)"
        )
        q.add_argument("--model", default=None, help="built-in container type, e.g. 'RL-KLT 6147'")
        q.add_argument("--size", default=None, help="or the outer size L,W,H in m")

    q = sub.add_parser("detect-container", help="detect containers in a real or rendered frame")
    frame_args(q)
    q.add_argument("--out", default="out/detect", help="folder for the overlay image")
    q.set_defaults(func=_cmd_detect_container)

    q = sub.add_parser("segment", help="segment a container's parts and rank their grasps")
    frame_args(q)
    q.add_argument("--kind", default="support", help="the parts: support or pipe (default support)")
    q.add_argument("--out", default="out/segment", help="folder for the overlay image")
    q.set_defaults(func=_cmd_segment)

    q = sub.add_parser("export-urdf", help="write a robot of the twin as URDF with its meshes")
    q.add_argument(
        "--robot", default="kmr_iiwa", help="built-in robot or robot.yaml (default: kmr_iiwa)"
    )
    q.add_argument("--out", default="out/urdf", help="output folder (default: out/urdf)")
    q.add_argument(
        "--mesh-uri",
        default=None,
        help="prefix of the mesh file names in the URDF, e.g. package://kmr_iiwa_description/"
        "meshes/ (default: meshes/, relative to the URDF)",
    )
    q.set_defaults(func=_cmd_export_urdf)

    q = sub.add_parser("train-recognizer", help="render CAD depth and train the variant CNN")
    q.add_argument("--samples-per-variant", type=int, default=10000)
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--out", default="out/recognizer", help="folder for the weights")
    q.set_defaults(func=_cmd_train_recognizer)

    q = sub.add_parser("replan-demo", help="the paper's Fig. 9: replanning around a new obstacle")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--out", default="out/replan", help="output folder")
    q.set_defaults(func=_cmd_replan_demo)

    q = sub.add_parser("bench", help="run a benchmark suite and write its JSON results")
    q.add_argument(
        "suite",
        choices=[*SUITES, "report"],
        help="suite to run ('report' rewrites benchmarks/README.md from the JSON files)",
    )
    q.add_argument("--n", type=int, default=None, help="problems/episodes (default: suite's)")
    q.add_argument("--seed", type=int, default=0, help="seed of the problem set (default: 0)")
    q.add_argument("--json", type=Path, default=None, help="write results to this JSON file")
    q.add_argument(
        "--jobs", type=int, default=1, help="worker processes, for suites that can (replanning)"
    )
    q.add_argument("--replayable", action="store_true", help=REPLAYABLE_HELP + " (mission)")
    q.add_argument(
        "--robot",
        type=Path,
        default=None,
        help="planning: any robot's URDF (with --problems: MoveIt problem files)",
    )
    q.add_argument("--srdf", type=Path, default=None, help="planning: the robot's SRDF")
    q.add_argument(
        "--problems",
        type=Path,
        default=None,
        help="planning: a folder of sceneNNNN.yaml + requestNNNN.yaml (or of such "
        "folders, one per scene)",
    )
    q.add_argument("--root", default=None, help="planning: the arm's root link (default: SRDF)")
    q.add_argument("--tip", default=None, help="planning: the arm's tip link (default: SRDF)")
    q.set_defaults(func=_cmd_bench)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``kittingbot`` command."""
    try:
        args = build_parser().parse_args(argv)
        func: Callable[[argparse.Namespace], int] = args.func
        return func(args)
    except InputError as e:
        err_console.print(f"[red]error:[/red] {e}", highlight=False, soft_wrap=True)
        return 2
    except KittingbotError as e:
        err_console.print(f"[red]failed:[/red] {e}", highlight=False, soft_wrap=True)
        return 1


if __name__ == "__main__":
    sys.exit(main())
