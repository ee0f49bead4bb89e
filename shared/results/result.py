"""What a run produced, as a value: :class:`RunResult`, made by the recorder
(:meth:`~shared.results.recording.Recorder.result`) and read by everything that reports a run —
the result files (``outputs``), the metrics service's store (``ingest``), the CLI — so that none
of them reaches into the recorder's state.

A result of an unfinished run is a snapshot of the figures so far (``done`` is false); the
recorder goes on without changing it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

from shared.config import RunConfig
from shared.protocol.messages import End
from shared.results.channel_stats import ChannelSummary
from shared.results.metrics import VehicleRow


def no_violations() -> dict:
    """The protocol violations of a run that had none (or none that can be seen: SUMO's)."""
    return {"total": 0, "by_kind": {}, "first": []}


@dataclass
class Count:
    messages: int = 0
    bytes: int = 0
    receivers: int = 0

    def add(self, size: int, receivers: int = 0) -> None:
        """One more message of ``size`` bytes, reaching ``receivers`` vehicles."""
        self.messages += 1
        self.bytes += size
        self.receivers += receivers

    def to_dict(self, with_receivers: bool = True) -> dict:
        d = {"messages": self.messages, "bytes": self.bytes}
        if with_receivers:
            d["receivers"] = self.receivers
        return d


class TraceRow(NamedTuple):
    """One vehicle's state at one tick, as the recorder kept it (a replay's and trace.csv's row)."""

    t_s: float
    vehicle_id: int
    lane_in: int
    movement: str
    s_m: float
    speed_mps: float
    accel_mps2: float


class V2XRow(NamedTuple):
    """One V2X message as counted: the tick it was sent in, its kind, sender, receivers, encoded bytes."""

    tick: int
    kind: str
    sender: int
    receivers: tuple[int, ...]
    bytes: int


class RunProgress(NamedTuple):
    """The few figures a progress line shows, cheap to take after every tick."""

    t_s: float  # simulated time processed so far
    on_road: int
    arrived: int
    exited: int


@dataclass(frozen=True)
class RunResult:
    """The figures of one run as the recorder saw them on the wire (copies, never live views)."""

    run_id: str
    config: RunConfig
    vehicles: Mapping[int, VehicleRow]  # by id, in the order vehicles arrived
    v2x: Mapping[str, Count]  # by kind: messages, bytes, receivers
    sensing: Count  # one per vehicle state in a frame, with its encoded bytes
    transport: Mapping[str, Count]  # info, tick, frame, takeover, end: depend on the process layout
    malformed: int  # payloads that did not decode, dropped
    v2x_dropped: Mapping[str, int]  # by kind: V2X messages a receiving vehicle dropped (once per receiver)
    notes: Mapping[str, int]  # junction entries by their note (tie-break, deadlock break, …)
    safety: dict  # the safety checker's verdict: safe, ticks_checked, violations, first_violations
    checks: dict  # cross-checks against the agents' own reports (Recorder.checks)
    end: End | None  # the clock's End, once it has been seen
    last_tick: int  # last tick fully processed
    on_road: int  # vehicles in the last processed tick's frames
    failed_hosts: tuple[str, ...]  # agent processes the clock declared failed, in order
    trace: tuple[TraceRow, ...] | None  # every vehicle's state at every tick; None unless kept
    v2x_log: tuple[V2XRow, ...] | None = None  # every V2X message counted, in arrival order; None unless kept
    channel: ChannelSummary = field(
        default_factory=ChannelSummary
    )  # what the V2X channel did (shared.results.channel_stats)
    #: protocol violations the recorder saw (shared.protocol.acceptance): total, by_kind, first
    protocol_violations: dict = field(default_factory=no_violations)
    #: what the safety verdict was computed from: frames_of (processes), ticks, protocol_violations, trusted
    safety_basis: dict = field(default_factory=dict)

    @property
    def done(self) -> bool:
        """The run has ended and its last tick has been processed."""
        return self.end is not None and self.last_tick >= self.end.last_tick

    @property
    def safe(self) -> bool:
        return self.safety["safe"]

    @property
    def t_s(self) -> float:
        return self.last_tick * self.config.model.dt_s

    @property
    def v2x_observed(self) -> int:
        return sum(c.messages for c in self.v2x.values())
