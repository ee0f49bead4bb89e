"""The recorder's RunResult is a value: a snapshot of an unfinished run does not move as the
recorder goes on, and the finished one holds what the result files and the store are made of."""

import dataclasses

from services.clock.core import ClockCore
from services.vehicle_agent.host import AgentHost
from shared.bus import MemoryNetwork
from shared.config import RunConfig
from shared.results.outputs import build_summary
from shared.results.recording import Recorder


def test_a_snapshot_does_not_follow_the_recorder():
    cfg = RunConfig(strategy="rwa", rate_veh_per_lane_h=600, duration_s=40, seed=4, agents=2, max_drain_s=40)
    net = MemoryNetwork()
    rec_bus, clock_bus = net.bus(), net.bus()
    rec = Recorder(cfg, "snap", keep_trace=True)
    rec.subscribe(rec_bus)
    clock = ClockCore(cfg, clock_bus, "snap", expect_hosts=2, checkpoints=False)
    clock.start()
    handlers = {clock_bus: clock.handle, rec_bus: rec.handle}
    for hid in ("agent-0", "agent-1"):
        bus = net.bus()
        host = AgentHost(cfg, bus, "snap", hid, checkpoints=False)
        host.start()
        handlers[bus] = host.handle
    net.pump(handlers, done=lambda: rec.last_tick >= 150)
    mid = rec.result()
    frozen = (
        [dataclasses.astuple(r) for r in mid.vehicles.values()],
        {k: c.to_dict() for k, c in mid.v2x.items()},
        mid.sensing.to_dict(),
        len(mid.trace),
        mid.safety,
        mid.checks,
    )
    assert not mid.done and mid.end is None and mid.last_tick == 150 and mid.t_s == 15.0
    assert mid.run_id == "snap" and mid.config is cfg and mid.failed_hosts == ()
    p = rec.progress()
    assert (p.t_s, p.on_road, p.arrived) == (mid.t_s, mid.on_road, len(mid.vehicles))
    assert p.exited == sum(1 for r in mid.vehicles.values() if r.exit_s is not None)

    net.pump(handlers, done=lambda: rec.done)
    final = rec.result()
    assert final.done and final.last_tick == final.end.last_tick > 150
    assert frozen == (
        [dataclasses.astuple(r) for r in mid.vehicles.values()],
        {k: c.to_dict() for k, c in mid.v2x.items()},
        mid.sensing.to_dict(),
        len(mid.trace),
        mid.safety,
        mid.checks,
    ), "the snapshot moved with the recorder"
    assert len(final.vehicles) > len(mid.vehicles) and len(final.trace) > len(mid.trace)
    assert final.v2x_observed > mid.v2x_observed
    assert list(final.vehicles) == list(rec.vehicles)  # same order: the figures' sums run in it
    summary = build_summary(final, wall_s=0.0, transport="inprocess")
    assert summary["safe"] == rec.safety.verdict() and summary["checks"] == rec.checks()
    assert summary["v2x_messages"] == final.v2x_observed and summary["malformed_messages"] == 0
    assert summary["generated"] == sum(1 for r in final.vehicles.values() if r.arrival_s < cfg.duration_s)
