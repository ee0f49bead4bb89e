"""The clock's node: lockstep ticks, the demand and the point queues.

It starts once the expected number of agent processes are alive (Zenoh liveliness), then for each
tick k publishes ``Tick k`` — with the vehicles that arrived and those that leave the point queue,
assigned to a live process by id — and waits for the frame of tick k from every process listed in
it before the next tick. Each frame says how many V2X messages its process sent, so ``Tick k+1``
tells every receiver how much of tick k to wait for: a barrier that counts, not one that sleeps.
The run ends after the demand window once every vehicle has left, or after ``max_drain_s``.
Each process's frame, V2X messages and checkpoint of a tick reach the clock as one sample (its
*part*); the clock relays the frames and V2X messages of the parts it received, unjudged and in
arrival order, inside its next ``Tick`` (or ``End``), which is how the other processes and the
recorder get them (:mod:`shared.protocol.parts`): one delivery a tick for each of them.

Failures (see docs/architecture.md, "Failure handling"). Each process's part of tick k is done
when the clock holds its frame *and* the checkpoint of its agents after tick k from the process
that now hosts them. A process whose liveliness token vanishes, or which is the only one whose
part of the current tick is not done within ``host_timeout_s`` (a frozen process keeps its
token), is declared failed: the tick is held, each part it was responsible for goes to a survivor
(by position over the sorted survivors) in a :class:`~shared.protocol.messages.Takeover` carrying the
agents' states after tick k-1, and the survivor redoes that part. The failed process is never
listed again.

A strategy with infrastructure (``StrategySpec.manager``: AIM) has an intersection manager in its
run, under the fixed name :data:`~shared.protocol.topics.MANAGER_HOST`: the clock waits for its
liveliness too before tick 1, lists it in every tick after the agent processes (so that everyone
waits for its frame and its V2X messages), and waits for its frame and (empty) checkpoint like
any part's. It never assigns it vehicles and never hands it to a takeover: if its token vanishes,
or it alone is late past ``host_timeout_s``, the run fails (:class:`RunAborted`).

What it believes (issue 17): frames and checkpoints pass the acceptance rules of
:mod:`shared.protocol.acceptance` (a part only from its process or the adopter the clock named; no
frame of a tick it has not sent; no second, different frame of a part). It knows the lockstep
itself, so any protocol violation it sees fails the run at once (:class:`RunAborted` naming it).
"""

from __future__ import annotations

import json
import logging
import secrets
import time
from collections.abc import Callable
from typing import Final

from mypy_extensions import mypyc_attr

from shared.bus import Bus, Delivery, Liveliness
from shared.config import RunConfig
from shared.model.demand import Arrival, generate
from shared.model.geometry import World
from shared.model.point_queue import PointQueues
from shared.protocol.acceptance import Acceptance
from shared.protocol.messages import (
    ArrivalInfo,
    Checkpoint,
    Encoder,
    End,
    Frame,
    RunInfo,
    Spawn,
    Takeover,
    Tick,
    decode_or_log,
)
from shared.protocol.parts import PartReader, encode_relay
from shared.protocol.topics import CKPT, FRAME, MANAGER_HOST, Topics
from shared.protocol.topics import V2X as V2X_CHANNEL
from shared.strategies import REGISTRY
from shared.strategies.base import MANAGER_ID

log = logging.getLogger("rowsim.clock")
_new_tuple: Final = tuple.__new__  # a NamedTuple from its fields' tuple, without its Python-level __new__

#: Wall time (s) an agent process may take over its part of a tick before it is declared failed
#: (``python -m services.clock --host-timeout-s``). As long as Zenoh's session lease (10 s), after
#: which the router drops a frozen process anyway and its liveliness token vanishes.
DEFAULT_HOST_TIMEOUT_S: Final = 10.0


def assign_host(vehicle_id: int, hosts: tuple[str, ...]) -> str:
    """The process that hosts a new vehicle: by id over the sorted live processes."""
    return hosts[vehicle_id % len(hosts)]


