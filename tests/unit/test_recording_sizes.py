"""The recorder's byte counts: one packing per frame gives what packing each record alone gives."""

from __future__ import annotations

import random

import pytest

from shared.results.recording import packb, packed_items_size


@pytest.mark.parametrize("n", [0, 1, 15, 16, 17, 300, 65535, 65536])
def test_packed_items_size_is_the_sum_of_each_items_packing(n: int) -> None:
    rng = random.Random(n)
    items = tuple(
        (
            i * 977,
            rng.choice([0, 1, 2, 3]),
            "LSR"[i % 3],
            rng.random() * 300,
            rng.random() * 14,
            -1.5,
            None if i % 2 else 2.0,
        )
        for i in range(n)
    )
    assert packed_items_size(items) == sum(len(packb(r)) for r in items)
