"""Suite ``planning`` on any robot and problem folder (``--robot URDF --problems DIR``).

``kittingbot bench planning --robot URDF [--srdf SRDF] --problems DIR``.

Problems are MoveIt problem files (:mod:`kittingbot.planning.moveit`; e.g. MotionBenchMaker's),
one folder per scene (or DIR itself). The arm runs from the root to the tip of the request's
planning group's chain in the SRDF (without an SRDF: from the URDF's root link to the child of
the last goal joint); joints off the chain take their start values; the scene's allowed
collision matrix and the SRDF name the self-collision pairs left out. Mesh collision objects
become covering spheres for the planner. Each planner (SMTO; OMPL RRTConnect on the same
collision model) is timed on its planning call (CPU time, after JIT warm-up), then every
returned trajectory is checked on the true geometry — the URDF's meshes and the scene's shapes,
exact mesh collision with FCL and MuJoCo's kinematics, densely, and joint limits
(:class:`~kittingbot.bench.mesh_check.MeshTrajectoryChecker`). A success passes both;
``invalid_returned`` counts trajectories a planner returned that the check rejects (must be 0).

Metrics per scene and overall: ``success_rate``, ``time_ms_median``, ``time_ms_p95``,
``invalid_returned``, ``path_length_rad_median`` (joint-space length of successful paths);
also over the first half of each scene's problems (``dev``, where settings were tuned) and the
second half (``heldout``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from rich.console import Console

from kittingbot.bench.mesh_check import MeshTrajectoryChecker
from kittingbot.bench.results import SuiteResult, summary
from kittingbot.core.errors import InputError
from kittingbot.core.rng import make_rng
from kittingbot.core.transforms import T_from_Rt
from kittingbot.planning import (
    JointGoal,
    PlanningProblem,
    PoseGoal,
    Primitives,
    RobotModel,
    build_problem,
    warm_up,
)
from kittingbot.planning.baselines import solve_rrtconnect
from kittingbot.planning.moveit import MotionProblem, load_problem_folder, problem_folders
from kittingbot.planning.primitives import PRIM_SPHERE
from kittingbot.planning.records import PlanResult
from kittingbot.planning.robot_model import load_urdf
from kittingbot.planning.robot_model.mesh_spheres import fit_array_spheres
from kittingbot.planning.robot_model.srdf import read_chain
from kittingbot.planning.smto import solve
from kittingbot.planning.trajectory import densify

F64 = NDArray[np.float64]

PLANNERS = ("smto", "rrtconnect")
MARGIN = 0.0
"""m added to the fitted spheres (they already hold every point of the link meshes)."""
METRICS = ("success_rate", "time_ms_median", "time_ms_p95", "invalid_returned",
           "path_length_rad_median")  # fmt: skip

Solver = Callable[[PlanningProblem, np.random.Generator], PlanResult]
SOLVERS: dict[str, Solver] = {
    "smto": lambda p, r: solve(p, r),
    "rrtconnect": lambda p, r: solve_rrtconnect(p, r),
}


@dataclass(frozen=True)
class Run:
    """One planner on one problem: planner status/reason, CPU and wall time (s), the
    independent check's verdict and reason, the path length (rad) of a returned path."""

    planner: str
    status: str
    reason: str
    cpu_s: float
    wall_s: float
    check_ok: bool
    check_reason: str
    path_rad: float

    @property
    def returned(self) -> bool:
        """The planner returned a trajectory."""
        return self.status == "success"

    @property
    def success(self) -> bool:
        """Returned and accepted by the independent check."""
        return self.returned and self.check_ok


