"""Episodes in worker processes: same results in the same order, workers on every core."""

from __future__ import annotations

import os

import pytest

from kittingbot.core.parallel import map_in_processes


def test_results_keep_the_order_of_the_items_in_one_process_or_several() -> None:
    items = [3, -1, 4, -1, -5, 9, -2, 6]
    assert list(map_in_processes(abs, items, 1)) == [3, 1, 4, 1, 5, 9, 2, 6]
    assert list(map_in_processes(abs, items, 2)) == [3, 1, 4, 1, 5, 9, 2, 6]


@pytest.mark.skipif(
    not hasattr(os, "sched_setaffinity") or len(os.sched_getaffinity(0)) < 2,
    reason="needs CPU affinity and two cores",
)
def test_workers_of_a_process_pinned_to_one_core_may_use_every_core() -> None:
    every = os.sched_getaffinity(0)
    try:
        os.sched_setaffinity(0, {min(every)})  # as the suite runner pins itself
        got = list(map_in_processes(os.sched_getaffinity, [0, 0], 2))
    finally:
        os.sched_setaffinity(0, every)
    assert got == [every, every]
