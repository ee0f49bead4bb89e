"""The intersection manager's node: a lockstep participant that hosts no vehicle.

For a strategy with infrastructure (``StrategySpec.manager``: AIM's reservation manager). The
clock lists it in every ``Tick`` under :data:`~shared.protocol.topics.MANAGER_HOST`, after the
agent processes, and never gives it vehicles nor hands it to a takeover. On ``Tick k`` it waits,
as an agent host does, until it holds every frame and every V2X message of tick k-1 (the tick
says how many: the barrier counts, it never sleeps); it decodes the messages addressed to
:data:`~shared.strategies.base.MANAGER_ID` by the strategy's table of bodies, in (sender,
sequence) order, has the manager logic serve them, and publishes its replies as V2X messages of
tick k, then its ``Frame k`` — no records; a ``v2x_dropped`` event per message it could not take;
how many V2X messages it sent — so that the clock's, the agents' and the recorder's barriers
count its messages like any process's. Then, when the run keeps checkpoints, an empty
``Checkpoint k`` (the clock waits for one from every part; the manager's state is never taken
over: its failure fails the run). Bad input never stops it: a malformed payload is counted
(``malformed``), a body that does not decode is a counted drop. What it receives passes the
acceptance rules of :mod:`shared.protocol.acceptance` first (issue 17); on a contradicted tick it
does not serve.
"""

from __future__ import annotations

import logging
from collections import defaultdict
from collections.abc import Collection

from shared.bus import Bus, Delivery
from shared.config import RunConfig
from shared.model.geometry import World
from shared.model.records import V2X_DROPPED, VehicleEvent, VehicleRecord
from shared.protocol.acceptance import Acceptance
from shared.protocol.bodies import decode_body
from shared.protocol.delivery import Deliveries
from shared.protocol.fields import MessageError
from shared.protocol.messages import V2X, Checkpoint, Encoder, End, Frame, Tick, decode_or_log
from shared.protocol.messages import Message as WireMessage
from shared.protocol.parts import PartReader, encode_part
from shared.protocol.sequence import InSequence
from shared.protocol.statecodec import pack_states
from shared.protocol.topics import FRAME, MANAGER_HOST, Topics
from shared.protocol.topics import V2X as V2X_CHANNEL
from shared.strategies import REGISTRY
from shared.strategies.base import MANAGER_ID, Message

log = logging.getLogger("rowsim.intersection_manager")


