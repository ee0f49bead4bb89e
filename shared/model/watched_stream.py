"""A random stream that notes its use: a vehicle agent's checkpoint reads the stream's state only
after something may have drawn from it.

Reading the state of numpy's PCG64 (``bit_generator.state``) costs about 3 µs: it builds a dict of
two 128-bit integers. A checkpoint needs it every tick, and an agent's strategy draws on few ticks
(RWA's and MCTS's on about 1 in 500, the others' never), so reading it every tick cost more than
stepping the vehicle (issue 16).
"""

from __future__ import annotations

from typing import Any

import numpy as np


class WatchedStream:
    """``generator`` behind a gate that notes any use of it.

    Every use of a generator starts with reading one of its attributes: a draw method, its
    ``bit_generator`` (to draw from or to set its state). Each such read through this object sets
    :attr:`used`, so ``used`` is False only if nothing touched the generator since it was cleared.
    The reader of the state clears it (``VehicleAgent.packed_state``), through :attr:`generator`,
    which does not set it. A holder of the bare generator or of its bit generator could draw
    unseen: the gate hands them out only to the one call that reads them (a strategy's memory
    cannot keep one: the checkpoint codec refuses both).
    """

    __slots__ = ("generator", "used")

    def __init__(self, generator: np.random.Generator) -> None:
        self.generator = generator
        self.used = True  # nothing read yet: the first reader reads the state

    def __getattr__(self, name: str) -> Any:
        # only names that are not the slots above come here
        self.used = True
        return getattr(self.generator, name)

    def __repr__(self) -> str:
        return f"WatchedStream({self.generator!r}, used={self.used})"
