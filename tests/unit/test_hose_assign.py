"""Choosing the joins of hose pieces as a whole (:func:`assign_joins`): the set of least total
cost under the constraints, not the cheapest join first — on hand-made candidate joins."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from kittingbot.perception.segmentation.hose_pieces import Join, assign_joins


def root(parent: list[int], k: int) -> int:
    """Root of ``k`` in the union-find forest ``parent``."""
    while parent[k] != k:
        k = parent[k]
    return k


def brute_force(
    pairs: list[Join], length: list[float], max_length: float, bridge: float = 0.0
) -> float:
    """Least total cost over all subsets of ``pairs`` that use each end once, close no cycle,
    keep every chain within ``max_length`` and join a piece shorter than ``bridge`` at both
    ends only between two ends that are one of ``pairs`` themselves."""
    likely = {frozenset(((i, ei), (j, ej))) for _, _, i, ei, j, ej in pairs}
    best = 0.0
    for r in range(1, len(pairs) + 1):
        for sub in itertools.combinations(pairs, r):
            ends = [e for _, _, i, ei, j, ej in sub for e in ((i, ei), (j, ej))]
            if len(set(ends)) < len(ends):
                continue
            partner: dict[tuple[int, int], tuple[int, int]] = {}
            for _, _, i, ei, j, ej in sub:
                partner[(i, ei)], partner[(j, ej)] = (j, ej), (i, ei)
            if any(
                length[k] < bridge
                and (k, 0) in partner
                and (k, 1) in partner
                and frozenset((partner[(k, 0)], partner[(k, 1)])) not in likely
                for k in range(len(length))
            ):
                continue
            parent = list(range(len(length)))
            chain = list(length)

            ok = True
            for _, gap, i, _, j, _ in sub:
                ri, rj = root(parent, i), root(parent, j)
                if ri == rj or chain[ri] + chain[rj] + gap > max_length:
                    ok = False
                    break
                parent[rj] = ri
                chain[ri] += chain[rj] + gap
            if ok:
                best = min(best, sum(q[0] for q in sub))
    return best


def test_two_likely_joins_beat_the_single_likeliest_one() -> None:
    # a short patch (piece 1) between two hoses: its end 1.0 is the likeliest partner of
    # piece 0's end and of piece 3's end. Taken cheapest first, 0.1–1.0 (−5) blocks both
    # 0.1–2.0 and 3.1–1.0 (−4.5 each); together those two are likelier (−9 < −5).
    pairs: list[Join] = [
        (-5.0, 0.05, 0, 1, 1, 0),
        (-4.5, 0.06, 0, 1, 2, 0),
        (-4.5, 0.05, 3, 1, 1, 0),
    ]
    length = [0.1, 0.02, 0.1, 0.1]
    assert assign_joins(pairs, length, 1.0) == [pairs[2], pairs[1]]  # in order of cost
    # cut off after the first node the search keeps the joins taken cheapest first
    assert assign_joins(pairs, length, 1.0, max_nodes=1) == [pairs[0]]


def test_assign_joins_finds_the_least_total_cost_of_random_candidates() -> None:
    rng = np.random.default_rng(4)
    for _ in range(30):
        n = int(rng.integers(3, 7))
        length = list(rng.uniform(0.01, 0.15, n))
        ends = [(k, e) for k in range(n) for e in (0, 1)]
        pairs: list[Join] = []
        for a, b in itertools.combinations(ends, 2):
            if a[0] != b[0] and rng.random() < 0.35:
                pairs.append(
                    (float(-rng.uniform(0.5, 10.0)), float(rng.uniform(0.02, 0.2)), *a, *b)
                )
        pairs = pairs[:9]
        bridge = float(rng.choice([0.0, 0.06]))
        taken = assign_joins(pairs, length, 0.38, bridge)
        used = [e for _, _, i, ei, j, ej in taken for e in ((i, ei), (j, ej))]
        assert len(set(used)) == len(used)
        assert sum(q[0] for q in taken) == pytest.approx(
            brute_force(pairs, length, 0.38, bridge), abs=1e-9
        )


def test_a_short_patch_bridges_only_ends_that_could_be_joined_directly() -> None:
    # piece 1 is a 2 cm patch between pieces 0 and 2; its joins to both are likely
    pairs: list[Join] = [(-5.0, 0.05, 0, 1, 1, 0), (-4.0, 0.05, 1, 1, 2, 0)]
    length = [0.1, 0.02, 0.1]
    # without the ends 0.1 and 2.0 being a candidate join themselves, the patch takes one side
    assert assign_joins(pairs, length, 1.0, bridge=0.06) == [pairs[0]]
    assert assign_joins(pairs, length, 1.0) == pairs  # no bridge rule: both
    # as a candidate join, 0.1–2.0 lets the patch bridge them (−9 beats −1)
    direct: Join = (-1.0, 0.12, 0, 1, 2, 0)
    assert assign_joins([*pairs, direct], length, 1.0, bridge=0.06) == pairs
    # a longer middle piece is not held to it
    assert assign_joins(pairs, [0.1, 0.08, 0.1], 1.0, bridge=0.06) == pairs
