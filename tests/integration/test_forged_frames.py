"""What the stack believes (issue 17): forged frames, ticks and V2X messages on a bus without
access control are detected as protocol violations and never acted upon, and a run with any
fails loudly.

Each finding of the issue is replayed by a forger node with a bus endpoint of its own
(``run_inprocess(..., nodes=[...])``), built with the project's own encoder:

- frames under a real process's name for future ticks, one forged overlapping copy of a vehicle,
  empty frames for every future tick: the clock aborts the run (``RunAborted`` naming the
  violation), and a recorder fed the same traffic on its own reports them and marks its safety
  verdict untrusted;
- a forged ``Tick k+3`` listing one process, a forged MCTS ``plan`` ("you go first") from a sender
  its publisher does not host, RWA ``release`` spam from an unhosted sender: never believed — the
  run's results are those of the clean run — and counted, so ``rowsim run`` exits 4;
- the release spam over real Zenoh (no access control), where it used to inflate the V2X count the
  hosts wait for: the barrier counts only accepted messages, so the results are the clean run's;
  and forged future frames over real Zenoh: the clock aborts, the run fails naming the violations.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import pytest

from rowsim.inprocess import run_inprocess
from rowsim.launcher import run_distributed
from services.clock.core import RunAborted
from shared.bus import Delivery, Sample
from shared.bus.zenoh_bus import ZenohBus, zenoh_config
from shared.config import RunConfig
from shared.model.records import VehicleRecord
from shared.protocol.messages import V2X, Frame, Tick, decode, encode
from shared.protocol.parts import decode_items, encode_part, payloads_in
from shared.protocol.topics import FRAME, Topics, parse
from shared.protocol.topics import V2X as V2X_CHANNEL
from shared.results.outputs import build_summary
from shared.results.recording import Recorder
from shared.strategies.mcts.bodies import PlanBody, Slot

pytestmark = [pytest.mark.integration]

CFG: dict[str, Any] = dict(rate_veh_per_lane_h=500, duration_s=30, seed=5, max_drain_s=30, agents=2)
FIRE_AT = 80  # the tick at whose Tick the forger strikes (vehicles are on the road by then)
MADE_UP = 900_000  # sender ids from here on are no vehicle's
RUN = "forged"


def vehicles(rec) -> list[tuple]:
    return [
        (v.vehicle_id, v.arrival_s, v.insert_s, v.enter_junction_s, v.exit_s)
        for v in sorted(rec.vehicles.values(), key=lambda v: v.vehicle_id)
    ]


class Forger:
    """A bus node that watches ticks and frames and, at ``Tick FIRE_AT``, calls ``strike``."""

    def __init__(self, bus, strike: Callable[[Forger, Tick], None], run_id: str = RUN):
        self.bus = bus
        self.topics = Topics(run_id)
        self.strike = strike
        self.frames: dict[int, dict[str, Frame]] = {}  # tick -> host -> its frame
        self.struck = False
        bus.subscribe(self.topics.tick)  # the frames come relayed in the ticks

    def handle(self, d: Delivery) -> None:
        if not isinstance(d, Sample):
            return
        for msg in map(decode, payloads_in(d.topic, d.payload)):
            if isinstance(msg, Frame):
                self.frames.setdefault(msg.tick, {})[msg.host] = msg
            elif isinstance(msg, Tick) and msg.tick == FIRE_AT and not self.struck:
                self.struck = True
                self.strike(self, msg)

    def last_frames(self, before: int) -> dict[str, Frame]:
        return self.frames[max(k for k in self.frames if k < before)]

    def publish(self, topic: str, msg) -> None:
        """A frame or V2X message goes out as the processes send theirs: in a part (one message
        each) under the key of the process ``topic`` names; a control message alone."""
        key = parse(topic)
        assert key is not None
        if key.channel in (FRAME, V2X_CHANNEL):
            self.bus.publish(self.topics.part(key.publisher), encode_part(self.topics, [(topic, encode(msg))]))
        else:
            self.bus.publish(topic, encode(msg))


def forged_run(strategy: str, strike, tap=None):
    """The run of ``strategy`` with a forger striking; and the forger."""
    forgers: list[Forger] = []

    def node(bus):
        forgers.append(Forger(bus, strike))
        return forgers[0].handle

    cfg = RunConfig(strategy=strategy, **CFG)
    return (lambda: run_inprocess(cfg, run_id=RUN, nodes=[node], tap=tap)), forgers


# --- forged frames: the run fails loudly --------------------------------------------------------
def future_frames_of_agent_0(f: Forger, tick: Tick) -> None:
    """Frames under agent-0's name (its key, its host field) for the next 50 ticks: its last records."""
    last = f.last_frames(tick.tick)["agent-0"]
    for k in range(tick.tick + 1, tick.tick + 51):
        f.publish(f.topics.frame("agent-0"), Frame(k, "agent-0", last.records, (), 0))


