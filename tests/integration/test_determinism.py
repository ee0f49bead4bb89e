"""Same seed and configuration: identical results whatever the process layout (issue 2)."""

import dataclasses
import json

import pytest
from same_run import comparable

from rowsim.inprocess import run_inprocess
from rowsim.launcher import run_distributed
from shared.config import RunConfig
from shared.results.outputs import build_summary, write_outputs

pytestmark = pytest.mark.integration


def run_to(tmp_path, name, cfg, transport, clock_router=False):
    if transport == "zenoh":
        rec = run_distributed(cfg, keep_trace=True, clock_router=clock_router)
    else:
        rec = run_inprocess(cfg, keep_trace=True)
    out = tmp_path / name
    summary = build_summary(rec, wall_s=0.0, transport=transport)
    write_outputs(out, rec, summary)
    return out, summary


@pytest.mark.parametrize("strategy, rate", [("rss", 400), ("rwa", 600), ("mcts", 600), ("aim", 600), ("zsr", 600)])
def test_identical_across_agent_processes_and_transports(tmp_path, strategy, rate):
    base = RunConfig(strategy=strategy, rate_veh_per_lane_h=rate, duration_s=120, seed=11, max_drain_s=30)
    runs = {
        "inprocess-1": run_to(tmp_path, "i1", RunConfig(**{**base.__dict__, "agents": 1}), "inprocess"),
        "inprocess-3": run_to(tmp_path, "i3", RunConfig(**{**base.__dict__, "agents": 3}), "inprocess"),
        "zenoh-1": run_to(tmp_path, "z1", RunConfig(**{**base.__dict__, "agents": 1}), "zenoh"),
        "zenoh-3": run_to(tmp_path, "z3", RunConfig(**{**base.__dict__, "agents": 3}), "zenoh"),
        # the clock hosting the router, as `rowsim run` has it
        "zenoh-2-clock": run_to(tmp_path, "z2c", RunConfig(**{**base.__dict__, "agents": 2}), "zenoh", True),
    }
    ref_dir, ref_summary = runs["inprocess-1"]
    assert ref_summary["generated"] > 40 and ref_summary["throughput"] > 10  # a run with traffic in it
    assert ref_summary["safe"]["safe"]
    if strategy == "rwa":  # V2X really flows, and its counts by kind are part of what must agree
        assert ref_summary["v2x_messages"] > 100 and set(ref_summary["v2x"]) >= {"intent_query", "row_assign"}
    if strategy == "mcts":
        assert set(ref_summary["v2x"]) == {"state_share", "plan"}
    if strategy == "aim":  # V2I with the intersection manager, a process of its own over Zenoh
        assert set(ref_summary["v2x"]) == {"aim_request", "aim_confirm", "aim_reject", "aim_done"}
    if strategy == "zsr":  # V2V broadcasts of bookings; every vehicle's book must agree in every layout
        assert {"zsr_book", "zsr_held"} <= set(ref_summary["v2x"]) <= {"zsr_book", "zsr_held", "zsr_cancel"}
    for name, (out, summary) in runs.items():
        assert (out / "vehicles.csv").read_bytes() == (ref_dir / "vehicles.csv").read_bytes(), name
        assert (out / "trace.csv").read_bytes() == (ref_dir / "trace.csv").read_bytes(), name
        assert comparable(summary) == comparable(ref_summary), name
        on_disk = json.loads((out / "summary.json").read_text())
        assert comparable(on_disk) == comparable(json.loads((ref_dir / "summary.json").read_text())), name


#: a channel that loses (by distance, in bursts), delays (fixed and jittered) and limits range
LOSSY_LATE_CHANNEL = {
    "v2x_loss": 0.1,
    "v2x_burst_ticks": 3.0,
    "v2x_latency_ticks": 1,
    "v2x_jitter_ticks": 2,
    "v2x_range_m": 250.0,
    "v2x_prr_table": (0.0, 1.0, 100.0, 0.95, 300.0, 0.6),
    "v2x_security_bytes": 100,
}


@pytest.mark.parametrize("strategy", ["rwa", "mcts", "aim"])
def test_identical_with_the_channel_on_across_agent_processes_and_transports(tmp_path, strategy):
    """Every channel decision is keyed by the seed and the message: the same in any layout, on
    either transport — for the vehicles' inboxes, the manager's, and the recorder's counts."""
    base = RunConfig(strategy=strategy, rate_veh_per_lane_h=600, duration_s=60, seed=13, max_drain_s=30)
    base = base.with_params(LOSSY_LATE_CHANNEL).validate()
    runs = {
        f"{transport}-{n}": run_to(tmp_path, f"{transport}{n}", dataclasses.replace(base, agents=n), transport)
        for transport in ("inprocess", "zenoh")
        for n in (1, 3)
    }
    ref_dir, ref_summary = runs["inprocess-1"]
    channel = ref_summary["v2x_channel"]
    assert channel["lost"] > 0 and channel["delayed"] > 0, channel  # the channel did act
    for name, (out, summary) in runs.items():
        assert (out / "vehicles.csv").read_bytes() == (ref_dir / "vehicles.csv").read_bytes(), name
        assert (out / "trace.csv").read_bytes() == (ref_dir / "trace.csv").read_bytes(), name
        assert comparable(summary) == comparable(ref_summary), name


def test_different_seeds_differ():
    a = run_inprocess(RunConfig(rate_veh_per_lane_h=400, duration_s=60, seed=1, agents=1))
    b = run_inprocess(RunConfig(rate_veh_per_lane_h=400, duration_s=60, seed=2, agents=1))
    assert [r.arrival_s for r in a.vehicles.values()] != [r.arrival_s for r in b.vehicles.values()]


def test_identical_with_rwa_platoons_across_agent_processes_and_transports(tmp_path):
    """RWA with platoons on (issue 13): identical in every layout, on either transport."""
    base = RunConfig(strategy="rwa", rate_veh_per_lane_h=600, duration_s=60, seed=11, max_drain_s=30)
    base = base.with_params({"rwa_platoon_max": 4}).validate()
    runs = {
        f"{transport}-{n}": run_to(tmp_path, f"{transport}{n}", dataclasses.replace(base, agents=n), transport)
        for transport in ("inprocess", "zenoh")
        for n in (1, 3)
    }
    ref_dir, ref_summary = runs["inprocess-1"]
    assert ref_summary["safe"]["safe"]
    assert {"platoon_invite", "platoon_join", "platoon_query", "platoon_assign"} <= set(ref_summary["v2x"])
    for name, (out, summary) in runs.items():
        assert (out / "vehicles.csv").read_bytes() == (ref_dir / "vehicles.csv").read_bytes(), name
        assert (out / "trace.csv").read_bytes() == (ref_dir / "trace.csv").read_bytes(), name
        assert comparable(summary) == comparable(ref_summary), name
