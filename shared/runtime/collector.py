"""The cyclic garbage collector's pace while a simulation runs.

A tick builds and drops tens of thousands of small containers (records, messages, tuples), and
CPython's default runs a young-generation collection every 700 of them, each walking whatever is
still alive — so most collections find nothing to free and the survivors are walked again in the
older generations. With a young threshold of :data:`YOUNG_THRESHOLD` a 60 s MCTS run at λ = 800
executed 4.2 % fewer instructions (turning the collector off altogether: 4.5 %; callgrind,
docs/benchmarks.md). Reference cycles are still collected, only less often: memory stays bounded.
Collections free memory and nothing else, so results are the same bit for bit.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager

#: container allocations (net of frees) between two young-generation collections while a run is
#: played (CPython's default: 700); the older generations keep their own thresholds
YOUNG_THRESHOLD = 100_000


@contextmanager
def fewer_collections(young: int = YOUNG_THRESHOLD) -> Iterator[None]:
    """Within the block, collect the young generation every ``young`` allocations at most; the
    thresholds as they were are restored on the way out (never lowered: a caller's own higher
    setting, or a disabled collector, stands)."""
    if young < 1:
        raise ValueError(f"young must be at least 1, got {young}")
    before = gc.get_threshold()
    if before[0] == 0 or before[0] >= young:  # off, or already as sparse: leave it
        yield
        return
    gc.set_threshold(young, *before[1:])
    try:
        yield
    finally:
        gc.set_threshold(*before)
