"""Malformed V2X messages addressed to real vehicles of a live run: every kind of every strategy,
in every malformed shape, are dropped by their receivers — counted, by kind, in ``summary.json`` —
and change nothing else: the run finishes, safe, with the vehicles of the run without them; over
Zenoh too, with an agent process killed mid-run (issue 11, "done means").

An attacker node watches the frames to learn who is on the road and, at a few ticks, publishes
forged ``V2X`` envelopes: one receiver each, a vehicle far enough from its exit to still be on the
road when the message is read (the message carries a tick ``LEAD`` ticks ahead, so that it is in
every host before the tick it belongs to is stepped, whatever the transport's timing), from a
sender that is a real vehicle — published under the key of the process hosting it — or a made-up
one, with sequence numbers from 10 000 up so that no forged message takes the place of a real one
kept by (sender, sequence). A made-up sender is nobody's vehicle: its messages are never accepted
(issue 17: protocol violations, counted); a real sender's reach their receivers, which drop them.
"""

from __future__ import annotations

import math
import os
import signal
import threading
from collections import Counter

import pytest

from rowsim.inprocess import run_inprocess
from rowsim.launcher import run_distributed
from shared.bus.zenoh_bus import ZenohBus, zenoh_config
from shared.config import RunConfig
from shared.protocol.acceptance import FUTURE_TICKS
from shared.protocol.messages import V2X, Frame, Tick, decode, encode
from shared.protocol.parts import encode_part, payloads_in
from shared.protocol.topics import Topics
from shared.results.outputs import build_summary
from shared.strategies import REGISTRY

pytestmark = [pytest.mark.integration]

LEAD = FUTURE_TICKS - 5  # ticks between the tick a forged message is sent at and the tick it claims
FIRE_AT = (120, 220, 320, 420)  # ticks at which the attacker sends a batch
MADE_UP = 900_000  # sender ids from here on are no vehicle's
FAR_FROM_EXIT_M = 150.0  # s below this: still on the road LEAD ticks later (paths are >= 296 m)
HUGE = (1 << 63, (1 << 64) - 1)

SLOT = (3, 3, "L", 12.5)
#: per kind: a good wire body and the type of each of its fields
KINDS: dict[str, tuple[tuple, tuple[str, ...]]] = {
    "intent_query": (("L",), ("movement",)),
    "intent_reply": (("S",), ("movement",)),
    "row_assign": ((0, "negotiation"), ("int", "how")),
    "row_request": ((), ()),
    "row_reply": ((True,), ("bool",)),
    "release": ((), ()),
    "row_override": ((), ()),
    "row_override_refused": ((), ()),
    "platoon_query": (("L", (3,)), ("movement", "members")),
    "platoon_reply": (("S", (3, 4)), ("movement", "members")),
    "platoon_invite": (("S",), ("movement",)),
    "platoon_join": (("S",), ("movement",)),
    "platoon_assign": (("S", 0, "platoon"), ("movement", "int", "how")),
    "platoon_check": ((), ()),
    "state_share": ((40, 3, "R", 150.25, 4.5), ("int", "lane", "movement", "float", "speed")),
    "plan": ((39, (SLOT,)), ("int", "slots")),
    "aim_request": ((12.5, 4.5, 3, "L"), ("float", "speed", "lane", "movement")),
    "aim_confirm": ((12.5, 4.5), ("float", "speed")),
    "aim_reject": (("tile_conflict",), ("reason",)),
    "aim_done": (("exit",), ("done",)),
    "zsr_book": ((40, 12.5, 20.0, 4.5, 3, "L"), ("int", "float", "float", "speed", "lane", "movement")),
    "zsr_held": ((20.0, 4.5, 3, "L"), ("float", "speed", "lane", "movement")),
    "zsr_cancel": ((), ()),
}
AIM_KINDS = ("aim_request", "aim_confirm", "aim_reject", "aim_done")
BAD: dict[str, list[object]] = {
    "int": [True, 1.5, "1", math.inf, None, *HUGE],
    "float": [math.nan, math.inf, "1.0", True],
    "speed": [-1.0, 100.0, math.nan],
    "lane": [2, 9, "3", True],
    "movement": ["U", "", 1],
    "bool": [1, "yes", None],
    "how": ["bogus", 1],
    "reason": ["bogus", "confirmed", 1, None],
    "done": ["later", True, None],
    "members": ["x", (1.5,), (-1,), (True,), (3, 3), tuple(range(16)), None],
    "slots": [
        "slots",
        ((math.inf, 3, "L", 12.5),),  # a vehicle id of inf (int(inf) would overflow)
        (((1 << 64) - 1, 3, "L", 12.5),),
        ((True, 3, "L", 12.5),),
        ((3, 9, "L", 12.5),),
        ((3, 3, "X", 12.5),),
        ((3, 3, "L", math.nan),),
        ((3, 3, "L"),),
        (SLOT, 5),
    ],
}


