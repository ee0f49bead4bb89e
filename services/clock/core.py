"""The clock's node: lockstep ticks, the demand and the point queues.

It starts once the expected number of agent processes are alive (Zenoh liveliness), then for each
tick k publishes ``Tick k`` — with the vehicles that arrived and those that leave the point queue,
assigned to a live process by id — and waits for the frame of tick k from every process listed in
it before the next tick. Each frame says how many V2X messages its process sent, so ``Tick k+1``
tells every receiver how much of tick k to wait for: a barrier that counts, not one that sleeps.
The run ends after the demand window once every vehicle has left, or after ``max_drain_s``.
"""

from __future__ import annotations

import json
import logging

from shared.bus import Bus, Delivery
from shared.demand import Arrival, generate
from shared.geometry import World
from shared.messages import ArrivalInfo, End, Frame, RunInfo, Spawn, Tick, Topics, decode_or_log, encode
from shared.params import RunConfig
from shared.point_queue import PointQueues

log = logging.getLogger("rowsim.clock")


def assign_host(vehicle_id: int, hosts: tuple[str, ...]) -> str:
    """The process that hosts a new vehicle: by id over the sorted live processes."""
    return hosts[vehicle_id % len(hosts)]


class ClockCore:
    def __init__(
        self, config: RunConfig, bus: Bus, run_id: str, expect_hosts: int, arrivals: list[Arrival] | None = None
    ):
        """``arrivals`` replaces the Poisson demand with a hand-built scene (tests, examples)."""
        if expect_hosts < 1:
            raise ValueError("the clock needs at least one agent process")
        self.config = config
        self.bus = bus
        self.topics = Topics(run_id)
        self.expect_hosts = expect_hosts
        self.world = World(config.model)
        demand = generate(config.seed, config.rate_veh_per_lane_h, config.duration_s) if arrivals is None else arrivals
        self.queues = PointQueues(demand, self.world)
        self.alive: set[str] = set()
        self.tick: Tick | None = None
        self.frames: dict[int, dict[str, Frame]] = {}
        self.done = False
        self.malformed = 0

    def start(self) -> None:
        self.bus.subscribe(self.topics.frames)
        self.bus.watch_alive(self.topics.alive)

    def handle(self, d: Delivery) -> None:
        if d.alive is not None:
            host = Topics.leaf(d.topic)
            (self.alive.add if d.alive else self.alive.discard)(host)
            if d.alive is False and self.tick is not None and not self.done:
                log.error("agent process %s disappeared during tick %d", host, self.tick.tick)
            if self.tick is None and len(self.alive) >= self.expect_hosts:
                self.bus.publish(self.topics.info, encode(RunInfo(json.dumps(self.config.to_dict()), self.expect_hosts)))
                self._send_tick(1, [], 0)
            return
        msg = decode_or_log(d.payload, d.topic, log)
        if msg is None:
            self.malformed += 1
            return
        if not isinstance(msg, Frame) or self.tick is None or self.done:
            return
        if msg.tick != self.tick.tick or msg.host not in self.tick.hosts:
            log.warning("ignored a frame of tick %d from %s", msg.tick, msg.host)
            return
        got = self.frames.setdefault(msg.tick, {})
        got.setdefault(msg.host, msg)
        if len(got) == len(self.tick.hosts):
            self._finish_tick()

    def _finish_tick(self) -> None:
        tick = self.tick
        frames = self.frames.pop(tick.tick)
        records = [r for f in frames.values() for r in f.records]
        v2x_sent = sum(f.v2x_sent for f in frames.values())
        cfg = self.config
        k = tick.tick
        if k >= cfg.n_demand_ticks and ((not records and self.queues.empty) or k >= cfg.n_max_ticks):
            drained = not records and self.queues.empty
            self.done = True
            self.bus.publish(self.topics.end, encode(End(k, drained, tuple(self.queues.queued_ids()))))
            return
        self._send_tick(k + 1, records, v2x_sent, expect_frames=len(tick.hosts))

    def _send_tick(self, k: int, records, v2x_sent: int, expect_frames: int = 0) -> None:
        dt = self.config.model.dt_s
        t_end = k * dt
        hosts = tuple(sorted(self.alive))
        arrivals = self.queues.arrive_until(t_end)
        spawns = tuple(
            Spawn(a.vehicle_id, assign_host(a.vehicle_id, hosts), a.lane_in, a.movement, a.arrival_s, v)
            for a, v in self.queues.admit(records)
        )
        self.tick = Tick(
            k, t_end, hosts,
            tuple(ArrivalInfo(a.vehicle_id, a.lane_in, a.movement, a.arrival_s) for a in arrivals),
            spawns, expect_frames, v2x_sent,
        )
        self.bus.publish(self.topics.tick, encode(self.tick))
