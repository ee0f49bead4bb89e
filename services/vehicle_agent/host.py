"""An agent process's node: hosts vehicle agents and steps them in lockstep with the clock.

On ``Tick k`` it waits until it holds every sensing frame and every V2X message of tick k-1 (the
tick message says how many there are: the barrier counts, it never sleeps), builds one perception
of the world, steps each of its vehicles in id order, publishes the vehicles' V2X messages and then
its frame of tick k. Which process hosts a vehicle never changes a result: an agent's step depends
only on its own state, the perception and its inbox in (sender, sequence) order.
"""

from __future__ import annotations

import logging
from collections import defaultdict

from shared.bus import Bus, Delivery
from shared.geometry import World
from shared.messages import End, Frame, Tick, Topics, V2X, decode_or_log, encode
from shared.params import RunConfig
from shared.perception import Perception
from shared.strategies import make_strategy

from .agent import VehicleAgent

log = logging.getLogger("rowsim.vehicle_agent")


class AgentHost:
    def __init__(self, config: RunConfig, bus: Bus, run_id: str, host_id: str):
        if not host_id or "/" in host_id:
            raise ValueError(f"host id must be a non-empty key chunk, got {host_id!r}")
        self.config = config
        self.bus = bus
        self.topics = Topics(run_id)
        self.host_id = host_id
        self.world = World(config.model)
        self.strategy = make_strategy(config.strategy, self.world)
        self.agents: dict[int, VehicleAgent] = {}
        self.ticks: dict[int, Tick] = {}
        self.frames: dict[int, dict[str, Frame]] = defaultdict(dict)
        self.v2x: dict[int, list[V2X]] = defaultdict(list)
        self.next_tick = 1
        self.done = False
        self.malformed = 0

    def start(self) -> None:
        for prefix in (self.topics.tick, self.topics.end, self.topics.frames, self.topics.v2x):
            self.bus.subscribe(prefix)
        self.bus.declare_alive(self.topics.alive_of(self.host_id))

    def handle(self, d: Delivery) -> None:
        if d.alive is not None:
            return
        msg = decode_or_log(d.payload, d.topic, log)
        if msg is None:
            self.malformed += 1
            return
        if isinstance(msg, Tick):
            self.ticks.setdefault(msg.tick, msg)
        elif isinstance(msg, Frame):
            if msg.tick >= self.next_tick - 1:
                self.frames[msg.tick].setdefault(msg.host, msg)
        elif isinstance(msg, V2X):
            if msg.tick >= self.next_tick - 1:
                self.v2x[msg.tick].append(msg)
        elif isinstance(msg, End):
            self.done = True
            return
        self._advance()

    def _ready(self, tick: Tick) -> bool:
        prev = tick.tick - 1
        return len(self.frames.get(prev, ())) >= tick.expect_frames and len(self.v2x.get(prev, ())) >= tick.expect_v2x

    def _advance(self) -> None:
        while (tick := self.ticks.get(self.next_tick)) is not None and self._ready(tick):
            self._step(tick)
            self.frames.pop(tick.tick - 1, None)
            self.v2x.pop(tick.tick - 1, None)
            del self.ticks[tick.tick]
            self.next_tick += 1

    def _step(self, tick: Tick) -> None:
        k = tick.tick
        p = self.config.model
        t_start = (k - 1) * p.dt_s
        prev_frames = self.frames.get(k - 1, {})
        view = Perception((r for f in prev_frames.values() for r in f.records), self.world)
        inboxes: dict[int, list[V2X]] = defaultdict(list)
        for m in self.v2x.get(k - 1, ()):
            for r in m.receivers:
                if r in self.agents:
                    inboxes[r].append(m)
        records, events, outbox = [], [], []
        for vid in sorted(self.agents):
            inbox = sorted(inboxes.get(vid, ()), key=lambda m: (m.sender, m.seq))
            res = self.agents[vid].step(k, t_start, view, inbox)
            events.extend(res.events)
            outbox.extend(res.outbox)
            if res.record is None:
                del self.agents[vid]
            else:
                records.append(res.record)
        for sp in tick.spawns:
            if sp.host == self.host_id:
                agent = VehicleAgent(
                    sp.vehicle_id, sp.lane_in, sp.movement, sp.arrival_s, sp.speed_mps,
                    self.world, self.strategy, self.config.seed,
                )
                self.agents[sp.vehicle_id] = agent
                records.append(agent.record())
        records.sort(key=lambda r: r.vehicle_id)
        for m in outbox:
            self.bus.publish(self.topics.v2x_of(m.kind, m.sender), encode(m))
        self.bus.publish(
            self.topics.frame(self.host_id), encode(Frame(k, self.host_id, tuple(records), tuple(events), len(outbox)))
        )