def malformed(kind: str) -> list[tuple]:
    """Every malformed body of a kind: empty, too short, too long, each field of a wrong value."""
    good, types = KINDS[kind]
    out: list[tuple] = [(), good[:-1], (*good, 0)] if good else [(0,), (None,), ("x", 1)]
    for i, t in enumerate(types):
        out += [good[:i] + (v,) + good[i + 1 :] for v in BAD[t]]
    return list(dict.fromkeys(out)) if good else out


def forgeries(strategy: str) -> list[tuple[str, tuple, bool]]:
    """(kind, body, from a made-up sender only) of every message to forge against ``strategy``.

    Its own kinds in every malformed shape; every other strategy's kinds (well formed: unknown to
    it) and a kind nobody has; for RWA, well-formed messages of a pair from a vehicle whose
    intention the receiver never heard (made-up senders: a real one might have been heard); for
    AIM, well-formed answers from a sender that is not the intersection manager."""
    own = [k for k in KINDS if k in REGISTRY[strategy].bodies]  # the kinds it reads, as its spec lists them
    out = [(kind, body, False) for kind in own for body in malformed(kind)]
    out += [(kind, KINDS[kind][0], False) for kind in KINDS if kind not in own]
    out.append(("no_such_kind", ("L",), False))
    if strategy == "rwa":
        for kind in (
            "row_assign",
            "row_request",
            "row_reply",
            "release",
            "row_override",
            "row_override_refused",
            "platoon_assign",
            "platoon_join",
        ):
            out.append((kind, KINDS[kind][0], True))
    if strategy == "aim":  # well formed, but not from the manager (real or made-up senders)
        out += [(kind, KINDS[kind][0], False) for kind in AIM_KINDS]
    return out


class Attacker:
    """Forges V2X messages to vehicles on the road, at ticks ``FIRE_AT`` (a bus node)."""

    def __init__(self, bus, run_id: str, strategy: str):
        self.bus = bus
        self.topics = Topics(run_id)
        self.todo = forgeries(strategy)
        self.batches = [self.todo[i :: len(FIRE_AT)] for i in range(len(FIRE_AT))]
        self.frames: dict[int, dict[int, float]] = {}  # tick -> vehicle -> s, as the frames say
        self.host_of: dict[int, str] = {}  # vehicle -> the process whose frame last had it
        self.sent: Counter[str] = Counter()  # by kind, from real senders (their receivers drop them)
        self.unhosted = 0  # sent from made-up senders (never accepted)
        self.seq = 10_000
        bus.subscribe(self.topics.tick)
        # the frames come relayed in the ticks (shared.protocol.parts)

    def handle(self, d) -> None:
        if d.kind != "sample":  # a Liveliness delivery has no payload
            return
        for payload in payloads_in(d.topic, d.payload):
            self.take(decode(payload))

    def take(self, msg) -> None:
        if isinstance(msg, Frame):
            self.frames.setdefault(msg.tick, {}).update({r.vehicle_id: r.s_m for r in msg.records})
            self.host_of.update({r.vehicle_id: msg.host for r in msg.records})
        elif isinstance(msg, Tick):
            if msg.tick in FIRE_AT:
                self.fire(msg.tick, self.batches[FIRE_AT.index(msg.tick)])
            for old in [k for k in self.frames if k < msg.tick - 3]:
                del self.frames[old]

    def fire(self, tick: int, batch) -> None:
        # the frames of the last tick: all of them over the in-memory bus, some over Zenoh (which
        # does not order them against the tick message); a vehicle in one of them is on the road
        seen = [k for k in self.frames if k < tick]
        on_road = sorted(self.frames[max(seen)].items()) if seen else []
        targets = [vid for vid, s in on_road if s < FAR_FROM_EXIT_M]
        assert len(targets) >= 2, f"nobody to forge messages to at tick {tick}"
        for i, (kind, body, made_up) in enumerate(batch):
            receiver = targets[i % len(targets)]
            real = [v for v in targets if v != receiver]  # on the road LEAD ticks later too
            sender = MADE_UP + i if made_up or i % 2 else real[i % len(real)]
            self.seq += 1
            forged = V2X(kind, tick + LEAD, sender, (receiver,), self.seq, body)
            publisher = self.host_of.get(sender, "agent-0")
            item = (self.topics.v2x_of(publisher, kind, sender), encode(forged))
            self.bus.publish(self.topics.part(publisher), encode_part(self.topics, [item]))  # as processes send
            if sender >= MADE_UP:
                self.unhosted += 1
            else:
                self.sent[kind] += 1


