"""Same seed and configuration: identical results whatever the process layout (issue 2)."""

import json

import pytest
from same_run import comparable

from rowsim.inprocess import run_inprocess
from rowsim.launcher import run_distributed
from shared.config import RunConfig
from shared.results.outputs import build_summary, write_outputs

pytestmark = pytest.mark.integration


def run_to(tmp_path, name, cfg, transport):
    rec = (run_distributed if transport == "zenoh" else run_inprocess)(cfg, keep_trace=True)
    out = tmp_path / name
    summary = build_summary(rec, wall_s=0.0, transport=transport)
    write_outputs(out, rec, summary)
    return out, summary


@pytest.mark.parametrize("strategy, rate", [("rss", 400), ("rwa", 600), ("mcts", 600), ("aim", 600)])
def test_identical_across_agent_processes_and_transports(tmp_path, strategy, rate):
    base = RunConfig(strategy=strategy, rate_veh_per_lane_h=rate, duration_s=120, seed=11, max_drain_s=30)
    runs = {
        "inprocess-1": run_to(tmp_path, "i1", RunConfig(**{**base.__dict__, "agents": 1}), "inprocess"),
        "inprocess-3": run_to(tmp_path, "i3", RunConfig(**{**base.__dict__, "agents": 3}), "inprocess"),
        "zenoh-1": run_to(tmp_path, "z1", RunConfig(**{**base.__dict__, "agents": 1}), "zenoh"),
        "zenoh-3": run_to(tmp_path, "z3", RunConfig(**{**base.__dict__, "agents": 3}), "zenoh"),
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
    for name, (out, summary) in runs.items():
        assert (out / "vehicles.csv").read_bytes() == (ref_dir / "vehicles.csv").read_bytes(), name
        assert (out / "trace.csv").read_bytes() == (ref_dir / "trace.csv").read_bytes(), name
        assert comparable(summary) == comparable(ref_summary), name
        on_disk = json.loads((out / "summary.json").read_text())
        assert comparable(on_disk) == comparable(json.loads((ref_dir / "summary.json").read_text())), name


def test_different_seeds_differ():
    a = run_inprocess(RunConfig(rate_veh_per_lane_h=400, duration_s=60, seed=1, agents=1))
    b = run_inprocess(RunConfig(rate_veh_per_lane_h=400, duration_s=60, seed=2, agents=1))
    assert [r.arrival_s for r in a.vehicles.values()] != [r.arrival_s for r in b.vehicles.values()]
