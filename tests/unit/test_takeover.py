"""Takeovers over the in-memory bus: a host fails at a chosen point of a tick, the run still
gives exactly the results of the uninterrupted run (issue 7). Deterministic and fast; the same
over Zenoh with real SIGKILL/SIGSTOP is in tests/integration/test_fault_tolerance.py."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import pytest

from rowsim.inprocess import host_ids, run_inprocess
from services.clock.core import ClockCore, RunAborted
from services.intersection_manager.core import ManagerNode
from services.vehicle_agent.host import AgentHost
from shared.bus import Delivery, MemoryBus, MemoryNetwork
from shared.config import RunConfig
from shared.results.outputs import build_summary, write_outputs
from shared.results.recording import Recorder
from shared.strategies import REGISTRY

LAYOUT_KEYS = {"wall_s", "transport", "agents", "transport_messages"}


def comparable(summary: dict) -> dict:
    s = {k: v for k, v in summary.items() if k not in LAYOUT_KEYS}
    s["config"] = {k: v for k, v in s["config"].items() if k != "agents"}
    # whose frames the safety verdict was computed from: the processes of the layout
    s["safety_basis"] = {k: v for k, v in s.get("safety_basis", {}).items() if k != "frames_of"}
    return s


class FakeTime:
    def __init__(self):
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


class Harness:
    """The nodes of run_inprocess, with checkpoints on and a hand on each host's bus."""

    def __init__(self, cfg: RunConfig, host_timeout_s: float | None = None):
        self.net = MemoryNetwork()
        self.time = FakeTime()
        rec_bus = self.net.bus()
        self.rec = Recorder(cfg, "local", keep_trace=True)
        self.rec.subscribe(rec_bus)
        clock_bus = self.net.bus()
        self.clock = ClockCore(
            cfg, clock_bus, "local", expect_hosts=cfg.agents, host_timeout_s=host_timeout_s, now=self.time
        )
        self.clock.start()
        self.handlers: dict[MemoryBus, Callable[[Delivery], None]] = {
            clock_bus: self.clock.handle,
            rec_bus: self.rec.handle,
        }
        self.hosts: dict[str, AgentHost] = {}
        self.buses: dict[str, MemoryBus] = {}
        self.held: dict[str, list] = {}
        for hid in host_ids(cfg.agents):
            bus = self.net.bus()
            host = AgentHost(cfg, bus, "local", hid)
            host.start()
            self.hosts[hid], self.buses[hid] = host, bus
            self.handlers[bus] = host.handle
        if REGISTRY[cfg.strategy].manager is not None:  # a lockstep participant, never taken over
            bus = self.net.bus()
            self.manager = ManagerNode(cfg, bus, "local")
            self.manager.start()
            self.handlers[bus] = self.manager.handle

    def die_when(self, hid: str, tick: int, after: int = 0, on_topic: str | None = None) -> None:
        """Kill ``hid`` (its bus closes) inside its step of the first tick from ``tick`` on in which
        it is about to publish on a topic containing ``on_topic`` — or, without one, once it has
        published ``after`` parts of that tick (0: before publishing anything; 1: right after its
        part is out, before the clock has seen the vanished token). A part (its V2X messages,
        frame and checkpoint) is one sample (shared.protocol.parts): no process dies half-way
        through one."""
        host, bus = self.hosts[hid], self.buses[hid]
        publish = bus.publish
        state = {"tick": -1, "parts": 0}  # the tick being counted, and its parts so far

        def faulty(topic: str, payload: bytes) -> None:
            if bus.closed:
                return
            counting = host.next_tick >= tick  # inside its step of next_tick
            if counting and state["tick"] != host.next_tick:
                state["tick"], state["parts"] = host.next_tick, 0
            if counting and ((on_topic is not None and on_topic in topic) or (on_topic is None and after == 0)):
                self.kill(hid)
                return
            publish(topic, payload)
            if counting and "/part/" in topic:
                state["parts"] += 1
                if on_topic is None and state["parts"] >= after:
                    self.kill(hid)

        bus.publish = faulty  # type: ignore[method-assign]  # the test wraps this bus's publish

    def kill(self, hid: str) -> None:
        self.handlers[self.buses[hid]] = lambda d: None
        self.buses[hid].close()  # its liveliness token vanishes

    def freeze(self, hid: str) -> None:
        held = self.held.setdefault(hid, [])
        self.handlers[self.buses[hid]] = held.append

    def wake(self, hid: str) -> None:
        host = self.hosts[hid]
        self.handlers[self.buses[hid]] = host.handle
        for d in self.held.pop(hid):
            host.handle(d)

    def pump(self) -> None:
        self.net.pump(self.handlers, done=lambda: self.rec.done)


def finish(h: Harness, tmp_path, name: str):
    assert h.rec.done, "the run stopped before its end"
    out = tmp_path / name
    result = h.rec.result()
    summary = build_summary(result, wall_s=0.0, transport="inprocess")
    write_outputs(out, result, summary)
    return out, summary


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    cfg = RunConfig(strategy="rwa", rate_veh_per_lane_h=600, duration_s=30, seed=5, max_drain_s=30, agents=3)
    rec = run_inprocess(cfg, keep_trace=True)
    out = tmp_path_factory.mktemp("ref")
    summary = build_summary(rec, wall_s=0.0, transport="inprocess")
    write_outputs(out, rec, summary)
    assert summary["v2x_messages"] > 100 and summary["generated"] > 20
    return cfg, out, summary


