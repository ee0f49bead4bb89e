"""What the V2X channel did in a run, recomputed by the recorder from what crossed the bus.

The channel's decisions are pure functions of the seed and the message (:mod:`shared.model.channel`),
so the recorder puts every tick's V2X messages through its own :class:`~shared.model.channel.Channel`,
for every receiver, and gets the decisions the receiving processes took — without any process
reporting them. Counted per (message, receiver) pair, by kind:

- ``receivers``: pairs sent; ``delivered``: pairs the channel delivered (at any delay — whether
  the receiver was still there to read it is the receiver's business); ``lost``: pairs it lost
  (out of range, by the reception table, or by the loss chain); ``delayed``: delivered pairs that
  arrived later than the next tick.

And the **channel load**: for each vehicle present at the start of a tick, the V2X bytes sent in
that tick (with the security overhead) by senders within ``v2x_range_m`` of it (every sender if no
range is set, itself included), as a share of ``v2x_capacity_bps``: its mean over (vehicle, tick)
pairs and its peak.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from shared.config import RunConfig
from shared.model.channel import INFRASTRUCTURE_XY, Channel, positions
from shared.model.geometry import World
from shared.model.records import VehicleRecord
from shared.protocol.bodies import is_retransmission
from shared.protocol.messages import V2X


@dataclass
class LinkCount:
    """(message, receiver) pairs of one kind: sent, delivered, lost, delivered late."""

    receivers: int = 0
    delivered: int = 0
    lost: int = 0
    delayed: int = 0

    def to_dict(self) -> dict:
        return {"receivers": self.receivers, "delivered": self.delivered, "lost": self.lost, "delayed": self.delayed}


@dataclass(frozen=True)
class ChannelSummary:
    """The channel's figures of a run (a copy, never a live view)."""

    by_kind: dict[str, LinkCount] = field(default_factory=dict)
    retransmissions: int = 0  # messages marked as retransmissions
    load_samples: int = 0  # (vehicle, tick) pairs
    load_bytes_sum: int = 0  # over those pairs: bytes offered in one tick in range
    load_bytes_peak: int = 0

    def load_share(self, bytes_per_tick: float, config: RunConfig) -> float:
        """A load of ``bytes_per_tick`` as a share of the channel's capacity."""
        return bytes_per_tick * 8 / config.model.dt_s / config.channel.v2x_capacity_bps

    def to_dict(self, config: RunConfig) -> dict:
        """The summary's ``v2x_channel`` figures."""
        total = LinkCount()
        for c in self.by_kind.values():
            total.receivers += c.receivers
            total.delivered += c.delivered
            total.lost += c.lost
            total.delayed += c.delayed
        mean = self.load_bytes_sum / self.load_samples if self.load_samples else 0.0
        return {
            "by_kind": {k: c.to_dict() for k, c in sorted(self.by_kind.items())},
            **total.to_dict(),
            "loss_rate": round(total.lost / total.receivers, 9) if total.receivers else 0.0,
            "retransmissions": self.retransmissions,
            "load_mean_share": round(self.load_share(mean, config), 9),
            "load_peak_share": round(self.load_share(self.load_bytes_peak, config), 9),
            "load_mean_bps": round(mean * 8 / config.model.dt_s, 3),
            "load_peak_bps": round(self.load_bytes_peak * 8 / config.model.dt_s, 3),
        }


class ChannelStats:
    """Puts each complete tick's V2X messages through the channel, in tick order, and counts what
    it did and the load it carried."""

    def __init__(self, config: RunConfig, world: World):
        self.config = config
        self.world = world
        self.channel = Channel(config.channel, config.seed)
        self.admitted_through = 0
        self.by_kind: dict[str, LinkCount] = defaultdict(LinkCount)
        self.retransmissions = 0
        self.load_samples = 0
        self.load_bytes_sum = 0
        self.load_bytes_peak = 0

    def admit(self, tick: int, messages: Sequence[tuple[V2X, int]], start: Sequence[VehicleRecord]) -> None:
        """The messages of ``tick`` with their counted bytes (once per tick, in tick order);
        ``start``: the vehicles' records at the start of ``tick`` (the frames of tick − 1)."""
        if tick != self.admitted_through + 1:
            raise RuntimeError(f"channel statistics: tick {tick} after {self.admitted_through}")
        self.admitted_through = tick
        if not messages:  # a quiet tick (every tick of RSS, most of the others): what _load counts of it
            self.load_samples += len(start)  # each hears 0 bytes (the peak stays what it was, >= 0)
            return
        needs = self.channel.needs_positions or self.config.channel.v2x_range_m > 0  # read only for messages
        where = positions(start, self.world) if needs else {}
        for m, _ in sorted(messages, key=lambda ms: (ms[0].sender, ms[0].seq)):
            c = self.by_kind[m.kind]
            c.receivers += len(m.receivers)
            self.retransmissions += is_retransmission(m.kind)
            for at in self.channel.send(tick, m.sender, m.kind, m.seq, m.receivers, where):
                if at is None:
                    c.lost += 1
                else:
                    c.delivered += 1
                    c.delayed += at > tick + 1
        self._load(messages, start, where)

    def _load(self, messages: Sequence[tuple[V2X, int]], start: Sequence[VehicleRecord], where: dict) -> None:
        """The bytes each vehicle present at the start of the tick hears in it."""
        if not start:
            return
        n = len(start)
        if not self.config.channel.v2x_range_m > 0:  # everyone hears everything (admit: messages there are)
            total = sum(size for _, size in messages)
            self.load_samples += n
            self.load_bytes_sum += n * total
            self.load_bytes_peak = max(self.load_bytes_peak, total)
            return
        sizes = np.array([size for _, size in messages], dtype=np.int64)
        rx = np.array([where[r.vehicle_id] for r in start])
        tx = np.array([where.get(m.sender, INFRASTRUCTURE_XY) for m, _ in messages])
        known = np.array([m.sender in where or m.sender < 0 for m, _ in messages])
        d2 = ((rx[:, None, :] - tx[None, :, :]) ** 2).sum(axis=2)
        heard = (d2 <= self.config.channel.v2x_range_m**2) & known[None, :]
        loads = heard.astype(np.int64) @ sizes
        self.load_samples += n
        self.load_bytes_sum += int(loads.sum())
        self.load_bytes_peak = max(self.load_bytes_peak, int(loads.max()))

    def summary(self) -> ChannelSummary:
        """A copy of the figures so far."""
        return ChannelSummary(
            {k: LinkCount(**c.to_dict()) for k, c in self.by_kind.items()},
            self.retransmissions,
            self.load_samples,
            self.load_bytes_sum,
            self.load_bytes_peak,
        )
