"""Work in spawned worker processes: a function mapped over items in order, and a process let
run on every core."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from typing import TypeVar

T = TypeVar("T")
R = TypeVar("R")


def use_every_core() -> None:
    """Let this process run on every core (the suite runner pins its own process to one, and
    spawned workers inherit that)."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, range(os.cpu_count() or 1))


def map_in_processes(
    fn: Callable[[T], R],
    items: Iterable[T],
    jobs: int,
    initializer: Callable[..., None] = use_every_core,
    initargs: tuple[object, ...] = (),
) -> Iterator[R]:
    """``fn`` over ``items`` in order: in this process (``jobs`` ≤ 1, ``initializer`` not called)
    or over ``jobs`` spawned processes, each set up once by ``initializer(*initargs)`` (which
    should call :func:`use_every_core`). ``fn`` must be a module-level function."""
    if jobs <= 1:
        yield from map(fn, items)
        return
    mp = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(jobs, mp, initializer, initargs) as pool:
        yield from pool.map(fn, items)
