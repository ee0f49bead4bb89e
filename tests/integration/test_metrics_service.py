"""The metrics service as a process, watching a real run over Zenoh: its REST figures equal the
run's own summary.json, and it keeps them across a restart."""

import json
import time

import pytest
from same_run import get_json as get

from rowsim.launcher import free_port, run_distributed, start_metrics_service
from shared.config import RunConfig
from shared.results.outputs import build_summary, write_outputs

pytestmark = pytest.mark.integration


def start_service(port, db, router=None, access=None):
    return start_metrics_service(port, str(db), router, credentials=access and access.credentials("metrics"))


def stop(proc):
    proc.terminate()
    proc.wait(timeout=15)


def test_watched_run_equals_its_summary_and_survives_restart(router, router_access, tmp_path):
    port, db = free_port(), tmp_path / "service.sqlite"
    service = start_service(port, db, router, router_access)
    try:
        cfg = RunConfig(strategy="rwa", rate_veh_per_lane_h=500, duration_s=90, seed=9, agents=2, max_drain_s=60)
        rec = run_distributed(cfg, router_endpoint=router, access=router_access, run_id="watched1")
        summary = build_summary(rec, wall_s=0.0, transport="zenoh")
        write_outputs(tmp_path / "run", rec, summary)
        own = json.loads((tmp_path / "run" / "summary.json").read_text())
        base = f"http://127.0.0.1:{port}/api/v1"
        deadline = time.monotonic() + 30
        while get(f"{base}/runs/watched1")["status"] != "finished":
            assert time.monotonic() < deadline, "the service never saw the run finish"
            time.sleep(0.2)
        seen = get(f"{base}/runs/watched1")["summary"]
        # every figure, counted by the service from the wire, equals the run's own (wall time aside)
        assert {k: v for k, v in seen.items() if k != "wall_s"} == {k: v for k, v in own.items() if k != "wall_s"}
        metrics = get(f"{base}/runs/watched1/metrics")
        assert metrics["checks"]["ok"] and metrics["checks"]["v2x_observed"] == own["v2x_messages"] > 0
        before = [
            get(f"{base}/runs"),
            get(f"{base}/runs/watched1/metrics"),
            get(f"{base}/runs/watched1/vehicles?limit=1000"),
        ]
    finally:
        stop(service)
    service = start_service(port, db)  # restarted, not watching: serves what it stored
    try:
        after = [
            get(f"{base}/runs"),
            get(f"{base}/runs/watched1/metrics"),
            get(f"{base}/runs/watched1/vehicles?limit=1000"),
        ]
        assert after == before
    finally:
        stop(service)