def same_as_reference(reference, out, summary) -> None:
    _, ref_dir, ref_summary = reference
    assert (out / "vehicles.csv").read_bytes() == (ref_dir / "vehicles.csv").read_bytes()
    assert (out / "trace.csv").read_bytes() == (ref_dir / "trace.csv").read_bytes()
    assert comparable(summary) == comparable(ref_summary)
    assert summary["checks"]["ok"]


def test_checkpoints_change_nothing(reference, tmp_path):
    h = Harness(reference[0])
    h.pump()
    out, summary = finish(h, tmp_path, "ckpt")
    same_as_reference(reference, out, summary)
    assert summary["transport_messages"] == reference[2]["transport_messages"]  # checkpoints are not counted


@pytest.mark.parametrize("strategy", sorted(REGISTRY.played_by("agents")))
def test_every_strategy_can_be_taken_over(tmp_path, strategy):
    """Every strategy's memory goes into checkpoints (its types registered with
    shared.protocol.statecodec, or the first checkpoint raises) and a takeover changes nothing."""
    cfg = RunConfig(strategy=strategy, rate_veh_per_lane_h=600, duration_s=20, seed=8, max_drain_s=20, agents=2)
    rec = run_inprocess(cfg, keep_trace=True)
    ref = tmp_path / "ref"
    ref_summary = build_summary(rec, wall_s=0.0, transport="inprocess")
    write_outputs(ref, rec, ref_summary)
    h = Harness(cfg)
    h.die_when("agent-0", 100)
    h.pump()
    assert h.clock.failed == ["agent-0"]
    out, summary = finish(h, tmp_path, "kill")
    same_as_reference((cfg, ref, ref_summary), out, summary)


def test_rwa_with_platoons_can_be_taken_over(tmp_path):
    """RWA's platoon memory (issue 13) goes into checkpoints too, and a takeover changes nothing."""
    cfg = RunConfig(strategy="rwa", rate_veh_per_lane_h=800, duration_s=40, seed=8, max_drain_s=20, agents=2)
    cfg = cfg.with_params({"rwa_platoon_max": 4, "rwa_platoon_starve_s": 600.0}).validate()
    rec = run_inprocess(cfg, keep_trace=True)
    ref = tmp_path / "ref"
    ref_summary = build_summary(rec, wall_s=0.0, transport="inprocess")
    write_outputs(ref, rec, ref_summary)
    assert "platoon_query" in ref_summary["v2x"]  # a platoon formed
    h = Harness(cfg)
    h.die_when("agent-0", 160)
    h.pump()
    assert h.clock.failed == ["agent-0"]
    out, summary = finish(h, tmp_path, "kill")
    same_as_reference((cfg, ref, ref_summary), out, summary)


@pytest.mark.parametrize(
    "victim, tick, after, on_topic",
    [
        ("agent-1", 150, 0, None),  # before publishing anything of the tick
        ("agent-0", 151, 1, None),  # its part of the tick out (V2X, frame, checkpoint): redone anyway
        ("agent-2", 152, 0, "/part/"),  # about to publish its part
        ("agent-1", 153, 1, None),  # its part out, the tick's other parts maybe not yet
        ("agent-2", 1, 0, None),  # at the very first tick
    ],
)
def test_killed_host_is_taken_over(reference, tmp_path, victim, tick, after, on_topic):
    h = Harness(reference[0])
    h.die_when(victim, tick, after, on_topic)
    h.pump()
    assert h.clock.failed == [victim]
    out, summary = finish(h, tmp_path, "kill")
    same_as_reference(reference, out, summary)
    assert summary["transport_messages"]["takeover"]["messages"] >= 1
    assert h.rec.failed_hosts == [victim]


def test_takeover_of_a_takeover(reference, tmp_path):
    """The adopter of a failed host fails in turn, during the very tick it redoes."""
    h = Harness(reference[0])
    h.die_when("agent-1", 120)
    # agent-1's part (index 1) goes to sorted survivors [agent-0, agent-2][1 % 2] = agent-2, which
    # redoes it after its own step of 120 (its next tick is then 121) and dies publishing that part
    # (under its own key: the first part it publishes once its next tick is 121 is the redone one)
    h.die_when("agent-2", 121, on_topic="/part/agent-2")
    h.pump()
    assert h.clock.failed == ["agent-1", "agent-2"]
    out, summary = finish(h, tmp_path, "kill2")
    same_as_reference(reference, out, summary)


