"""An agent process killed (SIGKILL) or frozen (SIGSTOP) mid-run over Zenoh: the others take its
vehicles over and the results are those of the uninterrupted run (issue 7)."""

from __future__ import annotations

import os
import signal

import pytest

from rowsim.inprocess import run_inprocess
from rowsim.launcher import run_distributed
from shared.config import RunConfig
from shared.results.outputs import build_summary, write_outputs

pytestmark = [pytest.mark.integration, pytest.mark.slow]

LAYOUT_KEYS = {"wall_s", "transport", "agents", "transport_messages"}  # documented as layout-dependent
FAULT_TICK = 300  # mid-run: 30 s into a 60 s demand window


def comparable(summary: dict) -> dict:
    s = {k: v for k, v in summary.items() if k not in LAYOUT_KEYS}
    s["config"] = {k: v for k, v in s["config"].items() if k != "agents"}
    return s


def outputs(tmp_path, name, rec, transport):
    out = tmp_path / name
    summary = build_summary(rec, wall_s=0.0, transport=transport)
    write_outputs(out, rec, summary)
    return out, summary


def assert_same(run, ref):
    (out, summary), (ref_dir, ref_summary) = run, ref
    assert (out / "vehicles.csv").read_bytes() == (ref_dir / "vehicles.csv").read_bytes()
    assert (out / "trace.csv").read_bytes() == (ref_dir / "trace.csv").read_bytes()
    assert comparable(summary) == comparable(ref_summary)
    assert summary["checks"]["ok"], summary["checks"]


@pytest.mark.parametrize("strategy, rate, clock_router", [("rwa", 600, False), ("rss", 500, False), ("rwa", 600, True)])
def test_sigkill_of_one_of_three_agent_processes(tmp_path, strategy, rate, clock_router):
    cfg = RunConfig(strategy=strategy, rate_veh_per_lane_h=rate, duration_s=60, seed=11, max_drain_s=30, agents=3)
    ref = outputs(tmp_path, "ref", run_inprocess(cfg, keep_trace=True), "inprocess")
    if strategy == "rwa":
        assert ref[1]["v2x_messages"] > 100  # V2X counts are part of what must agree
    killed: list[int] = []

    def watch(rec, agents):
        if rec.last_tick >= FAULT_TICK and not killed:
            os.kill(agents["agent-1"].pid, signal.SIGKILL)
            killed.append(rec.last_tick)

    rec = run_distributed(cfg, keep_trace=True, watch=watch, stall_timeout_s=120, clock_router=clock_router)
    assert killed and rec.end.last_tick > killed[0] + 10, "the kill did not happen mid-run"
    assert rec.failed_hosts == ("agent-1",)
    assert_same(outputs(tmp_path, "killed", rec, "zenoh"), ref)


@pytest.mark.parametrize("resume", [True, False], ids=["then-sigcont", "never-resumed"])
def test_sigstop_of_one_agent_process(tmp_path, resume):
    cfg = RunConfig(strategy="rwa", rate_veh_per_lane_h=600, duration_s=60, seed=12, max_drain_s=30, agents=3)
    ref = outputs(tmp_path, "ref", run_inprocess(cfg, keep_trace=True), "inprocess")
    events: dict[str, int] = {}
    procs = {}

    def watch(rec, agents):
        p = procs.setdefault("agent-2", agents["agent-2"])
        if rec.last_tick >= FAULT_TICK and "stopped" not in events:
            os.kill(p.pid, signal.SIGSTOP)  # it keeps its liveliness token: only the time-out sees it
            events["stopped"] = rec.last_tick
        elif resume and "stopped" in events and "continued" not in events and rec.failed_hosts:
            os.kill(p.pid, signal.SIGCONT)  # wakes up with stale work; it must change nothing
            events["continued"] = rec.last_tick

    # resumed: the test wakes it (the launcher would have killed it 2 s after its takeover);
    # never resumed: the launcher kills it (fencing), or the router would wait on it
    rec = run_distributed(
        cfg,
        keep_trace=True,
        watch=watch,
        host_timeout_s=2.0,
        fence_after_s=60 if resume else 2.0,
        stall_timeout_s=120,
    )
    assert "stopped" in events and rec.end.last_tick > events["stopped"] + 10
    assert rec.failed_hosts == ("agent-2",)
    if resume:
        assert "continued" in events
        assert procs["agent-2"].returncode == 0  # woken, it saw it had been declared failed and left
    assert_same(outputs(tmp_path, "stopped", rec, "zenoh"), ref)


def test_sigkill_with_the_channel_on(tmp_path):
    """A real takeover over Zenoh with a lossy, late channel: the adopter holds the failed
    process's vehicles' late messages and their links' loss chains, so nothing changes."""
    cfg = RunConfig(strategy="mcts", rate_veh_per_lane_h=600, duration_s=60, seed=11, max_drain_s=30, agents=3)
    cfg = cfg.with_params(
        {"v2x_loss": 0.1, "v2x_burst_ticks": 3.0, "v2x_latency_ticks": 1, "v2x_jitter_ticks": 2, "v2x_range_m": 250.0}
    ).validate()
    ref = outputs(tmp_path, "ref", run_inprocess(cfg, keep_trace=True), "inprocess")
    assert ref[1]["v2x_channel"]["lost"] > 0 and ref[1]["v2x_channel"]["delayed"] > 0
    killed: list[int] = []

    def watch(rec, agents):
        if rec.last_tick >= FAULT_TICK and not killed:
            os.kill(agents["agent-1"].pid, signal.SIGKILL)
            killed.append(rec.last_tick)

    rec = run_distributed(cfg, keep_trace=True, watch=watch, stall_timeout_s=120)
    assert killed and rec.end.last_tick > killed[0] + 10, "the kill did not happen mid-run"
    assert rec.failed_hosts == ("agent-1",)
    assert_same(outputs(tmp_path, "killed", rec, "zenoh"), ref)
