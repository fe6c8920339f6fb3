"""The command line: help, one-sentence errors for bad input, exit codes."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from kittingbot.cli import main


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "kittingbot.cli", *args], capture_output=True, text=True, timeout=60
    )


def test_help_lists_subcommands() -> None:
    out = run("--help")
    assert out.returncode == 0
    for cmd in ("demo", "render", "validate", "bench", "scenarios"):
        assert cmd in out.stdout


def test_unknown_flag_is_one_sentence() -> None:
    out = run("render", "--out", "/tmp/unused", "--bogus", "1")
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
    assert "--bogus" in out.stderr


def test_bad_scenario_names_file_line_and_field(tmp_path: Path) -> None:
    from kittingbot.config import loader

    lines = (Path(loader.__file__).parent / "scenarios" / "showcase.yaml").read_text().splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("  wall_height_m"))
    lines.insert(at, "  colour: red")
    bad = tmp_path / "bad.yaml"
    bad.write_text("\n".join(lines) + "\n")
    out = run("validate", str(bad))
    assert out.returncode == 2
    msg = out.stderr.strip()
    assert "Traceback" not in msg and len(msg.splitlines()) == 1
    assert "bad.yaml" in msg and f"line {at + 1}" in msg and "room.colour" in msg


def test_bad_override_is_reported(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", "showcase"]) == 0
    code = main(["render", "--out", "/tmp/unused", "--set", "sim.timestep_s=fast"])
    assert code == 2
    assert "sim.timestep_s" in capsys.readouterr().err


def test_replayable_is_refused_by_a_suite_without_it(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "planning", "--n", "1", "--replayable"]) == 2
    err = capsys.readouterr().err
    assert "'--replayable'" in err and "planning" in err and len(err.strip().splitlines()) == 1


def test_problem_file_options_are_checked(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    assert main(["bench", "planning", "--robot", str(tmp_path / "none.urdf"),
                 "--problems", str(tmp_path)]) == 2  # fmt: skip
    assert "none.urdf does not exist" in capsys.readouterr().err
    assert main(["bench", "sim", "--robot", str(tmp_path), "--problems", str(tmp_path)]) == 2
    assert "bench planning --robot URDF --problems DIR" in capsys.readouterr().err
