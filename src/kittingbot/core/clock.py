"""The clock the robot's compute time is read from.

The robot waits while it thinks: the layers above the simulator charge the compute time of
planning, perception and monitoring to the robot's clock, read from a :data:`ComputeClock`.
:func:`cpu_clock` (the default) is this process's CPU time — a computer of the robot's own does
not wait for other programs, as the wall clock of a shared machine does. :func:`frozen_clock`
never advances: a computer infinitely fast, so that a run depends on its seed alone and can be
replayed (its robot times leave the compute out).
"""

from __future__ import annotations

import time
from collections.abc import Callable

ComputeClock = Callable[[], float]
"""A clock in s; only differences between its readings are used."""


def cpu_clock() -> float:
    """This process's CPU time (s)."""
    return time.process_time()


def frozen_clock() -> float:
    """A clock that never advances (0 s)."""
    return 0.0


__all__ = ["ComputeClock", "cpu_clock", "frozen_clock"]