class RobotSetup:
    """The robot of a problem set: its URDF, SRDF, chain and planning models per problem
    (joints off the chain and allowed pairs differ from problem to problem)."""

    def __init__(self, urdf: Path, srdf: Path | None, root: str | None, tip: str | None):
        self.urdf, self.srdf = Path(urdf), (Path(srdf) if srdf is not None else None)
        self.root, self.tip = root, tip
        self._models: dict[tuple[object, ...], RobotModel] = {}

    def chain(self, p: MotionProblem) -> tuple[str, str]:
        """Root and tip link of the arm for problem p."""
        if self.root and self.tip:
            return self.root, self.tip
        if self.srdf is not None and p.group:
            ch = read_chain(self.srdf, p.group)
            if ch is not None:
                return self.root or ch[0], self.tip or ch[1]
        import xml.etree.ElementTree as ET

        u = ET.parse(self.urdf).getroot()
        child = {j.get("name"): j.find("child").get("link") for j in u.findall("joint")}  # type: ignore[union-attr]
        parents = {j.find("child").get("link"): j.find("parent").get("link")  # type: ignore[union-attr]
                   for j in u.findall("joint")}  # fmt: skip
        links = [lk.get("name") for lk in u.findall("link")]
        root = self.root or next(lk for lk in links if lk not in parents)
        goal = list((p.goal_joints or {}).keys())
        if self.tip:
            return str(root), self.tip
        if not goal:
            raise InputError(f"{p.name}: a pose goal needs --tip or an SRDF group chain")
        depth = {}
        for j in goal:
            x, d = child.get(j), 0
            while x in parents:
                x, d = parents[x], d + 1
            depth[j] = d
        return str(root), str(child[max(goal, key=lambda j: depth[j])])

    def model(self, p: MotionProblem) -> RobotModel:
        """The planning model for problem p (cached per chain, held joints and allowed pairs)."""
        root, tip = self.chain(p)
        key = (root, tip, tuple(sorted((k, round(v, 9)) for k, v in p.start.items())),
               tuple(sorted(tuple(sorted(a)) for a in p.allowed)))  # fmt: skip
        if key not in self._models:
            self._models[key] = load_urdf(
                self.urdf, root, tip, joint_values=p.start, srdf=self.srdf,
                excluded_pairs=p.allowed, margin=MARGIN,
            )  # fmt: skip
        return self._models[key]

    def checker(self, p: MotionProblem, model: RobotModel) -> MeshTrajectoryChecker:
        """The independent mesh checker of problem p."""
        return MeshTrajectoryChecker(
            self.urdf, model.joint_names, p.objects, T_world_root=p.T_world_root,
            joint_values=p.start, srdf=self.srdf, allowed=p.allowed,
        )  # fmt: skip


def mesh_obstacles(p: MotionProblem) -> Primitives:
    """The problem's mesh objects as covering spheres (world frame)."""
    kinds, Ts, sizes, names = [], [], [], []
    for o in p.mesh_objects():
        for k, s in enumerate(fit_array_spheres(o.vertices, o.faces)):
            kinds.append(PRIM_SPHERE)
            Ts.append(o.T_world_shape @ T_from_Rt(np.eye(3), s[:3]))
            sizes.append([s[3], 0.0, 0.0])
            names.append(f"{o.name}/sphere{k}")
    if not kinds:
        return Primitives.empty()
    return Primitives(np.array(kinds), np.stack(Ts), np.array(sizes, float), tuple(names))


def planning_problem(
    setup: RobotSetup, p: MotionProblem, rng: np.random.Generator
) -> PlanningProblem:
    """SMTO's problem for a problem file (start, goal, obstacles, base pose)."""
    model = setup.model(p)
    missing = [j for j in model.joint_names if j not in p.start]
    if missing:
        raise InputError(f"{p.name}: the start state lacks joint {missing[0]!r}")
    q0 = np.array([p.start[j] for j in model.joint_names])
    goal: JointGoal | PoseGoal
    if p.goal_joints is not None:
        lacking = [j for j in model.joint_names if j not in p.goal_joints]
        if lacking:
            raise InputError(f"{p.name}: the joint goal lacks joint {lacking[0]!r}")
        goal = JointGoal(np.array([p.goal_joints[j] for j in model.joint_names]))
    else:
        assert p.goal_pose is not None
        if p.goal_pose.link != setup.chain(p)[1]:
            raise InputError(f"{p.name}: the pose goal is for link {p.goal_pose.link!r}, not "
                             f"the tip {setup.chain(p)[1]!r}")  # fmt: skip
        goal = PoseGoal(p.goal_pose.T_world_link)
    obstacles = p.primitives().concat(mesh_obstacles(p))
    return build_problem(model, q0, goal, rng, T_world_root=p.T_world_root, obstacles=obstacles)