def vehicles(rec) -> list[tuple]:
    return [
        (v.vehicle_id, v.arrival_s, v.insert_s, v.enter_junction_s, v.exit_s)
        for v in sorted(rec.vehicles.values(), key=lambda v: v.vehicle_id)
    ]


def assert_dropped_and_nothing_else(rec, attacker: Attacker, clean) -> dict:
    summary = build_summary(rec, wall_s=0.0, transport="test")
    assert sum(attacker.sent.values()) + attacker.unhosted == len(attacker.todo)
    assert attacker.unhosted > 0 and attacker.sent
    assert summary["v2x_dropped"] == dict(sorted(attacker.sent.items()))
    assert summary["v2x_dropped_total"] == sum(attacker.sent.values())
    # a made-up sender's messages are never accepted: protocol violations (`rowsim run` exits 4)
    assert summary["protocol_violations"]["by_kind"] == {"unhosted_sender": attacker.unhosted}
    assert summary["safe"]["safe"], summary["safe"]
    assert vehicles(rec) == vehicles(clean)  # a dropped message changes nothing
    clean_summary = build_summary(clean, wall_s=0.0, transport="test")
    assert clean_summary["v2x_dropped_total"] == 0
    # forged messages of real senders did cross the bus: counted as V2X, and not reported by any frame
    assert summary["checks"]["v2x_observed"] == clean_summary["checks"]["v2x_observed"] + sum(attacker.sent.values())
    assert summary["checks"]["v2x_reported"] == clean_summary["checks"]["v2x_reported"]
    return summary


CFG = dict(rate_veh_per_lane_h=500, duration_s=60, seed=5, max_drain_s=60)


@pytest.mark.parametrize("strategy", ["rss", "rwa", "mcts", "aim", "zsr", "overpass"])
def test_malformed_v2x_in_a_live_run_is_dropped_and_counted(strategy):
    cfg = RunConfig(strategy=strategy, agents=2, **CFG)
    clean = run_inprocess(cfg, run_id="forged")
    attackers: list[Attacker] = []

    def attacker(bus):
        attackers.append(Attacker(bus, "forged", strategy))
        return attackers[0].handle

    rec = run_inprocess(cfg, run_id="forged", nodes=[attacker])
    assert_dropped_and_nothing_else(rec, attackers[0], clean)


def test_malformed_v2x_with_rwa_platoons_on_is_dropped_and_counted():
    """The same with RWA's platoons on (issue 13): its platoon kinds too, malformed, dropped."""
    cfg = RunConfig(strategy="rwa", agents=2, **CFG).with_params({"rwa_platoon_max": 4}).validate()
    clean = run_inprocess(cfg, run_id="forged")
    assert any(k.startswith("platoon_") for k in build_summary(clean, wall_s=0.0, transport="test")["v2x"])
    attackers: list[Attacker] = []

    def attacker(bus):
        attackers.append(Attacker(bus, "forged", "rwa"))
        return attackers[0].handle

    rec = run_inprocess(cfg, run_id="forged", nodes=[attacker])
    assert_dropped_and_nothing_else(rec, attackers[0], clean)


@pytest.mark.slow
def test_malformed_v2x_over_zenoh_with_a_takeover(open_router, router_access):
    router = open_router  # the forger publishes under keys the access control would not let it
    cfg = RunConfig(strategy="rwa", agents=3, **CFG)
    clean = run_inprocess(cfg)
    stop = threading.Event()
    with ZenohBus(zenoh_config("client", connect=[router], credentials=router_access.credentials("agent-0"))) as bus:
        attacker = Attacker(bus, "forged-zenoh", "rwa")

        def listen():
            while not stop.is_set():
                d = bus.receive(timeout_s=0.1)
                if d is not None:
                    attacker.handle(d)

        thread = threading.Thread(target=listen, daemon=True)
        thread.start()
        killed: list[int] = []

        def watch(rec, agents):
            if rec.last_tick >= 270 and not killed:  # between two batches
                os.kill(agents["agent-1"].pid, signal.SIGKILL)
                killed.append(rec.last_tick)

        try:
            rec = run_distributed(
                cfg,
                router_endpoint=router,
                access=router_access,
                run_id="forged-zenoh",
                watch=watch,
                stall_timeout_s=120,
            )
        finally:
            stop.set()
            thread.join(timeout=5)
    assert killed and rec.failed_hosts == ("agent-1",) and rec.end.last_tick > killed[0] + 100
    assert_dropped_and_nothing_else(rec, attacker, clean)