class ManagerNode:
    def __init__(
        self,
        config: RunConfig,
        bus: Bus,
        run_id: str,
        checkpoints: bool = True,
        silent_to: Collection[int] = (),
    ):
        """``checkpoints``: publish an (empty) checkpoint every tick, as the clock then expects from
        every part. ``silent_to``: vehicle ids whose replies are never sent (tests: a channel that
        loses every answer to them)."""
        spec = REGISTRY[config.strategy]
        if spec.manager is None:
            raise ValueError(f"strategy {config.strategy!r} has no intersection manager")
        self.config = config
        self.decode = decode_or_log  # payload -> message (an in-process run shares a DecodeMemo's)
        self.encoder = Encoder()  # its packer kept, for parts and relays
        self.encode = self.encoder.encode  # message -> payload (in-process: the DecodeMemo keeps it decoded)
        self.bus = bus
        self.topics = Topics(run_id)
        self.checkpoints = checkpoints
        self.silent_to = frozenset(silent_to)
        self.world = World(config.model)
        self.logic = spec.manager(self.world, config.params)
        self.bodies = spec.bodies
        self.ticks: dict[int, Tick] = {}  # received, not yet served
        self.listed: tuple[str, ...] = ()  # the hosts of the last tick served: whose frames count
        self.frames: dict[int, set[str]] = defaultdict(set)
        self.v2x_counted: dict[int, InSequence] = defaultdict(InSequence)
        self.inbox: dict[int, dict[tuple[int, int], V2X]] = defaultdict(dict)  # addressed to the manager
        #: the messages addressed to the manager through the channel
        self.deliveries = Deliveries(config.channel, config.seed, self.world, lambda r: r == MANAGER_ID)
        #: the vehicles' records of the last two ticks, when the channel reads positions
        self.records: dict[int, list[VehicleRecord]] = defaultdict(list)
        self.next_tick = 1
        self.done = False
        self.malformed = 0
        self.dropped = 0
        self.accept = Acceptance(self.topics, log, MANAGER_ID)
        self.parts = PartReader(self.topics, self.accept.violations, log, (V2X_CHANNEL, FRAME))

    def start(self) -> None:
        # takeovers only for the acceptance rules: an adopter publishes its adopted part's messages
        t = self.topics
        self.bus.subscribe(t.tick, main=True)  # every tick, the parts relayed in it
        for prefix in (t.end, t.frames, t.v2x, t.takeover):
            self.bus.subscribe(prefix)
        self.bus.declare_alive(self.topics.alive_of(MANAGER_HOST))

    def handle(self, d: Delivery) -> None:
        if d.kind != "sample" or self.done:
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
            for m, _ in self.accept.admit(topic, msg, payload):  # what the acceptance rules let through
                if isinstance(m, End):
                    self.done = True
                    return
                self._take(m)
        self._advance()

    def _take(self, msg: WireMessage) -> None:
        keep_from = self.next_tick - 1
        if isinstance(msg, Tick):
            if msg.tick >= self.next_tick:
                self.ticks.setdefault(msg.tick, msg)
        elif isinstance(msg, Frame):
            if msg.tick >= keep_from - 1 and msg.host not in self.frames[msg.tick]:
                self.frames[msg.tick].add(msg.host)
                if self.deliveries.channel.needs_positions:
                    self.records[msg.tick].extend(msg.records)
        elif isinstance(msg, V2X):
            if msg.tick >= keep_from and self.v2x_counted[msg.tick].add(msg.sender, msg.seq):
                if MANAGER_ID in msg.receivers:
                    self.inbox[msg.tick][(msg.sender, msg.seq)] = msg

    def _ready(self, tick: Tick) -> bool:
        if tick.tick - 1 in self.accept.contradicted or tick.tick in self.accept.contradicted:
            return False  # which copy is true cannot be told: never serve on it (the run fails)
        frames = self.frames.get(tick.tick - 1, set())
        v2x = self.v2x_counted.get(tick.tick - 1)
        return (
            sum(1 for h in self.listed if h in frames) >= tick.expect_frames
            and (v2x.count if v2x is not None else 0) >= tick.expect_v2x
        )

    def _advance(self) -> None:
        while True:
            tick = self.ticks.get(self.next_tick)
            if tick is None:
                return
            if MANAGER_HOST not in tick.hosts:
                log.error("tick %d does not list the intersection manager: it leaves the run", tick.tick)
                self.done = True
                return
            if not self._ready(tick):
                return
            self._serve(tick)
            del self.ticks[tick.tick]
            self.listed = tick.hosts
            for table in (self.v2x_counted, self.inbox):
                table.pop(tick.tick - 1, None)
            self.frames.pop(tick.tick - 2, None)  # tick k-1's frames: the channel's positions of tick k+1
            self.records.pop(tick.tick - 2, None)
            self.deliveries.forget_before(tick.tick + 1)
            self.accept.close(tick.tick - 1)
            self.accept.forget_before(tick.tick - 1)
            self.next_tick += 1

    def _read(self, k: int) -> tuple[list[Message], list[VehicleEvent]]:
        """The messages due to the manager in tick ``k`` (sent in k − 1 on an ideal channel), typed,
        in (tick sent, sender, seq) order; and a
        ``v2x_dropped`` event for each that does not decode."""
        t_s = (k - 1) * self.config.model.dt_s
        messages, drops = [], []
        self.deliveries.admit(k - 1, self.inbox.get(k - 1, {}).values(), lambda: self.records.get(k - 2, ()))
        for m in self.deliveries.due(k).get(MANAGER_ID, []):
            sender, seq = m.sender, m.seq
            try:
                messages.append(Message(sender, seq, decode_body(m.kind, m.body, self.bodies), m.tick))
            except MessageError as exc:
                log.warning("the manager drops a %s message from %d (tick %d): %s", m.kind, sender, m.tick, exc)
                drops.append(VehicleEvent(MANAGER_ID, V2X_DROPPED, t_s, m.kind, 0.0))
        return messages, drops

    def _serve(self, tick: Tick) -> None:
        """Serve tick ``tick``: replies, then the frame, then (if kept) the checkpoint."""
        k = tick.tick
        t_s = (k - 1) * self.config.model.dt_s
        messages, events = self._read(k)
        step = self.logic.serve(k, t_s, messages)
        events += [VehicleEvent(MANAGER_ID, V2X_DROPPED, t_s, kind, 0.0) for kind in step.dropped]
        self.dropped += len(events)
        seq = 0
        t = self.topics
        part: list[tuple[str, bytes]] = []
        for out in step.messages:
            if self.silent_to.intersection(out.receivers):
                continue
            m = V2X(out.kind, k, MANAGER_ID, out.receivers, seq, out.body.to_wire())
            part.append((t.v2x_of(MANAGER_HOST, m.kind, MANAGER_ID), self.encode(m)))
            seq += 1
        part.append((t.frame(MANAGER_HOST), self.encode(Frame(k, MANAGER_HOST, (), tuple(events), seq))))
        if self.checkpoints:
            ckpt = Checkpoint(k, MANAGER_HOST, MANAGER_HOST, pack_states(()))
            part.append((t.checkpoint(MANAGER_HOST), self.encode(ckpt)))
        self.bus.publish(t.part(MANAGER_HOST), encode_part(t, part, self.encoder))  # one sample (shared.protocol.parts)