def path_length(traj_positions: F64) -> float:
    """Joint-space length (rad, Euclidean) of a path through configurations (m, n)."""
    return float(np.linalg.norm(np.diff(traj_positions, axis=0), axis=1).sum())


def run_one(name: str, problem: PlanningProblem, rng: np.random.Generator,
            checker: MeshTrajectoryChecker) -> Run:  # fmt: skip
    """Plan with ``name`` (timed), then check the returned trajectory on the meshes."""
    res = SOLVERS[name](problem, rng)
    if res.trajectory is None:
        return Run(name, res.status.value, res.reason, res.cpu_time_s, res.time_total_s,
                   False, "", float("nan"))  # fmt: skip
    rep = checker.check(res.trajectory)
    _, qs = densify(res.trajectory, 0.01)
    return Run(name, res.status.value, res.reason, res.cpu_time_s, res.time_total_s, rep.ok,
               rep.reason, path_length(qs))  # fmt: skip


def metrics(runs: list[Run]) -> dict[str, float | int]:
    """The suite's metrics of one planner's runs."""
    ok = [r.success for r in runs]
    return {
        "success_rate": float(np.mean(ok)) if ok else float("nan"),
        "time_ms_median": summary([1e3 * r.cpu_s for r in runs])["median"],
        "time_ms_p95": summary([1e3 * r.cpu_s for r in runs])["p95"],
        "invalid_returned": int(sum(r.returned and not r.check_ok for r in runs)),
        "path_length_rad_median": summary([r.path_rad for r in runs if r.success])["median"],
    }


def run(
    n: int | None,
    seed: int,
    console: Console,
    *,
    robot: Path,
    problems: Path,
    srdf: Path | None = None,
    root: str | None = None,
    tip: str | None = None,
) -> SuiteResult:
    """The first ``n`` problems (default all) of each scene folder under ``problems``, planned
    by each of ``PLANNERS`` (seeded by ``seed``) and checked on the meshes."""
    t_start = time.perf_counter()
    setup = RobotSetup(robot, srdf, root, tip)
    scenes = {f.name: load_problem_folder(f)[:n] for f in problem_folders(problems)}
    rng = make_rng(seed)
    records: list[tuple[str, int, int, tuple[Run, ...]]] = []  # scene, index, count, runs
    warmed = False
    for scene, plist in scenes.items():
        for i, mp in enumerate(plist):
            pb = planning_problem(setup, mp, rng)
            checker = setup.checker(mp, pb.model)
            if not warmed:
                warm_up(pb.model)
                for name in PLANNERS:
                    SOLVERS[name](pb, make_rng(0))
                warmed = True
            runs = tuple(run_one(name, pb, rng, checker) for name in PLANNERS)
            records.append((scene, i, len(plist), runs))
        done = [r for r in records if r[0] == scene]
        console.print(f"planning {scene}: {len(done)} problems; success " + ", ".join(
            f"{p} {100 * np.mean([r[3][k].success for r in done]):.0f} %"
            for k, p in enumerate(PLANNERS)))  # fmt: skip
    out: dict[str, float | int] = {"problems": len(records)}
    groups: dict[str, list[tuple[str, int, int, tuple[Run, ...]]]] = {"all": records}
    groups["dev"] = [r for r in records if r[1] < r[2] // 2]
    groups["heldout"] = [r for r in records if r[1] >= r[2] // 2]
    for scene in scenes:
        groups[scene] = [r for r in records if r[0] == scene]
    for g, recs in groups.items():
        for k, p in enumerate(PLANNERS):
            for key, v in metrics([r[3][k] for r in recs]).items():
                out[f"{p}_{key}" if g == "all" else f"{g}/{p}_{key}"] = v
    out["suite_wall_s"] = time.perf_counter() - t_start
    details: dict[str, object] = {
        "robot": str(robot),
        "srdf": str(srdf) if srdf else None,
        "problems": str(problems),
        "scenes": {s: len(v) for s, v in scenes.items()},
        "time_is": "CPU time of the planning call (one core), failures included",
        "failures": [
            {
                "scene": s,
                "problem": i,
                "planner": r.planner,
                "status": r.status,
                "reason": r.reason or r.check_reason,
            }
            for s, i, _, runs in records
            for r in runs
            if not r.success
        ],
    }
    return SuiteResult("planning_problems", len(records), seed, out, details)
