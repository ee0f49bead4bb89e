"""SUMO's junction models as baselines in rowsim's own commands (issue 12): ``rowsim run``,
``rowsim sweep`` and ``rowsim report``, the metrics store and ``/compare``, on exactly the demand
rowsim's strategies get."""

import csv
import json
import subprocess
import sys

import pytest
from fastapi.testclient import TestClient

from rowsim.sumo import sumo_available
from services.metrics_api.app import create_app
from services.metrics_api.store import Store
from shared.model.demand import generate

pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(not sumo_available(), reason="SUMO is not installed: pip install -e '.[sumo]'"),
]


def rowsim(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "rowsim.cli", *args], capture_output=True, text=True, timeout=timeout)


def test_rowsim_run_plays_a_sumo_model_on_rowsims_demand_and_stores_it(tmp_path):
    db = tmp_path / "runs.sqlite"
    out = tmp_path / "sumo"
    args = ["--rate", "400", "--duration", "120", "--max-drain", "120", "--seed", "3", "--db", str(db), "--quiet"]
    p = rowsim("run", "--strategy", "sumo_allway_stop", "--out", str(out), *args)
    assert p.returncode in (0, 3), p.stderr  # 3: rowsim's checker found overlaps in SUMO's trace
    s = json.loads((out / "summary.json").read_text())
    assert s["strategy"] == "sumo_allway_stop" and s["transport"] == "sumo" and s["v2x_messages"] == 0
    assert s["sumo"]["junction_model"] == "allway_stop" and s["sumo"]["max_mapping_error_m"] < 0.01
    if p.returncode == 3:
        assert "finding about SUMO's junction model" in p.stderr and not s["safe"]["safe"]
    with open(out / "vehicles.csv") as f:
        rows = list(csv.DictReader(f))
    arrivals = generate(3, 400, 120)
    assert [(int(r["vehicle_id"]), int(r["lane_in"]), r["movement"]) for r in rows] == [
        (a.vehicle_id, a.lane_in, a.movement) for a in arrivals
    ]
    assert [float(r["arrival_s"]) for r in rows] == pytest.approx([a.arrival_s for a in arrivals], abs=1e-6)
    assert (out / "trace.csv").exists()
    # the same demand under RSS, then both side by side from the store
    assert (
        rowsim(
            "run",
            "--strategy",
            "rss",
            "--transport",
            "inprocess",
            "--agents",
            "1",
            "--out",
            str(tmp_path / "rss"),
            *args,
        ).returncode
        == 0
    )
    store = Store(str(db))
    try:
        with TestClient(create_app(store)) as client:
            runs = client.get("/api/v1/runs").json()["runs"]
            ids = {r["summary"]["strategy"]: r["run_id"] for r in runs}
            assert set(ids) == {"sumo_allway_stop", "rss"}
            cmp = client.get(f"/api/v1/compare?run={ids['rss']}&run={ids['sumo_allway_stop']}").json()["runs"]
            assert [c["strategy"] for c in cmp] == ["rss", "sumo_allway_stop"]
            assert cmp[1]["ideal_throughput"] == cmp[0]["ideal_throughput"]  # one demand, one ideal
    finally:
        store.close()


def test_a_sweep_with_a_sumo_baseline_reports_its_findings_and_keeps_its_figures(tmp_path):
    sweep = tmp_path / "sweep"
    p = rowsim(
        "sweep",
        "--strategies",
        "overpass,sumo_priority",
        "--rates",
        "500",
        "--seeds",
        "1",
        "--duration",
        "120",
        "--max-drain",
        "120",
        "--jobs",
        "1",
        "--out",
        str(sweep),
    )
    assert p.returncode == 0, p.stderr  # a baseline's violations are findings, not failed runs
    assert rowsim("report", str(sweep)).returncode == 0
    report = (sweep / "report.md").read_text()
    row = next(line for line in report.splitlines() if line.startswith("| sumo_priority | 500 |"))
    assert "| 1 |" in row  # averaged over its one run, whatever the checker found
    assert "Delay above the floor" in report
    s = json.loads((sweep / "sumo_priority" / "rate500" / "seed1" / "summary.json").read_text())
    if not s["safe"]["safe"]:
        assert "finding" in p.stderr and "What rowsim's checker found in the SUMO baselines" in report
