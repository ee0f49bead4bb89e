"""An agent process's node: hosts vehicle agents and steps them in lockstep with the clock.

On ``Tick k`` it waits until it holds every sensing frame and every V2X message of tick k-1 (the
tick message says how many there are: the barrier counts, it never sleeps), builds one perception
of the world, steps each of its vehicles in id order, publishes the vehicles' V2X messages and then
its frame of tick k. Which process hosts a vehicle never changes a result: an agent's step depends
only on its own state, the perception and its inbox in (sender, sequence) order.

Fault tolerance: after its frame it publishes a :class:`~shared.protocol.messages.Checkpoint` of its agents
(for the clock only). On a :class:`~shared.protocol.messages.Takeover` naming it the adopter, it rebuilds a
failed process's agents from their states after tick k-1 and redoes that process's part of tick k
— the same V2X messages, frame and checkpoint, bit for bit — then hosts those vehicles. That is
why it keeps the frames and V2X messages of one tick more than it needs for itself, and why V2X
messages are kept by (sender, sequence): a redone message replaces nothing and counts once. The
barrier counts a sender's messages only in sequence (:mod:`shared.protocol.sequence`), so that a
message no frame reported cannot stand in for one still on its way. A
process that learns it has been declared failed (a tick without it, or a takeover of it) stops.

What it believes (issue 17): everything it receives goes through the acceptance rules of
:mod:`shared.protocol.acceptance` first — a part of a process only from that process or its
adopter, V2X messages only from vehicles their publisher hosts, ticks in turn — so the barrier
counts only accepted messages. It publishes under its own keys (``frame/<it>``,
``v2x/<it>/<kind>/<sender>``, ``ckpt/<it>``), a redone part too (the payload says whose part it
is), all of one part as one sample on ``part/<it>`` (:mod:`shared.protocol.parts`). A protocol
violation is counted (``violations``) and never acted upon; on a tick with two different frames
of one part, or two different ``Tick`` messages, it does not step (which copy is true cannot be
told; the clock fails the run).
"""

from __future__ import annotations

import logging
from collections import defaultdict
from operator import itemgetter
from typing import Final

from shared.bus import Bus, Delivery
from shared.config import RunConfig
from shared.model.geometry import World
from shared.model.perception import Perception
from shared.model.records import RecordFields, VehicleEvent
from shared.protocol.acceptance import Acceptance, Violations
from shared.protocol.delivery import Deliveries
from shared.protocol.messages import V2X, Checkpoint, Encoder, End, Frame, Message, Takeover, Tick, decode_or_log
from shared.protocol.parts import PartReader, encode_part
from shared.protocol.sequence import InSequence
from shared.protocol.statecodec import StateError, join_states, unpack_states
from shared.protocol.topics import FRAME, MANAGER_HOST, Topics
from shared.protocol.topics import V2X as V2X_CHANNEL
from shared.strategies import REGISTRY, make_strategy
from shared.strategies.base import MANAGER_ID

from .agent import DecodeCache, VehicleAgent

log = logging.getLogger("rowsim.vehicle_agent")
_new_tuple: Final = tuple.__new__  # a NamedTuple from its fields' tuple, without its Python-level __new__