def overlapping_copy(f: Forger, tick: Tick) -> None:
    """agent-1's frame of the current tick, with a copy of one of agent-0's vehicles on top of one of its own."""
    frames = f.last_frames(tick.tick)
    mine, other = frames["agent-1"].records, frames["agent-0"].records
    assert mine and other, "nobody on the road to copy"
    twin = VehicleRecord(mine[0].vehicle_id + 1_000, *other[0].fields()[1:])  # a new id, the other's state
    f.publish(f.topics.frame("agent-1"), Frame(tick.tick, "agent-1", (*mine, twin), (), 0))


def empty_frames_for_every_future_tick(f: Forger, tick: Tick) -> None:
    for k in range(tick.tick, tick.tick + 2_000):
        for host in tick.hosts:
            f.publish(f.topics.frame(host), Frame(k, host, (), (), 0))


FRAME_FORGERIES = {
    "future-frames": (future_frames_of_agent_0, "contradicting_frame"),  # the recorder holds 1000 ticks ahead
    "overlapping-copy": (overlapping_copy, "contradicting_frame"),
    "empty-future-frames": (empty_frames_for_every_future_tick, "contradicting_frame"),
}


@pytest.mark.parametrize("name", FRAME_FORGERIES)
def test_forged_frames_fail_the_run_loudly(name):
    strike, _ = FRAME_FORGERIES[name]
    run, forgers = forged_run("rss", strike)
    with pytest.raises(RunAborted, match=r"protocol violation.*cannot be trusted"):
        run()
    assert forgers[0].struck


@pytest.mark.parametrize("name", FRAME_FORGERIES)
def test_a_recorder_fed_forged_frames_reports_them_and_distrusts_its_verdict(name):
    """The recorder on its own (the clock is not there to stop the run): the clean run's traffic
    with the forgeries the forger published at ``Tick FIRE_AT`` spliced in right after it."""
    strike, kind = FRAME_FORGERIES[name]
    clean: list[Sample] = []
    cfg = RunConfig(strategy="rss", **CFG)
    clean_rec = run_inprocess(cfg, run_id=RUN, tap=clean.append)
    sent: list[Sample] = []
    forger = Forger(_Capture(sent), strike)
    for d in clean:  # the forger sees what the recorder sees, and strikes at Tick FIRE_AT
        forger.handle(d)
        if sent:
            break
    rec = Recorder(cfg, RUN)
    at = next(
        i for i, d in enumerate(clean) if isinstance(decode(d.payload), Tick) and decode(d.payload).tick == FIRE_AT
    )
    # the forged parts as the recorder gets their messages, relayed by the clock: each under its own
    # key (the recorder reads no parts; a relay hands each message on as if it had come alone)
    root = Topics(RUN).root
    forged = [Sample(f"{root}/{rel}", p) for d in sent for rel, p in decode_items(d.payload)]
    assert forged and all(d.topic.startswith(Topics(RUN).parts) for d in sent)
    for d in [*clean[: at + 1], *forged, *clean[at + 1 :]]:
        rec.handle(d)
    result = rec.result()
    summary = build_summary(result, wall_s=0.0, transport="test")
    assert summary["protocol_violations"]["total"] > 0
    assert summary["protocol_violations"]["by_kind"].get(kind, 0) > 0, summary["protocol_violations"]
    assert summary["safety_basis"]["trusted"] is False
    assert summary["safety_basis"]["frames_of"] == ["agent-0", "agent-1"]
    clean_summary = build_summary(clean_rec, wall_s=0.0, transport="test")
    assert clean_summary["protocol_violations"] == {"total": 0, "by_kind": {}, "first": []}
    assert clean_summary["safety_basis"] == {
        "frames_of": ["agent-0", "agent-1"],
        "ticks": clean_summary["safe"]["ticks_checked"],
        "protocol_violations": 0,
        "trusted": True,
    }


class _Capture:
    """A stand-in bus that keeps what is published, as deliveries."""

    def __init__(self, out: list[Sample]):
        self.out = out

    def subscribe(self, prefix: str, main: bool = False) -> None:
        pass

    def publish(self, topic: str, payload: bytes) -> None:
        self.out.append(Sample(topic, payload))


