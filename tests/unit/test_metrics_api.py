"""The metrics service's REST API with FastAPI's TestClient, over a store of real (in-process) runs."""

import json

import pytest
from fastapi.testclient import TestClient

from rowsim.inprocess import run_inprocess
from services.metrics_api.app import create_app
from services.metrics_api.ingest import save_result
from services.metrics_api.store import Store
from shared.config import RunConfig
from shared.results.outputs import build_summary


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name, strategy in (("rss1", "rss"), ("rwa1", "rwa")):
        cfg = RunConfig(strategy=strategy, rate_veh_per_lane_h=500, duration_s=90, seed=7, agents=1, max_drain_s=60)
        rec = run_inprocess(cfg, run_id=name)
        out[name] = (rec, build_summary(rec, wall_s=1.0, transport="inprocess"))
    return out


@pytest.fixture
def db(tmp_path, runs):
    path = tmp_path / "runs.sqlite"
    store = Store(path)
    for rec, summary in runs.values():
        save_result(store, rec, source="rowsim-run", summary=summary)
    store.close()
    return path


@pytest.fixture
def client(db):
    store = Store(db)
    with TestClient(create_app(store)) as c:
        yield c
    store.close()


def test_health_and_ready(client):
    assert client.get("/api/v1/health").json() == {"status": "ok", "detail": ""}
    assert client.get("/api/v1/ready").json()["status"] == "ready"


def test_list_runs_with_filters_and_paging(client):
    body = client.get("/api/v1/runs").json()
    assert body["total"] == 2 and [r["run_id"] for r in body["runs"]] == ["rss1", "rwa1"]
    assert client.get("/api/v1/runs", params={"strategy": "rwa"}).json()["total"] == 1
    page = client.get("/api/v1/runs", params={"limit": 1, "offset": 1}).json()
    assert [r["run_id"] for r in page["runs"]] == ["rwa1"]
    for bad in ({"limit": 0}, {"limit": 5000}, {"offset": -1}, {"status": "exploded"}, {"strategy": "DROP TABLE"}):
        assert client.get("/api/v1/runs", params=bad).status_code == 422, bad


def test_one_run_is_its_summary(client, runs):
    r = client.get("/api/v1/runs/rwa1").json()
    assert r["status"] == "finished" and r["source"] == "rowsim-run"
    assert r["summary"] == json.loads(json.dumps(runs["rwa1"][1]))  # exactly summary.json
    assert r["config"]["strategy"] == "rwa"


def test_unknown_run_is_404_and_bad_id_422(client):
    for path in ("", "/metrics", "/vehicles", "/messages", "/stream"):
        res = client.get(f"/api/v1/runs/nope{path}")
        assert res.status_code == 404, path
        assert "unknown run" in res.json()["detail"]
    assert client.get("/api/v1/runs/bad id!").status_code == 422


def test_metrics_overall_per_lane_movement_minute(client, runs):
    rec, summary = runs["rwa1"]
    m = client.get("/api/v1/runs/rwa1/metrics").json()
    for k in ("generated", "throughput", "ideal_throughput", "avg_delay_exited_s", "avg_delay_all_s"):
        assert m["overall"][k] == summary[k]
    assert set(m["by_lane"]) == {"1", "3", "5", "7"} and set(m["by_movement"]) <= {"L", "R", "S"}
    assert sum(v["generated"] for v in m["by_lane"].values()) == summary["generated"]
    assert sum(v["throughput"] for v in m["by_movement"].values()) == summary["throughput"]
    assert sum(x["arrived"] for x in m["per_minute"]) == len(rec.vehicles)
    assert m["checks"]["ok"] is True and m["checks"]["v2x_observed"] == summary["v2x_messages"]


def test_vehicles_paged(client, runs):
    rec, _ = runs["rss1"]
    first = client.get("/api/v1/runs/rss1/vehicles", params={"limit": 10}).json()
    assert first["total"] == len(rec.vehicles) and len(first["vehicles"]) == 10
    rest = client.get("/api/v1/runs/rss1/vehicles", params={"limit": 1000, "offset": 10}).json()
    ids = [v["vehicle_id"] for v in first["vehicles"] + rest["vehicles"]]
    assert ids == sorted(rec.vehicles)
    v0 = first["vehicles"][0]
    assert v0["delay_s"] == pytest.approx(rec.vehicles[v0["vehicle_id"]].delay_s)
    assert client.get("/api/v1/runs/rss1/vehicles", params={"limit": 0}).status_code == 422


def test_messages_by_kind(client, runs):
    _, summary = runs["rwa1"]
    m = client.get("/api/v1/runs/rwa1/messages").json()
    v2x = {c["kind"]: c for c in m["counts"] if c["channel"] == "v2x"}
    assert {k: (c["messages"], c["bytes"], c["receivers"]) for k, c in v2x.items()} == {
        k: (c["messages"], c["bytes"], c["receivers"]) for k, c in summary["v2x"].items()
    }
    assert m["v2x_messages_per_vehicle"] == summary["v2x_messages_per_vehicle"]
    rss = client.get("/api/v1/runs/rss1/messages").json()
    assert not [c for c in rss["counts"] if c["channel"] == "v2x"]  # RSS sends no V2X


def test_compare(client, runs):
    body = client.get("/api/v1/compare", params=[("run", "rss1"), ("run", "rwa1")]).json()
    rss, rwa = body["runs"]
    assert rss["ratio_to_first"]["throughput"] == 1.0
    assert rwa["ratio_to_first"]["throughput"] == pytest.approx(
        runs["rwa1"][1]["throughput"] / runs["rss1"][1]["throughput"]
    )
    assert rwa["ratio_to_first"]["v2x_messages_per_vehicle"] is None  # RSS sends none: no ratio
    assert client.get("/api/v1/compare", params={"run": "rss1"}).status_code == 422
    assert client.get("/api/v1/compare", params=[("run", "rss1"), ("run", "zzz")]).status_code == 404


def test_stream_of_a_finished_run_ends(client):
    with client.stream("GET", "/api/v1/runs/rwa1/stream") as res:
        assert res.headers["content-type"].startswith("text/event-stream")
        text = "".join(res.iter_text())
    assert text.count("event: figures") == 1 and "event: end" in text
    data = json.loads(text.split("data: ", 1)[1].split("\n", 1)[0])
    assert data["run_id"] == "rwa1" and data["overall"]["throughput"] > 0


def test_prometheus_exposition(client, runs):
    text = client.get("/metrics").text
    assert 'rowsim_runs{status="finished"} 2.0' in text
    thr = float(runs["rwa1"][1]["throughput"])
    assert f'rowsim_run_throughput{{origin="local",run_id="rwa1",strategy="rwa"}} {thr}' in text
    assert 'rowsim_run_v2x_messages{kind="intent_query",origin="local",run_id="rwa1"}' in text


def test_restart_finds_the_runs_unchanged(db):
    def snapshot():
        store = Store(db)
        with TestClient(create_app(store)) as c:
            out = [
                c.get(p).json()
                for p in (
                    "/api/v1/runs",
                    "/api/v1/runs/rwa1/metrics",
                    "/api/v1/runs/rss1/vehicles?limit=1000",
                    "/api/v1/runs/rwa1/messages",
                )
            ]
        store.close()
        return out

    assert snapshot() == snapshot()


def test_finished_runs_are_not_overwritten(db, runs):
    store = Store(db)
    rec, summary = runs["rss1"]
    store.save("rss1", "running", "watched", {}, None, None, [], [])  # a late, bogus update
    assert store.run("rss1")["summary"] == json.loads(json.dumps(summary))
    store.close()
