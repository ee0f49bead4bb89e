"""The recorder: watches a run's traffic on the bus and turns it into results.

It is a passive subscriber (it is not part of the tick barrier): it buffers what arrives, in any
order, and processes tick k once it holds ``Tick k`` and the frame of every process that tick
lists. It counts every message by channel and kind with its encoded bytes (V2X also with the
receivers it reached; sensing per vehicle state, in the bytes that state takes on the wire),
feeds every tick to the independent safety checker, builds the vehicle table and, optionally,
the trace of body poses and the list of V2X messages (what a replay needs). It also counts, by
kind, the V2X messages their receivers dropped (the agents report each in their frame as a
``v2x_dropped`` event).

After a takeover (an agent process failed and another redid its part of a tick) some V2X messages
and frames arrive twice, identical: a V2X message is counted once per (tick, sender, sequence)
(a tick is complete once its frames' count of messages is in, each sender's in sequence:
:mod:`shared.protocol.sequence`), and a tick's frames are the first one of each process its
``Tick`` lists. Checkpoints are simulation control for the clock; the recorder does not
subscribe to them.

Everything it counts has passed the acceptance rules of :mod:`shared.protocol.acceptance` (issue
17): a forged message is never counted nor fed to the safety checker; it is a protocol violation,
counted by kind (``RunResult.protocol_violations``), and ``RunResult.safety_basis`` says what the
safety verdict was computed from (whose frames, how many ticks) and whether any violation makes it
untrustworthy.
"""

from __future__ import annotations

import dataclasses
import logging
from collections import defaultdict
from typing import Final

from shared.bus import Delivery, Liveliness
from shared.config import RunConfig
from shared.model.geometry import World
from shared.model.perception import by_id
from shared.model.records import TICK_NOTE, V2X_DROPPED, VehicleRecord
from shared.protocol.acceptance import WATCHER_FUTURE_TICKS, Acceptance
from shared.protocol.messages import V2X, End, Frame, RunInfo, Takeover, Tick, decode_or_log, packb
from shared.protocol.parts import PartReader
from shared.protocol.sequence import InSequence
from shared.protocol.topics import FRAME, Topics
from shared.protocol.topics import V2X as V2X_CHANNEL
from shared.results.channel_stats import ChannelStats
from shared.results.metrics import VehicleRow
from shared.results.result import Count, RunProgress, RunResult, TraceRow, V2XRow
from shared.results.safety import SafetyChecker
from shared.strategies import REGISTRY
from shared.strategies.base import MANAGER_ID

log = logging.getLogger("rowsim.recorder")
_new_tuple: Final = tuple.__new__  # a NamedTuple from its fields' tuple, without its Python-level __new__


def _int_size(n: int) -> int:
    """``len(packb(n))`` of an int (bytes): msgpack's smallest format that holds it."""
    if n >= 0:
        return 1 if n < 0x80 else 2 if n <= 0xFF else 3 if n <= 0xFFFF else 5 if n <= 0xFFFFFFFF else 9
    return 1 if n >= -32 else 2 if n >= -0x80 else 3 if n >= -0x8000 else 5 if n >= -0x80000000 else 9


def _str_size(text: str) -> int:
    """``len(packb(text))`` of a string (bytes): its UTF-8 and a header of 1, 2, 3 or 5 bytes."""
    b = len(text) if text.isascii() else len(text.encode("utf-8"))
    return b + (1 if b <= 31 else 2 if b <= 0xFF else 3 if b <= 0xFFFF else 5)


def packed_size(x: object) -> int:
    """``len(packb(x))`` (bytes), counted without packing for what records hold — floats (always
    float 64), ints, None, bools, strings — and tuples of those; anything else is packed."""
    if type(x) is float:
        return 9
    if x is None or type(x) is bool:
        return 1
    if type(x) is int:
        return _int_size(x)
    if type(x) is str:
        return _str_size(x)
    if isinstance(x, tuple) and len(x) <= 15:  # a fixarray: one byte of header, then the items
        total = 1
        for item in x:
            total += packed_size(item)
        return total
    return len(packb(x))


def _record_size(r: VehicleRecord) -> int:
    """``len(packb(r))`` of a record (bytes): its fields as an array, counted one by one (floats are
    float 64, ints in their smallest format)."""
    st = r.stopped_since_s
    return 1 + _int_size(r.vehicle_id) + _int_size(r.lane_in) + _str_size(r.movement) + 27 + (1 if st is None else 9)


