"""Malformed messages on the bus are reported and dropped: the run is unchanged."""

from rowsim.inprocess import run_inprocess
from services.clock.core import ClockCore
from services.vehicle_agent.host import AgentHost
from shared.bus import MemoryNetwork
from shared.config import RunConfig
from shared.protocol.topics import Topics
from shared.results.recording import Recorder

GARBAGE = [b"", b"\x00\x01\x02", b"\x93\x01\x02\x03", b"\x92\x63\x01"]


def test_garbage_on_every_channel_changes_nothing():
    cfg = RunConfig(strategy="rwa", rate_veh_per_lane_h=500, duration_s=60, seed=3, agents=2, max_drain_s=30)
    clean = run_inprocess(cfg)

    net = MemoryNetwork()
    rec_bus = net.bus()
    rec = Recorder(cfg, "x")
    rec.subscribe(rec_bus)
    clock_bus = net.bus()
    clock = ClockCore(cfg, clock_bus, "x", expect_hosts=2)
    clock.start()
    handlers = {clock_bus: clock.handle, rec_bus: rec.handle}
    hosts = []
    for hid in ("agent-0", "agent-1"):
        b = net.bus()
        h = AgentHost(cfg, b, "x", hid)
        h.start()
        handlers[b] = h.handle
        hosts.append(h)
    attacker = net.bus()
    topics = Topics("x")
    channels = (
        topics.tick,
        topics.frame("agent-0"),
        topics.v2x_of("agent-0", "intent_query", 1),
        topics.end,
        topics.checkpoint("agent-0"),
        topics.takeover,
        topics.part("agent-0"),
    )
    for topic in channels:
        for g in GARBAGE:
            attacker.publish(topic, g)
    net.pump(handlers, done=lambda: rec.done)
    assert rec.done
    assert clock.malformed == 3 * len(GARBAGE)  # the clock listens to parts, frames and checkpoints only
    assert all(h.malformed == 5 * len(GARBAGE) for h in hosts)  # not to checkpoints nor parts (relayed in ticks)
    assert rec.malformed == 5 * len(GARBAGE)  # not to checkpoints nor parts either
    assert clock.failed == []
    rows = lambda r: [
        (v.vehicle_id, v.arrival_s, v.insert_s, v.exit_s)
        for v in sorted(r.vehicles.values(), key=lambda v: v.vehicle_id)
    ]
    assert rows(rec) == rows(clean)
    assert {k: c.messages for k, c in rec.v2x.items()} == {k: c.messages for k, c in clean.v2x.items()}
