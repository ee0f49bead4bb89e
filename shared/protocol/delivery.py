"""V2X envelopes through the channel (:mod:`shared.model.channel`): which message is in which
receiver's inbox in which tick.

A node shows its :class:`Deliveries` every tick's V2X messages once, in tick order, as soon as the
tick is complete (the lockstep barrier); the deliveries then hold each message for each receiver
until the tick it arrives in — so a message delayed by the channel outlives the one-tick window in
which nodes keep the V2X messages themselves. The decisions are pure functions of the seed and the
message, so every node that admits the same ticks (every agent process sees every V2X message)
holds the same deliveries for every receiver, including those of a process it may have to take
over.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Iterable

from shared.model.channel import XY, Channel, ChannelParams, positions
from shared.model.geometry import World
from shared.model.records import VehicleRecord
from shared.protocol.messages import V2X


class Deliveries:
    """The V2X messages due in each tick, by receiver, for the receivers ``wanted`` selects."""

    def __init__(self, params: ChannelParams, seed: int, world: World, wanted: Callable[[int], bool]):
        self.channel = Channel(params, seed)
        self.world = world
        self.wanted = wanted
        self.admitted_through = 0  # the last tick whose messages went through the channel
        self._due: dict[int, dict[int, list[V2X]]] = defaultdict(lambda: defaultdict(list))

    def admit(self, tick: int, messages: Iterable[V2X], start_records: Callable[[], Iterable[VehicleRecord]]) -> None:
        """Put the messages of ``tick`` through the channel (once per tick, in tick order).
        ``start_records``: the vehicles' records at the start of ``tick`` (the frames of tick − 1),
        read only if the channel needs positions."""
        if tick <= self.admitted_through:
            return
        if tick != self.admitted_through + 1:
            raise RuntimeError(f"channel: tick {tick} admitted after {self.admitted_through}")
        self.admitted_through = tick
        where: dict[int, XY] = positions(start_records(), self.world) if self.channel.needs_positions else {}
        for m in sorted(messages, key=lambda m: (m.sender, m.seq)):
            wanted = [r for r in m.receivers if self.wanted(r)]
            for r, at in zip(wanted, self.channel.send(tick, m.sender, m.kind, m.seq, wanted, where)):
                if at is not None:
                    self._due[at][r].append(m)

    def due(self, tick: int) -> dict[int, list[V2X]]:
        """Receiver → the messages in its inbox in ``tick``, in (tick sent, sender, seq) order."""
        return {r: sorted(ms, key=lambda m: (m.tick, m.sender, m.seq)) for r, ms in self._due.get(tick, {}).items()}

    def forget_before(self, tick: int) -> None:
        """Drop what was due before ``tick`` (no longer needed, not even to redo a tick)."""
        for t in [t for t in self._due if t < tick]:
            del self._due[t]