def packed_items_size(items: tuple) -> int:
    """Bytes the items take packed one by one (``sum(len(packb(x)) for x in items)``); a decoded
    frame's :class:`VehicleRecord` is counted field by field (:func:`_record_size`)."""
    total = 0
    for r in items:
        total += _record_size(r) if isinstance(r, VehicleRecord) else packed_size(r)
    return total


#: Ticks the recorder's acceptance rules keep beyond what judging a V2X message needs
FORGET_AFTER_TICKS: Final = 5


class Recorder:
    def __init__(self, config: RunConfig, run_id: str, keep_trace: bool = False, keep_v2x: bool | None = None):
        self.config = config
        self.decode = decode_or_log  # payload -> message (an in-process run shares a DecodeMemo's)
        self.topics = Topics(run_id)
        self.world = World(config.model)
        self.safety = SafetyChecker(self.world, cross_lane_expected=REGISTRY[config.strategy].reference)
        self.keep_trace = keep_trace
        self.trace: list[TraceRow] = []
        #: every V2X message counted, with its tick (a replay's arrows); default: as ``keep_trace``
        self.keep_v2x = keep_trace if keep_v2x is None else keep_v2x
        self.v2x_log: list[V2XRow] = []
        self.vehicles: dict[int, VehicleRow] = {}
        self.v2x: dict[str, Count] = defaultdict(Count)
        self.sensing = Count()  # per vehicle state published: the same whatever the process layout
        self.transport: dict[str, Count] = defaultdict(Count)  # frames, ticks, end: depend on the layout
        self.malformed = 0
        self._ticks: dict[int, Tick] = {}
        self._frames: dict[int, dict[str, tuple[Frame, int]]] = defaultdict(dict)
        self.end: End | None = None
        self.last_tick = 0  # last tick fully processed
        # cross-checks: what the agents say against what this recorder saw or recomputes
        self.v2x_reported = 0  # sum of the frames' v2x_sent
        self.delay_mismatches: list[tuple[int, float, float]] = []  # (vehicle, reported, recomputed)
        self.on_road = 0
        self.notes: dict[str, int] = defaultdict(int)  # junction entries decided by a tie-break, deadlock break
        #: V2X messages the receiving vehicles dropped (body not decoded, kind unknown, refused by
        #: the strategy), by kind: once per receiving vehicle, from the frames' v2x_dropped events
        self.v2x_dropped: dict[str, int] = defaultdict(int)
        # V2X messages seen per tick, until the tick's reported count is in; later copies are redone ones
        self._v2x_seen: dict[int, InSequence] = defaultdict(InSequence)
        self.v2x_in_sequence = 0  # of the V2X messages counted, those in their sender's sequence
        self._v2x_expected: dict[int, int] = {}
        self._v2x_closed: set[int] = set()
        self.v2x_duplicates = 0
        self.takeovers: list[Takeover] = []
        #: what the V2X channel did, recomputed from each complete tick's messages and the frames before it
        self.channel = ChannelStats(config, self.world)
        self._channel_msgs: dict[int, list[tuple[V2X, int]]] = defaultdict(list)
        self._channel_start: dict[int, list[VehicleRecord]] = {0: []}  # by tick: the records after it
        self._ckpt_prefix = self.topics.checkpoints + "/"
        self.accept = Acceptance(self.topics, log, MANAGER_ID, future_ticks=WATCHER_FUTURE_TICKS)
        # the parts' V2X messages and frames come relayed in the ticks; a watcher of every key skips the parts
        self.parts = PartReader(self.topics, self.accept.violations, log, (V2X_CHANNEL, FRAME), parts=False)
        self.frames_of: set[str] = set()  # the processes whose frames the safety checker was fed

    def result(self) -> RunResult:
        """What the run produced so far, as a value (copies: recording on does not change it)."""
        return RunResult(
            run_id=self.topics.run_id,
            config=self.config,
            vehicles={k: dataclasses.replace(r) for k, r in self.vehicles.items()},
            v2x={k: dataclasses.replace(c) for k, c in self.v2x.items()},
            sensing=dataclasses.replace(self.sensing),
            transport={k: dataclasses.replace(c) for k, c in self.transport.items()},
            malformed=self.malformed,
            v2x_dropped=dict(self.v2x_dropped),
            notes=dict(self.notes),
            safety=self.safety.verdict(),
            checks=self.checks(),
            end=self.end,
            last_tick=self.last_tick,
            on_road=self.on_road,
            failed_hosts=tuple(self.failed_hosts),
            trace=tuple(self.trace) if self.keep_trace else None,
            v2x_log=tuple(self.v2x_log) if self.keep_v2x else None,
            channel=self.channel.summary(),
            protocol_violations=self.violations(),
            safety_basis=self.safety_basis(),
        )

    def violations(self) -> dict:
        """The protocol violations seen (``shared.protocol.acceptance``): total, by kind, the first
        few; once the run is over, what is still held and was never accepted counts too."""
        return self.accept.violations.to_dict(self.accept.held_reasons() if self.done else None)

    def safety_basis(self) -> dict:
        """What the safety verdict was computed from: whose frames, how many ticks, and whether
        any protocol violation makes it untrustworthy."""
        total = self.violations()["total"]
        return {
            "frames_of": sorted(self.frames_of),
            "ticks": self.safety.ticks_checked,
            "protocol_violations": total,
            "trusted": total == 0,
        }

    def progress(self) -> RunProgress:
        """The figures of a progress line, without copying anything."""
        exited = sum(1 for r in self.vehicles.values() if r.exit_s is not None)
        return RunProgress(self.t_s, self.on_road, len(self.vehicles), exited)

    @property
    def failed_hosts(self) -> list[str]:
        """Agent processes the clock declared failed, in order."""
        return list(dict.fromkeys(t.failed for t in self.takeovers))

    def subscribe(self, bus) -> None:
        t = self.topics
        bus.subscribe(t.tick, main=True)  # every tick, the parts relayed in it
        for prefix in (t.info, t.end, t.frames, t.v2x, t.takeover):
            bus.subscribe(prefix)

    @property
    def done(self) -> bool:
        return self.end is not None and self.last_tick >= self.end.last_tick

    @property
    def t_s(self) -> float:
        return self.last_tick * self.config.model.dt_s

    def handle(self, d: Delivery) -> None:
        if isinstance(d, Liveliness) or d.topic.startswith(self._ckpt_prefix):
            return
        samples = self.parts.expand(d.topic, d.payload)  # a tick with the parts relayed: V2X, frames
        if samples is None:
            self.malformed += 1
            return
        for topic, payload in samples:
            msg = self.decode(payload, topic, log)
            if msg is None:
                self.malformed += 1
                continue
            for m, wire in self.accept.admit(topic, msg, payload):  # what the acceptance rules let through
                self._take(m, len(wire))
        self._advance()
        # V2X messages of an open tick t are judged by the frames of t-1: keep those, and a few
        # ticks more for a redone copy whose Takeover is late (what is held is judged when forgotten)
        self.accept.forget_before(min(self._v2x_expected, default=self.last_tick + 1) - 1 - FORGET_AFTER_TICKS)

    def _take(self, msg, size: int) -> None:
        """Keep an accepted message of ``size`` bytes on the wire."""
        if isinstance(msg, V2X):
            self._count_v2x(msg, size)
        elif isinstance(msg, Tick):
            self.transport["tick"].add(size)
            self._ticks.setdefault(msg.tick, msg)
        elif isinstance(msg, Frame):
            if msg.tick > self.last_tick:
                self._frames[msg.tick].setdefault(msg.host, (msg, size))
        elif isinstance(msg, Takeover):
            self.transport["takeover"].add(size)
            self.takeovers.append(msg)
        elif isinstance(msg, End):
            self.transport["end"].add(size)
            self.end = msg
        elif isinstance(msg, RunInfo):
            self.transport["info"].add(size)

    def _count_v2x(self, msg: V2X, size: int) -> None:
        k = msg.tick
        if k in self._v2x_closed:
            self.v2x_duplicates += 1
            return
        seen = self._v2x_seen[k]
        before = seen.count
        if not seen.add(msg.sender, msg.seq):
            self.v2x_duplicates += 1
            return
        self.v2x_in_sequence += seen.count - before
        size += self.config.channel.v2x_security_bytes  # the per-message security overhead, if any
        self.v2x[msg.kind].add(size, len(msg.receivers))
        self._channel_msgs[k].append((msg, size))
        if self.keep_v2x:
            self.v2x_log.append(_new_tuple(V2XRow, (k, msg.kind, msg.sender, msg.receivers, size)))  # V2XRow(...)
        self._close_v2x(k)

    def _close_v2x(self, k: int) -> None:
        """Once every V2X message tick ``k``'s frames reported is in, later ones are copies."""
        seen = self._v2x_seen.get(k)
        if k in self._v2x_expected and (seen.count if seen is not None else 0) >= self._v2x_expected[k]:
            self._v2x_closed.add(k)
            self.accept.close(k)
            self._v2x_seen.pop(k, None)
            del self._v2x_expected[k]
            self._admit_channel()

    def _admit_channel(self) -> None:
        """Every complete tick, in order, through the channel's statistics."""
        while (k := self.channel.admitted_through + 1) in self._v2x_closed and k - 1 in self._channel_start:
            self.channel.admit(k, self._channel_msgs.pop(k, []), self._channel_start.pop(k - 1))

    @property
    def settled(self) -> bool:
        """Ended, and every V2X message the agents reported has arrived (nothing orders the last
        tick's V2X messages against its frames); counted in sequence, as the agents' barrier does."""
        return self.done and self.v2x_in_sequence >= self.v2x_reported

    @property
    def v2x_observed(self) -> int:
        return sum(c.messages for c in self.v2x.values())

    def checks(self) -> dict:
        """Cross-checks of a finished run: counts seen on the wire against what agents reported,
        delays recomputed here against the agents' own."""
        ok = self.v2x_observed == self.v2x_reported and not self.delay_mismatches and self.malformed == 0
        return {
            "ok": ok,
            "v2x_observed": self.v2x_observed,
            "v2x_reported": self.v2x_reported,
            "delay_mismatches": len(self.delay_mismatches),
            "first_delay_mismatches": [list(m) for m in self.delay_mismatches[:10]],
            "malformed_messages": self.malformed,
        }

    def _advance(self) -> None:
        while True:
            k = self.last_tick + 1
            tick = self._ticks.get(k)
            if tick is None:
                return
            frames = self._frames.get(k, {})
            if any(h not in frames for h in tick.hosts):
                return
            self._process(tick, [frames[h] for h in tick.hosts])
            self._ticks.pop(k)
            self._frames.pop(k, None)
            self.last_tick = k

    def _process(self, tick: Tick, frames: list[tuple[Frame, int]]) -> None:
        for a in tick.arrivals:
            path = self.world.path(a.lane_in, a.movement)
            self.vehicles[a.vehicle_id] = VehicleRow(
                a.vehicle_id, a.lane_in, a.movement, a.arrival_s, path.length, path.free_flow_s
            )
        for sp in tick.spawns:
            row = self.vehicles.get(sp.vehicle_id)
            if row is not None:
                row.insert_s = tick.t_s
        records: list[VehicleRecord] = []
        self._v2x_expected[tick.tick] = sum(frame.v2x_sent for frame, _ in frames)
        for frame, size in frames:
            self.frames_of.add(frame.host)
            self.transport["frame"].add(size)
            self.sensing.messages += len(frame.records)
            self.sensing.bytes += packed_items_size(frame.records)
            self.v2x_reported += frame.v2x_sent
            records.extend(frame.records)
            for ev in frame.events:
                if ev.kind == V2X_DROPPED:
                    self.v2x_dropped[ev.detail] += 1
                    continue
                if ev.kind == TICK_NOTE:
                    self.notes[ev.detail] += 1
                    continue
                row = self.vehicles.get(ev.vehicle_id)
                if row is None:
                    continue
                if ev.kind == "exit":
                    row.exit_s = ev.t_s
                    delay = row.delay_until(ev.t_s)
                    if abs(delay - ev.value) > 1e-6 and len(self.delay_mismatches) < 1000:
                        self.delay_mismatches.append((ev.vehicle_id, ev.value, delay))
                elif ev.kind == "enter_junction":
                    row.enter_junction_s = ev.t_s
                    row.note = ev.detail
                    if ev.detail:
                        self.notes[ev.detail] += 1
        records = by_id(records)  # one agent process's frame is in id order already
        self._channel_start[tick.tick] = records
        self._close_v2x(tick.tick)
        self.safety.check(tick.t_s, records)
        self.on_road = len(records)
        if self.keep_trace:
            t_s = tick.t_s
            self.trace.extend(
                [
                    _new_tuple(TraceRow, (t_s, r.vehicle_id, r.lane_in, r.movement, r.s_m, r.speed_mps, r.accel_mps2))
                    for r in records
                ]
            )  # TraceRow(...), without its Python-level __new__