def test_frozen_host_times_out_and_its_late_output_is_ignored(reference, tmp_path):
    h = Harness(reference[0], host_timeout_s=5.0)
    frozen = "agent-0"

    def freeze_at(tick: int) -> None:
        host = h.hosts[frozen]
        handle = host.handle

        def maybe_freeze(d):
            handle(d)
            if host.next_tick == tick and frozen not in h.held:
                h.freeze(frozen)

        h.handlers[h.buses[frozen]] = maybe_freeze

    freeze_at(140)  # it has stepped 139, then stops answering
    h.pump()
    assert not h.rec.done and h.clock.tick.tick == 140 and not h.clock.failed
    h.time.t += 4.9
    h.clock.poll()
    assert not h.clock.failed
    h.time.t += 0.2
    h.clock.poll()  # the time-out: taken over
    assert h.clock.failed == [frozen]
    h.pump()
    h.wake(frozen)  # SIGCONT: it processes what it missed, sees it was declared failed, stops
    h.pump()
    assert h.hosts[frozen].removed
    out, summary = finish(h, tmp_path, "frozen")
    same_as_reference(reference, out, summary)


def test_frozen_host_wakes_mid_tick_and_publishes_stale_output(reference, tmp_path):
    """Frozen after receiving Tick k but before stepping it; it wakes after the takeover and
    publishes its whole (late) part of tick k — counted once, changing nothing."""
    h = Harness(reference[0], host_timeout_s=2.0)
    frozen = "agent-2"
    host = h.hosts[frozen]
    handle = host.handle

    def hold_tick(d):
        if host.next_tick == 130 and frozen not in h.held and d.topic.endswith("/tick"):
            h.freeze(frozen)
            h.held[frozen].append(d)
            return
        handle(d)

    h.handlers[h.buses[frozen]] = hold_tick
    h.pump()
    h.time.t += 3.0
    h.clock.poll()
    assert h.clock.failed == [frozen]
    h.pump()
    assert h.rec.done
    h.wake(frozen)
    h.pump()
    out, summary = finish(h, tmp_path, "stale")
    same_as_reference(reference, out, summary)


def test_no_survivor_aborts(reference):
    cfg = RunConfig(**{**reference[0].__dict__, "agents": 1})
    h = Harness(cfg)
    h.die_when("agent-0", 50)
    with pytest.raises(RunAborted):
        h.pump()


def test_several_late_at_once_is_a_stall_not_a_failure(reference, tmp_path):
    """Two processes late together (the router held up, say): nobody is blamed; when they answer,
    the run goes on as if nothing happened."""
    h = Harness(reference[0], host_timeout_s=5.0)
    for hid in ("agent-0", "agent-1"):
        host, handle = h.hosts[hid], h.hosts[hid].handle

        def maybe_freeze(d, hid=hid, host=host, handle=handle):
            handle(d)
            if host.next_tick == 90 and hid not in h.held:
                h.freeze(hid)

        h.handlers[h.buses[hid]] = maybe_freeze
    h.pump()
    h.time.t += 6.0
    h.clock.poll()
    assert h.clock.failed == [] and h.clock.tick.tick == 90
    h.wake("agent-0")
    h.wake("agent-1")
    h.pump()
    assert h.clock.failed == []
    out, summary = finish(h, tmp_path, "stall")
    same_as_reference(reference, out, summary)
    assert "takeover" not in summary["transport_messages"]


#: a channel that loses in bursts and by distance, delays (fixed and jittered) and limits range
LOSSY_LATE_CHANNEL = {
    "v2x_loss": 0.1,
    "v2x_burst_ticks": 3.0,
    "v2x_latency_ticks": 1,
    "v2x_jitter_ticks": 2,
    "v2x_range_m": 250.0,
    "v2x_prr_table": (0.0, 1.0, 100.0, 0.95, 300.0, 0.6),
}


@pytest.mark.parametrize("strategy", ["rwa", "mcts", "aim"])
def test_takeover_with_the_channel_on(tmp_path, strategy):
    """The adopter redoes the failed process's tick with the same inboxes — messages delayed from
    earlier ticks included, the links' loss chains in the same states — so nothing changes; and
    one agent process gives the same as three."""
    cfg = RunConfig(strategy=strategy, rate_veh_per_lane_h=600, duration_s=30, seed=6, max_drain_s=20, agents=3)
    cfg = cfg.with_params(LOSSY_LATE_CHANNEL).validate()
    rec = run_inprocess(cfg, keep_trace=True)
    ref = tmp_path / "ref"
    ref_summary = build_summary(rec, wall_s=0.0, transport="inprocess")
    write_outputs(ref, rec, ref_summary)
    channel = ref_summary["v2x_channel"]
    assert channel["lost"] > 0 and channel["delayed"] > 0, channel  # the channel did act
    one = run_inprocess(dataclasses.replace(cfg, agents=1), keep_trace=True)
    one_summary = build_summary(one, wall_s=0.0, transport="inprocess")
    write_outputs(tmp_path / "one", one, one_summary)
    same_as_reference((cfg, ref, ref_summary), tmp_path / "one", one_summary)
    h = Harness(cfg)
    h.die_when("agent-1", 120, after=1)
    h.pump()
    assert h.clock.failed == ["agent-1"]
    out, summary = finish(h, tmp_path, "kill")
    same_as_reference((cfg, ref, ref_summary), out, summary)
