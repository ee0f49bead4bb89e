"""What a strategy is: a pure decision over a vehicle's own state, its perception and its inbox."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple, Protocol

import numpy as np

from shared.model.geometry import Path
from shared.model.perception import Perception
from shared.protocol.messages import V2X


class Ego(NamedTuple):
    """A vehicle's knowledge of itself at the start of a tick."""

    vehicle_id: int
    path: Path
    s_m: float
    speed_mps: float
    t_s: float  # start of the tick
    tick: int


class Outgoing(NamedTuple):
    """A V2X transmission a strategy asks for; the agent stamps sender, tick and sequence."""

    kind: str
    receivers: tuple[int, ...]
    body: tuple


class Decision(NamedTuple):
    accel_mps2: float
    messages: tuple[Outgoing, ...] = ()
    #: handed back to the strategy at the next tick; it goes into the agent's checkpoints, so it
    #: must be built from plain values and types registered with shared.protocol.statecodec.register
    memory: Any = None
    note: str = ""  # recorded on the vehicle's junction-entry event (e.g. a tie-break)


class Strategy(Protocol):
    name: str

    def decide(
        self, ego: Ego, view: Perception, inbox: Sequence[V2X], memory: Any, rng: np.random.Generator
    ) -> Decision:
        """The acceleration (m/s²) for this tick and the V2X messages to send.

        ``inbox`` holds the V2X messages addressed to this vehicle during the previous tick, in a
        total order (sender, sequence); ``rng`` is the vehicle's own seeded stream. No I/O, no
        clock, no other randomness.
        """
