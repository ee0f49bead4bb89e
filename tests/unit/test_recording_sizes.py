"""The recorder's byte counts: sizes counted without packing are what packing gives."""

from __future__ import annotations

import random

import pytest

from shared.model.records import VehicleRecord
from shared.results.recording import packb, packed_items_size, packed_size

#: every boundary of msgpack's integer and string formats, each side
EDGE_INTS = [0, 1, 127, 128, 255, 256, 65535, 65536, 2**32 - 1, 2**32, 2**63 - 1, 2**64 - 1]
EDGE_INTS += [-1, -32, -33, -128, -129, -32768, -32769, -(2**31), -(2**31) - 1, -(2**63)]
EDGE_STRS = ["", "L", "x" * 31, "x" * 32, "x" * 255, "x" * 256, "x" * 65535, "x" * 65536, "é" * 16, "∞"]


@pytest.mark.parametrize("x", [*EDGE_INTS, *EDGE_STRS, None, True, False, 0.0, -0.0, 1e300, float("nan"), b"ab"])
def test_the_size_of_a_value_is_its_packing_s(x) -> None:
    assert packed_size(x) == len(packb(x))


@pytest.mark.parametrize("n", [0, 1, 15, 16, 17, 300, 65535, 65536])
def test_packed_items_size_is_the_sum_of_each_items_packing(n: int) -> None:
    rng = random.Random(n)
    items = tuple(
        VehicleRecord(
            i * 977 if i % 5 else rng.choice(EDGE_INTS),
            rng.choice([0, 1, 2, 3]),
            "LSR"[i % 3] if i % 7 else rng.choice(EDGE_STRS[:6]),
            rng.random() * 300,
            rng.random() * 14 if i % 11 else 3,  # an int where a float is wanted: held, and packed, as a float
            -1.5,
            None if i % 2 else 2.0,
        )
        for i in range(n)
    )
    assert packed_items_size(items) == sum(len(packb(r)) for r in items)
    fields = tuple(r.fields() for r in items)  # the same records as plain tuples, as agents send them
    assert packed_items_size(fields) == packed_items_size(items)


def test_a_long_tuple_and_other_types_are_packed() -> None:
    for x in [tuple(range(16)), tuple(range(70000)), [1, 2], {"a": 1}, (1, [2, (3, "x")])]:
        assert packed_size(x) == len(packb(x))