@mypyc_attr(native_class=False)  # compiled (setup.py): a native class cannot derive from RuntimeError
class RunAborted(RuntimeError):
    """No agent process is left to host the vehicles, or the run's intersection manager failed."""


class ClockCore:
    def __init__(
        self,
        config: RunConfig,
        bus: Bus,
        run_id: str,
        expect_hosts: int,
        arrivals: list[Arrival] | None = None,
        checkpoints: bool = True,
        host_timeout_s: float | None = None,
        now: Callable[[], float] = time.monotonic,
    ):
        """``arrivals`` replaces the Poisson demand with a hand-built scene (tests, examples).

        ``checkpoints``: wait for every process's checkpoint before the next tick, so that a failed
        process can be taken over (the agent hosts must publish them). ``host_timeout_s``: declare a
        process failed when its part of a tick is not done within this many seconds of wall time
        (None: only a vanished liveliness token counts; :meth:`poll` must be called to apply it).
        """
        if expect_hosts < 1:
            raise ValueError("the clock needs at least one agent process")
        if host_timeout_s is not None and not host_timeout_s > 0:
            raise ValueError(f"host_timeout_s must be > 0, got {host_timeout_s}")
        self.config = config
        #: the last tick of demand, and of the run at most: read every tick (RunConfig is frozen)
        self.n_demand_ticks = config.n_demand_ticks
        self.n_max_ticks = config.n_max_ticks
        self.decode = decode_or_log  # payload -> message (an in-process run shares a DecodeMemo's)
        self.encoder = Encoder()  # its packer kept, for parts and relays
        self.encode = self.encoder.encode  # message -> payload (in-process: the DecodeMemo keeps it decoded)
        self.bus = bus
        self.topics = Topics(run_id)
        self.expect_hosts = expect_hosts
        self.checkpoints = checkpoints
        self.host_timeout_s = host_timeout_s
        self.now = now
        self.world = World(config.model)
        #: the intersection manager's process name, when the strategy has one
        self.manager: str | None = MANAGER_HOST if REGISTRY[config.strategy].manager is not None else None
        demand = generate(config.seed, config.rate_veh_per_lane_h, config.duration_s) if arrivals is None else arrivals
        self.queues = PointQueues(demand, self.world)
        self.alive: set[str] = set()
        self.members: set[str] = set()  # the processes taking part: fixed at tick 1, less the failed
        self.failed: list[str] = []  # declared failed, in order
        self.tick: Tick | None = None
        # the current tick, per part (a part: one frame of the tick's host list)
        self.holder: dict[str, str] = {}  # part -> process that publishes it
        self.frames: dict[str, Frame] = {}
        self.ckpts: dict[str, Checkpoint] = {}
        self.base: dict[str, tuple[bytes, ...]] = {}  # part -> its agents' states after the previous tick
        self.deadline: dict[str, float] = {}
        self.takeovers = 0
        self.done = False
        self.malformed = 0
        #: the acceptance rules (it knows the current tick: a frame of a later one is a violation)
        self.accept = Acceptance(self.topics, log, MANAGER_ID, future_ticks=0)
        self.parts = PartReader(self.topics, self.accept.violations, log, (FRAME, V2X_CHANNEL, CKPT))
        #: the frames and V2X messages of the parts in since the last Tick, relayed in the next one
        self.relay: list[tuple[str, bytes]] = []
        self._ckpt_prefix, self._v2x_prefix = self.topics.checkpoints + "/", self.topics.v2x + "/"
        self._part_prefix = self.topics.parts + "/"

    def start(self) -> None:
        self.bus.subscribe(self.topics.parts, main=True)  # each part's frame and checkpoint, in one sample
        self.bus.subscribe(self.topics.frames)
        if self.checkpoints:
            self.bus.subscribe(self.topics.checkpoints)
        self.bus.watch_alive(self.topics.alive)

    @property
    def members_alive(self) -> set[str]:
        """Processes still to see ``End`` before the clock leaves."""
        return self.alive - set(self.failed)

    def handle(self, d: Delivery) -> None:
        if isinstance(d, Liveliness):
            self._liveliness(d)
            return
        seen = self.accept.violations.total
        samples = self.parts.expand(d.topic, d.payload)  # a part: its frame and checkpoint
        if samples is None:
            self.malformed += 1
        relay = self.tick is not None and not self.done and d.topic.startswith(self._part_prefix)
        for topic, payload in samples or ():
            if relay and not topic.startswith(self._ckpt_prefix):
                self.relay.append((topic, payload))  # judged by its receivers, as if it came alone
            if not topic.startswith(self._v2x_prefix):
                self._sample(topic, payload)
        if self.accept.violations.total > seen:
            self.done = True
            raise RunAborted(f"{self.accept.violations.describe()}: the run's results cannot be trusted")

    def _sample(self, topic: str, payload: bytes) -> None:
        msg = self.decode(payload, topic, log)
        if msg is None:
            self.malformed += 1
            return
        if self.tick is None or self.done:
            return
        for m, _ in self.accept.admit(topic, msg, payload):  # what the acceptance rules let through
            self._take(m)
        if self._complete():
            self._finish_tick()

    def _take(self, msg) -> None:
        assert self.tick is not None  # only asked once the first tick is out
        if isinstance(msg, Frame):
            if msg.tick != self.tick.tick:
                log.info("ignored a late frame of tick %d from %s", msg.tick, msg.host)
                return
            self.frames.setdefault(msg.host, msg)  # a redone frame is the same frame
        elif isinstance(msg, Checkpoint):
            if msg.tick != self.tick.tick or self.holder.get(msg.host) != msg.sender:
                return  # of a failed process, or of a part since handed to another
            self.ckpts[msg.host] = msg

    def _liveliness(self, d: Liveliness) -> None:
        """An agent process appeared (the run starts once enough have) or vanished (it failed)."""
        host = Topics.leaf(d.topic)
        if host in self.failed:
            return
        if host == MANAGER_HOST and self.manager is None:
            log.warning("ignored the liveliness of an intersection manager: %s has none", self.config.strategy)
            return
        (self.alive.add if d.alive else self.alive.discard)(host)
        agents = self.alive - {MANAGER_HOST}
        if self.tick is None:
            if len(agents) >= self.expect_hosts and (self.manager is None or self.manager in self.alive):
                self.members = agents
                self.bus.publish(
                    self.topics.info,
                    self.encode(RunInfo(json.dumps(self.config.to_dict()), self.expect_hosts, secrets.token_hex(8))),
                )
                self._send_tick(1, [], 0)
        elif not d.alive and not self.done and (host in self.members or host == self.manager):
            self._fail(host, "its liveliness token vanished")

    def _part_done(self, part: str) -> bool:
        return part in self.frames and (not self.checkpoints or part in self.ckpts)

    def _complete(self) -> bool:
        assert self.tick is not None  # only asked once the first tick is out
        return all(self._part_done(h) for h in self.tick.hosts)

    def poll(self) -> None:
        """Apply ``host_timeout_s``: call it whenever the inbox is drained (the service loop does).

        A process is blamed only when it is the one process whose parts are not done: when several
        are late at once, the likelier cause is a stall of the transport (the router waiting on a
        frozen subscriber, until it closes that link) and they get another ``host_timeout_s``. A
        frozen process among several is then found by its liveliness, once the router drops it.
        """
        if self.host_timeout_s is None or self.tick is None or self.done or not self.deadline:
            return
        now = self.now()
        pending = {h: t for h, t in self.deadline.items() if not self._part_done(h)}
        if not pending or min(pending.values()) > now:
            return
        holders = sorted({self.holder[h] for h in pending})
        if len(holders) == 1:
            self._fail(holders[0], f"its part of tick {self.tick.tick} is not done after {self.host_timeout_s:g} s")
            return
        log.warning(
            "tick %d: %s are all late; waiting %g s more", self.tick.tick, ", ".join(holders), self.host_timeout_s
        )
        for h in pending:
            self._arm(h)

    def _fail(self, host: str, why: str) -> None:
        if host == self.manager:
            self.done = True
            at = self.tick.tick if self.tick is not None else 0
            log.error("the intersection manager failed during tick %d: %s", at, why)
            raise RunAborted(
                f"the intersection manager failed during tick {at} ({why}); a {self.config.strategy} run cannot go on "
                "without it (it is never taken over)"
            )
        if host not in self.members:
            return
        self.members.discard(host)
        self.failed.append(host)
        assert self.tick is not None  # members exist only once the first tick is out
        k = self.tick.tick
        log.error("agent process %s failed during tick %d: %s", host, k, why)
        survivors = sorted(self.members)
        if not survivors:
            self.done = True
            raise RunAborted(f"no agent process left at tick {k} (the last, {host}, failed: {why})")
        if not self.checkpoints:
            raise RunAborted(f"agent process {host} failed at tick {k} and this run keeps no checkpoints")
        parts = self.tick.hosts
        for i, part in enumerate(parts):
            if self.holder[part] != host:
                continue
            # redone even if already done: the survivor must hold these agents from now on
            adopter = survivors[i % len(survivors)]
            self.holder[part] = adopter
            self.ckpts.pop(part, None)
            self._arm(part)
            self.takeovers += 1
            log.warning("tick %d: %s takes over the part of %s", k, adopter, part)
            self.accept.adopt(k, part, adopter)
            takeover = Takeover(k, part, host, adopter, self.base.get(part, ()))
            self.bus.publish(self.topics.takeover, self.encode(takeover))

    def _arm(self, part: str) -> None:
        if self.host_timeout_s is not None:
            self.deadline[part] = self.now() + self.host_timeout_s

    def _finish_tick(self) -> None:
        tick = self.tick
        assert tick is not None  # a tick is finished only once it is out
        frames = self.frames
        records = [r for h in tick.hosts for r in frames[h].records]
        v2x_sent = sum(frames[h].v2x_sent for h in tick.hosts)
        if self.checkpoints:
            base: dict[str, list[bytes]] = {}
            for h in tick.hosts:
                base.setdefault(self.holder[h], []).append(self.ckpts[h].agents)
            self.base = {h: tuple(b) for h, b in base.items()}
        k = tick.tick
        self.accept.close(k)
        self.accept.forget_before(k)
        if k >= self.n_demand_ticks and ((not records and self.queues.empty) or k >= self.n_max_ticks):
            drained = not records and self.queues.empty
            self.done = True
            end = self.encode(End(k, drained, tuple(self.queues.queued_ids())))
            self.bus.publish(self.topics.end, encode_relay(self.topics, end, self.relay, self.encoder))
            self.relay = []
            return
        self._send_tick(k + 1, records, v2x_sent, expect_frames=len(tick.hosts))

    def _send_tick(self, k: int, records, v2x_sent: int, expect_frames: int = 0) -> None:
        dt = self.config.model.dt_s
        t_end = k * dt
        agents = tuple(sorted(self.members))
        hosts = agents + ((self.manager,) if self.manager is not None else ())  # the manager last, no vehicles
        arrivals = self.queues.arrive_until(t_end)
        spawns = tuple(
            [
                Spawn(a.vehicle_id, assign_host(a.vehicle_id, agents), a.lane_in, a.movement, a.arrival_s, v)
                for a, v in self.queues.admit(records)
            ]
        )
        infos = tuple([ArrivalInfo(a.vehicle_id, a.lane_in, a.movement, a.arrival_s) for a in arrivals])
        self.tick = _new_tuple(Tick, (k, t_end, hosts, infos, spawns, expect_frames, v2x_sent))  # Tick(...), cheaper
        self.holder = {h: h for h in hosts}
        self.frames, self.ckpts, self.deadline = {}, {}, {}
        for h in hosts:
            self._arm(h)
        payload = self.encode(self.tick)
        self.accept.sent_tick(self.tick, payload)
        relay = encode_relay(self.topics, payload, self.relay, self.encoder)  # shared.protocol.parts
        self.bus.publish(self.topics.tick, relay)
        self.relay = []