class AgentHost:
    def __init__(self, config: RunConfig, bus: Bus, run_id: str, host_id: str, checkpoints: bool = True):
        """``checkpoints``: publish the agents' state every tick, so that another process can take
        them over if this one fails (the clock must be told the same)."""
        if not host_id or "/" in host_id:
            raise ValueError(f"host id must be a non-empty key chunk, got {host_id!r}")
        if host_id == MANAGER_HOST:
            raise ValueError(f"{MANAGER_HOST!r} is the intersection manager's name, not an agent process's")
        self.config = config
        self.decode = decode_or_log  # payload -> message (an in-process run shares a DecodeMemo's)
        self.encoder = Encoder()  # its packer kept, for parts and relays
        self.encode = self.encoder.encode  # message -> payload (in-process: the DecodeMemo keeps it decoded)
        self.bus = bus
        self.topics = Topics(run_id)
        self.host_id = host_id
        self.checkpoints = checkpoints
        self.world = World(config.model)
        self.strategy = make_strategy(config.strategy, self.world, config.params)
        self.bodies = REGISTRY[config.strategy].bodies
        self.agents: dict[int, VehicleAgent] = {}
        self.ticks: dict[int, Tick] = {}  # received, not yet stepped
        self.stepped: dict[int, Tick] = {}  # the last two stepped: who was listed, what to redo
        self.frames: dict[int, dict[str, Frame]] = defaultdict(dict)
        self.v2x: dict[int, dict[tuple[int, int], V2X]] = defaultdict(dict)  # by (sender, seq): once each
        self.v2x_counted: dict[int, InSequence] = defaultdict(InSequence)  # what the barrier counts
        self.takeovers: dict[int, list[Takeover]] = defaultdict(list)  # addressed to this process
        #: every vehicle's V2X messages through the channel (every vehicle's: a takeover needs them)
        self.deliveries = Deliveries(config.channel, config.seed, self.world, lambda r: r >= 0)
        self.redone: set[tuple[int, str]] = set()
        self.next_tick = 1
        self.done = False
        self.removed = False  # declared failed by the clock: its output no longer counts
        self.malformed = 0
        self.accept = Acceptance(self.topics, log, MANAGER_ID)
        self.parts = PartReader(self.topics, self.accept.violations, log, (V2X_CHANNEL, FRAME))

    @property
    def violations(self) -> Violations:
        """The protocol violations this process saw (never acted upon)."""
        return self.accept.violations

    def start(self) -> None:
        t = self.topics
        self.bus.subscribe(t.tick, main=True)  # every tick, the parts relayed in it
        for prefix in (t.end, t.frames, t.v2x, t.takeover):
            self.bus.subscribe(prefix)
        self.bus.declare_alive(self.topics.alive_of(self.host_id))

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
                if self._take(m):
                    return
        self._advance()

    def _take(self, msg: Message) -> bool:
        """Keep an accepted message; True if the process is done with the run."""
        keep_from = self.next_tick - 2  # tick k-1 is kept until tick k+1, in case k must be redone
        if isinstance(msg, Tick):
            if msg.tick >= self.next_tick:
                self.ticks.setdefault(msg.tick, msg)
        elif isinstance(msg, Frame):
            if msg.tick >= keep_from:
                self.frames[msg.tick].setdefault(msg.host, msg)
        elif isinstance(msg, V2X):
            if msg.tick >= keep_from and self.v2x_counted[msg.tick].add(msg.sender, msg.seq):
                self.v2x[msg.tick][(msg.sender, msg.seq)] = msg
        elif isinstance(msg, Takeover):
            if msg.failed == self.host_id:
                self._stop(f"declared failed at tick {msg.tick}")
                return True
            if msg.adopter == self.host_id and msg.tick >= self.next_tick - 1:
                self.takeovers[msg.tick].append(msg)
        elif isinstance(msg, End):
            self.done = True
            return True
        return False

    def _stop(self, why: str) -> None:
        log.error("agent process %s leaves the run: %s", self.host_id, why)
        self.removed = True
        self.done = True

    def _ready(self, tick: Tick) -> bool:
        prev = tick.tick - 1
        if prev in self.accept.contradicted or tick.tick in self.accept.contradicted:
            return False  # which copy is true cannot be told: never step on it (the run fails)
        listed = self.stepped[prev].hosts if prev in self.stepped else ()
        frames = self.frames.get(prev, {})
        v2x = self.v2x_counted.get(prev)
        return (
            sum(1 for h in listed if h in frames) >= tick.expect_frames
            and (v2x.count if v2x is not None else 0) >= tick.expect_v2x
        )

    def _advance(self) -> None:
        while True:
            tick = self.ticks.get(self.next_tick)
            if tick is not None and self.host_id not in tick.hosts:
                self._stop(f"tick {tick.tick} does not list it")
                return
            if tick is not None and self._ready(tick):
                self._play(tick, self.agents, self.host_id)
                del self.ticks[tick.tick]
                self.stepped[tick.tick] = tick
                for old in [k for k in self.stepped if k < tick.tick - 1]:
                    del self.stepped[old]
                self.frames.pop(tick.tick - 2, None)
                self.v2x.pop(tick.tick - 2, None)
                self.v2x_counted.pop(tick.tick - 2, None)
                self.deliveries.forget_before(tick.tick)  # tick k's are kept in case k must be redone
                self.accept.close(tick.tick - 1)
                self.accept.forget_before(tick.tick - 2)
                self.next_tick += 1
                continue
            # a takeover of tick k is redone once this process has stepped k itself
            last = self.next_tick - 1
            pending = self.takeovers.pop(last, None)
            for t in pending or ():
                self._redo(t)
            for old in [k for k in self.takeovers if k < last]:
                del self.takeovers[old]
            if not pending:
                return

    def _redo(self, t: Takeover) -> None:
        if (t.tick, t.host) in self.redone:
            return
        self.redone.add((t.tick, t.host))
        agents: dict[int, VehicleAgent] = {}
        try:
            for blob in t.agents:
                for st in unpack_states(blob):
                    a = VehicleAgent.from_state(st, self.world, self.strategy, self.config.seed, self.bodies)
                    agents[a.vehicle_id] = a
        except StateError as exc:
            log.error("cannot take over %s at tick %d: %s", t.host, t.tick, exc)
            self.malformed += 1
            return
        if agents.keys() & self.agents.keys():
            log.error("takeover of %s at tick %d holds vehicles this process already hosts", t.host, t.tick)
            return
        log.warning("%s redoes tick %d of %s (%d vehicles)", self.host_id, t.tick, t.host, len(agents))
        self._play(self.stepped[t.tick], agents, t.host)
        self.agents.update(agents)

    def _play(self, tick: Tick, agents: dict[int, VehicleAgent], identity: str) -> None:
        """Step ``agents`` over ``tick`` as the part of ``identity`` and publish what that part sends."""
        k = tick.tick
        p = self.config.model
        t_start = (k - 1) * p.dt_s
        prev_frames = self.frames.get(k - 1, {})
        listed = self.stepped[k - 1].hosts if k - 1 in self.stepped else ()
        view = Perception([r for h in listed if h in prev_frames for r in prev_frames[h].records], self.world)
        listed_before = self.stepped[k - 2].hosts if k - 2 in self.stepped else ()
        start = self.frames.get(k - 2, {})  # the positions the channel reads: at the start of tick k-1
        self.deliveries.admit(
            k - 1,
            self.v2x.get(k - 1, {}).values(),
            lambda: (r for h in listed_before if h in start for r in start[h].records),
        )
        inboxes = self.deliveries.due(k)
        records: list[RecordFields] = []  # plain tuples (what a frame is packed from; decoding makes VehicleRecords)
        events: list[VehicleEvent] = []
        outbox: list[V2X] = []
        decoded: DecodeCache = {}  # each message's body decoded once, whoever receives it
        for vid in sorted(agents):
            inbox = inboxes.get(vid, ())  # in (tick sent, sender, seq) order
            record, happened, sent = agents[vid].step(k, t_start, view, inbox, decoded)
            if happened:
                events.extend(happened)
            if sent:
                outbox.extend(sent)
            if record is None:
                del agents[vid]
            else:
                records.append(record)
        stepped = len(records)  # these are in id order: the agents were stepped so
        for sp in tick.spawns:
            if sp.host == identity:
                agent = VehicleAgent(
                    sp.vehicle_id,
                    sp.lane_in,
                    sp.movement,
                    sp.arrival_s,
                    sp.speed_mps,
                    self.world,
                    self.strategy,
                    self.config.seed,
                    self.bodies,
                )
                agents[sp.vehicle_id] = agent
                records.append(agent.record_fields())
        if len(records) > stepped:  # a vehicle spawned: in id order with the others
            records.sort(key=itemgetter(0))
        t, me = self.topics, self.host_id
        part = [(t.v2x_of(me, m.kind, m.sender), self.encode(m)) for m in outbox]
        frame = _new_tuple(Frame, (k, identity, tuple(records), tuple(events), len(outbox)))  # Frame(...), cheaper
        part.append((t.frame(me), self.encode(frame)))
        if self.checkpoints:
            encoder = self.encoder  # the agents pack their kinematic fields with its packer
            blob = join_states([agents[vid].packed_state(encoder) for vid in sorted(agents)])  # = pack_states(state())
            part.append((t.checkpoint(me), self.encode(Checkpoint(k, identity, me, blob))))
        self.bus.publish(t.part(me), encode_part(t, part, self.encoder))  # one sample (shared.protocol.parts)
