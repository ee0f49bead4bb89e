"""Each dependency of the metrics API (services.metrics_api.deps) can be replaced through
``app.dependency_overrides``: a fake store, a fake live source, the stream's interval."""

import json
import time

import pytest
from fastapi.testclient import TestClient

from services.metrics_api import deps
from services.metrics_api.app import create_app
from services.metrics_api.store import RunNotFound, Store

RUNNING = {
    "run_id": "r1",
    "origin": "bus-0123abcd",
    "status": "running",
    "source": "watched",
    "created_unix": 1.0,
    "updated_unix": 2.0,
    "config": {"strategy": "rwa"},
    "summary": None,
    "metrics": None,
}


class FakeStore:
    """One running run, and a count of the calls, in place of SQLite."""

    def __init__(self):
        self.calls = 0

    def run(self, run_id, origin=None):
        self.calls += 1
        if run_id != "r1":
            raise RunNotFound(run_id)
        return dict(RUNNING)

    def runs(self, limit, offset, strategy=None, status=None):
        self.calls += 1
        return 1, [dict(RUNNING)]


class FakeLive:
    def __init__(self, connected=True):
        self.connected = connected

    def live_figures(self, run_id, origin=None):
        return {"run_id": run_id, "status": "running", "t_s": 42.0, "from": "fake live source"}

    def counters(self):
        return {"tick": 7, "frame": 14}

    def guards(self):
        return {"early_dropped_messages": 3, "live_runs": 1}


@pytest.fixture
def app():
    store = Store(":memory:")  # the real one, empty: every answer below comes from the fakes
    app = create_app(store)
    yield app
    store.close()


def test_a_fake_store_replaces_the_real_one(app):
    fake = FakeStore()
    app.dependency_overrides[deps.get_store] = lambda: fake
    with TestClient(app) as c:
        body = c.get("/api/v1/runs").json()
        assert body["total"] == 1 and body["runs"][0]["run_id"] == "r1"
        assert c.get("/api/v1/runs/r1/metrics").json()["t_s"] == 0.0  # no figures stored yet
        assert c.get("/api/v1/runs/r2").status_code == 404
        assert c.get("/api/v1/ready").json()["status"] == "ready"
    assert fake.calls == 4
    app.dependency_overrides.clear()
    with TestClient(app) as c:
        assert c.get("/api/v1/runs").json()["total"] == 0  # the real, empty store again


def test_a_fake_live_source_decides_readiness_streams_and_counters(app):
    app.dependency_overrides[deps.get_store] = FakeStore
    app.dependency_overrides[deps.get_live] = lambda: FakeLive(connected=False)
    with TestClient(app) as c:
        res = c.get("/api/v1/ready")
        assert res.status_code == 503 and res.json()["detail"] == "not connected to the bus"
    app.dependency_overrides[deps.get_live] = FakeLive
    app.dependency_overrides[deps.get_stream_interval] = lambda: 0.0
    with TestClient(app) as c:
        assert c.get("/api/v1/ready").json()["status"] == "ready"
        assert 'rowsim_watcher_messages{channel="frame"} 14.0' in c.get("/metrics").text
        t0 = time.monotonic()
        with c.stream("GET", "/api/v1/runs/r1/stream", params={"max_events": 3}) as res:
            text = "".join(res.iter_text())
        assert time.monotonic() - t0 < 1.0  # the default interval (1 s) would take 2 s
    events = [json.loads(line[len("data: ") :]) for line in text.splitlines() if line.startswith("data: ")]
    assert text.count("event: figures") == 3 and "event: end" not in text  # a running run: no end
    assert all(e == FakeLive().live_figures("r1") for e in events)
