"""The Panda and MotionBenchMaker problems of ``<repo>/../shared/planning`` for tests (skipped
with a message when that folder is absent)."""

from __future__ import annotations

from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "planning"
PANDA = SHARED / "panda"
URDF = PANDA / "panda.urdf"
SRDF = PANDA / "panda.srdf"
MBM = SHARED / "mbm"


def need_panda() -> None:
    """Skip the calling test when the shared Panda files are not beside the checkout."""
    if not URDF.exists() or not SRDF.exists():
        pytest.skip(f"no Panda description at {PANDA} (shared/ beside the checkout)")