# --- forgeries never believed: the clean run's results, counted ----------------------------------
def tick_k_plus_3_listing_one_host(f: Forger, tick: Tick) -> None:
    f.publish(f.topics.tick, Tick(tick.tick + 3, tick.t_s + 0.3, ("agent-0",), (), (), 1, 0))


def go_first_plan(f: Forger, tick: Tick) -> None:
    """MCTS: a plan letting every vehicle on the road enter now, from a vehicle of agent-1 published
    under agent-0's key, and from a made-up vehicle under agent-1's."""
    frames = f.last_frames(tick.tick)
    on_road = [r for fr in frames.values() for r in fr.records]
    assert on_road
    body = PlanBody(tick.tick, tuple(Slot(r.vehicle_id, r.lane_in, r.movement, tick.t_s) for r in on_road)).to_wire()
    everyone = tuple(r.vehicle_id for r in on_road)
    of_agent_1 = frames["agent-1"].records[0].vehicle_id
    for publisher, sender in (("agent-0", of_agent_1), ("agent-1", MADE_UP)):
        for k in (tick.tick, tick.tick + 1):
            m = V2X("plan", k, sender, everyone, 0, body)
            f.publish(f.topics.v2x_of(publisher, "plan", sender), m)


SPAM = 2_000


def release_spam(f: Forger, tick: Tick, ahead: int = 0) -> None:
    """RWA: ``release`` from made-up senders, each in sequence from 0 (what a barrier counting raw
    messages would have counted), to every vehicle on the road, for ticks ``ahead`` and one more
    beyond this one, under the keys of both agent processes."""
    on_road = tuple(r.vehicle_id for fr in f.last_frames(tick.tick).values() for r in fr.records)
    for i in range(SPAM):
        sender = MADE_UP + i % 20
        m = V2X("release", tick.tick + ahead + i % 2, sender, on_road, i // 20, ())
        f.publish(f.topics.v2x_of(tick.hosts[i % 2], "release", sender), m)


def release_spam_ahead(f: Forger, tick: Tick) -> None:
    """The spam two ticks ahead: over Zenoh the run goes on while the forger publishes."""
    release_spam(f, tick, ahead=2)


NEVER_BELIEVED = {
    "tick-k+3": ("rss", tick_k_plus_3_listing_one_host, {"tick_out_of_turn": 1}),
    "mcts-go-first-plan": ("mcts", go_first_plan, {"unhosted_sender": 4}),
    "rwa-release-spam": ("rwa", release_spam, {"unhosted_sender": SPAM}),
}


@pytest.mark.parametrize("name", NEVER_BELIEVED)
def test_forgeries_never_believed_leave_the_clean_results_and_are_counted(name):
    strategy, strike, expected = NEVER_BELIEVED[name]
    clean = run_inprocess(RunConfig(strategy=strategy, **CFG), run_id=RUN)
    run, forgers = forged_run(strategy, strike)
    rec = run()
    assert forgers[0].struck
    summary, clean_summary = (build_summary(r, wall_s=0.0, transport="test") for r in (rec, clean))
    assert vehicles(rec) == vehicles(clean)
    keep = lambda s: {k: v for k, v in s.items() if k not in ("protocol_violations", "safety_basis")}  # noqa: E731
    assert keep(summary) == keep(clean_summary)  # every figure, V2X counts included
    assert summary["protocol_violations"]["by_kind"] == expected
    assert summary["safety_basis"]["trusted"] is False


def test_a_host_does_not_count_unhosted_v2x_in_its_barrier():
    """RWA release spam in sequence from seq 0: a barrier counting raw messages would step on it."""
    from services.vehicle_agent.host import AgentHost
    from shared.bus import MemoryNetwork

    cfg = RunConfig(strategy="rwa", **CFG)
    bus = MemoryNetwork().bus()
    host = AgentHost(cfg, bus, RUN, "agent-0", checkpoints=False)
    host.start()
    topics = Topics(RUN)
    host.handle(Sample(topics.tick, encode(Tick(1, 0.1, ("agent-0",), (), (), 0, 0))))
    while (own := bus.receive(timeout_s=0)) is not None:  # its own frame of tick 1
        host.handle(own)
    assert host.next_tick == 2
    spam = [V2X("release", 1, MADE_UP, (1,), i, ()) for i in range(3)]  # in sequence from 0
    for m in spam:
        host.handle(Sample(topics.v2x_of("agent-0", "release", MADE_UP), encode(m)))
    host.handle(Sample(topics.tick, encode(Tick(2, 0.2, ("agent-0",), (), (), 1, len(spam)))))
    assert host.next_tick == 2, "it stepped tick 2 on messages of a vehicle nobody hosts"
    assert host.violations.total == 0  # held, not yet judged: they are once tick 1 is forgotten


# --- over real Zenoh, without access control ------------------------------------------------------
@pytest.mark.slow
def test_release_spam_over_zenoh_is_not_believed(open_router, router_access):
    router = open_router
    cfg = RunConfig(strategy="rwa", **CFG)
    clean = run_inprocess(cfg)
    stop = threading.Event()
    run_id = "forged-zenoh"
    with ZenohBus(zenoh_config("client", connect=[router], credentials=router_access.credentials("agent-0"))) as bus:
        forger = Forger(bus, release_spam_ahead, run_id)

        def listen():
            while not stop.is_set():
                d = bus.receive(timeout_s=0.1)
                if d is not None:
                    forger.handle(d)

        thread = threading.Thread(target=listen, daemon=True)
        thread.start()
        try:
            rec = run_distributed(cfg, router_endpoint=router, run_id=run_id, access=router_access, stall_timeout_s=120)
        finally:
            stop.set()
            thread.join(timeout=5)
    assert forger.struck
    summary, clean_summary = (build_summary(r, wall_s=0.0, transport="test") for r in (rec, clean))
    assert vehicles(rec) == vehicles(clean)
    assert summary["v2x_messages"] == clean_summary["v2x_messages"]  # the spam is not counted as V2X
    assert summary["checks"]["ok"], summary["checks"]
    violations = summary["protocol_violations"]  # what reached the recorder before it forgot the tick
    assert set(violations["by_kind"]) == {"unhosted_sender"} and 0 < violations["total"] <= SPAM, violations
    assert summary["safety_basis"]["trusted"] is False


def test_rowsim_run_with_a_violation_exits_4_naming_it(tmp_path, monkeypatch, capsys):
    """``rowsim run`` (in-process) with the forged ``Tick k+3`` injected: the results are written,
    summary.json reports the violation, and the command fails loudly, as an unsafe run does."""
    import json

    import rowsim.inprocess
    from rowsim.cli import EXIT_VIOLATIONS, main

    real = rowsim.inprocess.run_inprocess

    def with_forger(config, **kw):
        def node(bus):
            return Forger(bus, tick_k_plus_3_listing_one_host, kw["run_id"]).handle

        return real(config, nodes=[node], **kw)

    monkeypatch.setattr(rowsim.inprocess, "run_inprocess", with_forger)
    out = tmp_path / "run"
    args = ["--strategy", "rss", "--rate", "500", "--duration", "30", "--seed", "5", "--agents", "2"]
    code = main(["run", "--out", str(out), "--transport", "inprocess", "--max-drain", "30", "--quiet", *args])
    assert code == EXIT_VIOLATIONS == 4
    err = capsys.readouterr().err
    assert "PROTOCOL VIOLATIONS" in err and "tick_out_of_turn" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["protocol_violations"]["by_kind"] == {"tick_out_of_turn": 1}
    assert summary["safety_basis"]["trusted"] is False and summary["safe"]["safe"]


def future_frames_and_one_far_ahead(f: Forger, tick: Tick) -> None:
    """As :func:`future_frames_of_agent_0` (in parts: the clock stops the run on them, and relays
    none), and one frame beyond the recorder's horizon published alone under its key, which a bus
    without access control carries to every subscriber: the recorder sees a violation whenever
    the clock stops the run."""
    future_frames_of_agent_0(f, tick)
    f.bus.publish(f.topics.frame("agent-0"), encode(Frame(tick.tick + 5_000, "agent-0", (), (), 0)))


@pytest.mark.slow
def test_future_frames_over_zenoh_fail_the_run_naming_the_violations(open_router, router_access):
    """Over real Zenoh (no access control): the clock aborts (exit 1) and the failure names what
    the recorder saw."""
    router = open_router
    from rowsim.launcher import RunFailed

    cfg = RunConfig(strategy="rss", **CFG)
    stop = threading.Event()
    run_id = "forged-frames-zenoh"
    with ZenohBus(zenoh_config("client", connect=[router], credentials=router_access.credentials("agent-0"))) as bus:
        forger = Forger(bus, future_frames_and_one_far_ahead, run_id)

        def listen():
            while not stop.is_set():
                d = bus.receive(timeout_s=0.1)
                if d is not None:
                    forger.handle(d)

        thread = threading.Thread(target=listen, daemon=True)
        thread.start()
        try:
            with pytest.raises(RunFailed, match=r"clock exited with code 1.*protocol violation"):
                run_distributed(cfg, router_endpoint=router, run_id=run_id, access=router_access, stall_timeout_s=60)
        finally:
            stop.set()
            thread.join(timeout=5)
    assert forger.struck
