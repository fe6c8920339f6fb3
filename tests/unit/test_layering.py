"""DESIGN.md layering: imports point down the declared package order, and perception, planning,
navigation and mission never need mujoco."""

import ast
import subprocess
import sys
import textwrap
from pathlib import Path

import kittingbot

PACKAGE_ORDER: tuple[frozenset[str], ...] = tuple(
    frozenset(layer.split())
    for layer in (
        "core",
        "config",
        "assets",
        "sensors",
        "sim",
        "perception",
        "planning navigation",
        "execution",
        "mission",
        "io",
        "apps",
        "report bench",
        "cli",
    )
)
"""The packages from the bottom up; a package imports only from layers below its own (packages
of one layer do not import each other)."""

ALGORITHM_PACKAGES = ("perception", "planning", "navigation", "mission", "core", "config")

SCRIPT = textwrap.dedent(
    """
    import importlib, importlib.abc, pkgutil, sys

    class Block(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name == "mujoco" or name.startswith("mujoco."):
                raise ImportError("mujoco is blocked in this test")
            return None

    sys.meta_path.insert(0, Block())
    import kittingbot
    for pkg_name in {packages!r}:
        pkg = importlib.import_module("kittingbot." + pkg_name)
        for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
            importlib.import_module(info.name)
    assert "mujoco" not in sys.modules
    print("ok")
    """
)


def test_algorithm_layers_import_without_mujoco() -> None:
    code = SCRIPT.format(packages=ALGORITHM_PACKAGES)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().endswith("ok")


def test_block_really_blocks() -> None:
    """The blocker itself works: importing mujoco under it fails (so the test above can fail)."""
    code = SCRIPT.format(packages=()) + "\nimport mujoco\n"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode != 0 and "blocked" in out.stderr


def _layer(package: str) -> int:
    for i, layer in enumerate(PACKAGE_ORDER):
        if package in layer:
            return i
    raise AssertionError(f"package {package!r} is in no layer of PACKAGE_ORDER")


def _imported_packages(path: Path) -> set[str]:
    """The kittingbot packages (first name below kittingbot) that ``path`` imports."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        found |= {n.split(".")[1] for n in names if n.startswith("kittingbot.")}
    return found


def test_imports_point_down_the_declared_package_order() -> None:
    root = Path(kittingbot.__file__).parent
    wrong = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root)
        if rel.parts == ("__init__.py",):
            continue
        own = rel.parts[0].removesuffix(".py")
        for target in _imported_packages(path) - {own}:
            if _layer(target) >= _layer(own):
                wrong.append(f"{rel} imports kittingbot.{target}")
    assert not wrong, "imports against the package order:\n" + "\n".join(wrong)


def test_the_order_check_sees_an_upward_import(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("from kittingbot.mission import run_mission\nimport kittingbot.core.rng\n")
    assert _imported_packages(bad) == {"mission", "core"}
    assert _layer("mission") > _layer("planning")
