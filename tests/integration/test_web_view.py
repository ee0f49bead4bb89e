"""The web view (issue 15): the page in a real headless chromium, live during a Zenoh run and as a
replay of stored runs, against what the REST API and the run's own trace say; the view's
endpoints' bad requests; a stalled live client that never holds up the watcher.

The browser tests need Playwright's Python package and a chromium (Debian's ``chromium``; never a
downloaded one): without them they skip, saying why — except where ``ROWSIM_REQUIRE_BROWSER=1``
(CI), where a missing browser fails.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import threading
import time
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from same_run import get_json as get

from rowsim.inprocess import run_inprocess
from rowsim.launcher import free_port, run_distributed, service_env, start_metrics_service
from services.metrics_api.access import TOKEN_ENV
from services.metrics_api.app import create_app
from services.metrics_api.ingest import save_result
from services.metrics_api.replay import MAX_WINDOW_S
from services.metrics_api.store import Store
from services.metrics_api.watcher import Watcher
from shared.config import RunConfig
from shared.model.geometry import World
from shared.results.outputs import build_summary

pytestmark = pytest.mark.integration

TOL_M = 0.03  # positions the page draws against the API's and the trace's


def chromium_path() -> str | None:
    for cand in (os.environ.get("ROWSIM_CHROMIUM"), "/usr/bin/chromium", shutil.which("chromium")):
        if cand and Path(cand).exists():
            return cand
    return None


@pytest.fixture(scope="module")
def browser():
    reason = None
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        reason = "Playwright's Python package is not installed (pip install -e '.[web]')"
    path = chromium_path()
    if reason is None and path is None:
        reason = "no chromium found (apt-get install chromium, or set ROWSIM_CHROMIUM)"
    if reason is not None:
        if os.environ.get("ROWSIM_REQUIRE_BROWSER") == "1":
            pytest.fail(f"ROWSIM_REQUIRE_BROWSER=1 but {reason}")
        pytest.skip(reason)
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=path, args=["--no-sandbox"])
        try:
            yield b
        finally:
            b.close()


def open_page(browser, url: str):
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    page.wait_for_function("window.rowsimView && window.rowsimView.state().panels.every(p => p.mode !== 'loading')")
    return page, errors


def state(page) -> dict:
    return page.evaluate("window.rowsimView.state()")


def same_vehicles(drawn: list[dict], api: list[list], tol: float = TOL_M) -> None:
    """The vehicles drawn are exactly the API's (ids), each within ``tol`` of its position."""
    want = {v[0]: (v[1], v[2]) for v in api}
    got = {v["id"]: (v["x"], v["y"]) for v in drawn}
    assert set(got) == set(want)
    for vid, (x, y) in got.items():
        assert abs(x - want[vid][0]) <= tol and abs(y - want[vid][1]) <= tol, (vid, (x, y), want[vid])


def api_frame(base: str, run_id: str, t_s: float) -> list[list]:
    d = get(f"{base}/runs/{run_id}/replay?from_s={t_s}&to_s={t_s}")
    assert len(d["frames"]) <= 1
    return d["frames"][0]["vehicles"] if d["frames"] else []


def stop(proc) -> None:
    proc.terminate()
    proc.wait(timeout=15)


def test_live_run_in_the_browser(browser, router, router_access, tmp_path):
    """During a live RWA run over Zenoh the page draws, at each tick it shows, the vehicles and
    positions the API gives for that tick, and V2X messages as arrows; when the run ends the page
    becomes its replay."""
    port = free_port()
    service = start_metrics_service(
        port, str(tmp_path / "web.sqlite"), router, credentials=router_access.credentials("metrics")
    )
    base = f"http://127.0.0.1:{port}/api/v1"
    cfg = RunConfig(strategy="rwa", rate_veh_per_lane_h=700, duration_s=150, seed=3, agents=2, max_drain_s=60)
    out: dict = {}
    runner = threading.Thread(
        target=lambda: out.update(
            rec=run_distributed(cfg, router_endpoint=router, access=router_access, run_id="live1")
        ),
        daemon=True,
    )
    try:
        # the page of a run not yet on the bus waits for it
        page, errors = open_page(browser, f"http://127.0.0.1:{port}/?run=live1")
        assert state(page)["mode"] == "waiting"
        runner.start()
        page.wait_for_function("window.rowsimView.state().mode === 'live'", timeout=60000)
        snapshots, arrows = [], []
        while runner.is_alive() and len(snapshots) < 200:
            st = state(page)
            if st["mode"] == "live" and st["vehicles"]:
                snapshots.append((st["t_s"], st["vehicles"]))
                arrows += st["arrows"]
                if len(snapshots) == 60:
                    page.screenshot(path=str(tmp_path / "web_view_live.png"))
            page.wait_for_timeout(50)
        runner.join(timeout=300)
        assert "rec" in out, "the run failed"
        assert len(snapshots) >= 10, "the page drew too few live frames"
        kinds = set(out["rec"].v2x)
        assert arrows and {a["kind"] for a in arrows} <= kinds
        deadline = time.monotonic() + 30
        while get(f"{base}/runs/live1")["status"] != "finished":
            assert time.monotonic() < deadline, "the service never stored the run"
            time.sleep(0.2)
        for t_s, drawn in snapshots[:: max(1, len(snapshots) // 15)]:
            same_vehicles(drawn, api_frame(base, "live1", t_s))
        page.wait_for_function("window.rowsimView.state().mode === 'replay'", timeout=30000)
        assert not errors, errors
        page.close()
    finally:
        stop(service)


@pytest.fixture(scope="module")
def stored_runs(tmp_path_factory):
    """Two stored runs (RWA and RSS, as ``rowsim run --db`` stores them) and their results."""
    db = tmp_path_factory.mktemp("web") / "stored.sqlite"
    store = Store(db)
    results = {}
    for strategy in ("rwa", "rss"):
        cfg = RunConfig(strategy=strategy, rate_veh_per_lane_h=800, duration_s=60, seed=5, agents=1, max_drain_s=60)
        rec = run_inprocess(cfg, keep_trace=True, run_id=f"stored-{strategy}")
        save_result(store, rec, source="rowsim-run", summary=build_summary(rec, wall_s=0.0, transport="inprocess"))
        results[strategy] = rec
    store.close()
    return db, results


def trace_at(rec, t_s: float) -> dict[int, tuple[float, float]]:
    """Body centres of the run's own trace at ``t_s`` (as trace.csv has them)."""
    world = World(rec.config.model)
    out = {}
    for r in rec.trace:
        if abs(r.t_s - t_s) < 1e-6:
            x, y, _ = world.path(r.lane_in, r.movement).body_pose(r.s_m)
            out[r.vehicle_id] = (float(x[0]), float(y[0]))
    return out


def test_seek_a_stored_replay_shows_its_trace(browser, stored_runs, tmp_path):
    """Two stored runs side by side: seeking the slider to t shows, in both, the trace at t."""
    db, results = stored_runs
    port = free_port()
    service = start_metrics_service(port, str(db))
    try:
        page, errors = open_page(browser, f"http://127.0.0.1:{port}/?run=stored-rwa&run=stored-rss")
        assert [p["mode"] for p in state(page)["panels"]] == ["replay", "replay"]
        for t_s in (37.3, 12.0, 61.5):
            page.locator("#seek").evaluate(
                "(el, t) => { el.value = String(t); el.dispatchEvent(new Event('input')); }", t_s
            )
            tick = round(t_s / 0.1)
            page.wait_for_function(
                "tick => window.rowsimView.state().panels.every(p => p.tick === tick && !p.loading)", arg=tick
            )
            for panel, strategy in zip(state(page)["panels"], ("rwa", "rss")):
                want = trace_at(results[strategy], tick * 0.1)
                assert want, "no vehicle on the road at that time: pick another"
                same_vehicles(panel["vehicles"], [[k, x, y] for k, (x, y) in want.items()])
        page.screenshot(path=str(tmp_path / "web_view_replay.png"))
        # play at 50×: time moves on
        page.select_option("#speed", "50")
        page.click("#play")
        page.wait_for_timeout(500)
        assert state(page)["t"] > 61.5 + 5
        assert not errors, errors
        page.close()
    finally:
        stop(service)


def test_the_page_with_a_token_and_two_origins_of_one_run_id(browser, stored_runs, tmp_path):
    """With ROWSIM_API_TOKEN the page works once opened as /#token=… (it keeps the token in a
    cookie and drops it from the address bar), and says why not without it; a run id stored from
    two origins is viewed as ID~ORIGIN, each its own run."""
    db, results = stored_runs
    path = tmp_path / "two.sqlite"
    shutil.copy(db, path)
    store = Store(path)
    rss = results["rss"]  # the same id as the RWA run, announced from another origin
    summary = build_summary(rss, wall_s=0.0, transport="zenoh")
    other = "bus-0123456789abcdef"
    save_result(store, dataclasses.replace(rss, run_id="stored-rwa"), source="watched", summary=summary, origin=other)
    store.close()
    token = "web-view-token-0123456789"
    port = free_port()
    service = start_metrics_service(port, str(path), env=service_env() | {TOKEN_ENV: token})
    base = f"http://127.0.0.1:{port}"
    try:
        page, errors = open_page(browser, f"{base}/?run=stored-rwa~local")  # no token
        st = state(page)
        assert st["mode"] == "error" and "#token=" in st["message"], st["message"]
        page.close()
        page, errors = open_page(browser, f"{base}/?run=stored-rwa~local&run=stored-rwa~{other}#token={token}")
        panels = state(page)["panels"]
        assert [(p["mode"], p["origin"], p["strategy"]) for p in panels] == [
            ("replay", "local", "rwa"),
            ("replay", other, "rss"),
        ]
        assert "token" not in page.url
        page.goto(f"{base}/")  # the list, with the cookie the page set
        page.wait_for_selector("#rows tr[data-run]")
        refs = page.eval_on_selector_all("#rows tr[data-run]", "trs => trs.map(t => t.dataset.run)")
        assert sorted(refs) == sorted(["stored-rss", "stored-rwa~local", f"stored-rwa~{other}"])
        assert not errors, errors
        page.close()
    finally:
        stop(service)


# --- the view's endpoints: bad requests ------------------------------------------------------
@pytest.fixture
def client(stored_runs, tmp_path):
    db, results = stored_runs
    path = tmp_path / "copy.sqlite"
    shutil.copy(db, path)
    store = Store(path)
    rec = results["rss"]
    # a run stored without its trace, and one still playing
    save_result(store, dataclasses.replace(rec, run_id="no-trace", trace=None), source="rowsim-run")
    store.save("playing", "running", "watched", rec.config.to_dict(), None, None, [], None)
    with TestClient(create_app(store)) as c:
        yield c
    store.close()


def test_view_endpoints_refuse_bad_requests(client):
    api = "/api/v1/runs"
    assert client.get("/").status_code == 200 and "/web/app.js" in client.get("/").text
    assert client.get("/web/view.js").status_code == 200
    for path in ("view", "replay", "live"):
        r = client.get(f"{api}/nope/{path}")
        assert r.status_code == 404 and "unknown run" in r.json()["detail"]
    # no replay data: the view says why, the frames are a 409
    v = client.get(f"{api}/no-trace/view").json()
    assert v["replay"]["available"] is False and "without its trace" in v["replay"]["reason"]
    r = client.get(f"{api}/no-trace/replay")
    assert r.status_code == 409 and "no replay" in r.json()["detail"]
    r = client.get(f"{api}/playing/replay")
    assert r.status_code == 409 and "still playing" in r.json()["detail"]
    # seeking past the end, negative times, a window the wrong way round
    end_s = client.get(f"{api}/stored-rwa/view").json()["replay"]["end_s"]
    r = client.get(f"{api}/stored-rwa/replay?from_s={end_s + 1}")
    assert r.status_code == 416 and "past the end" in r.json()["detail"]
    assert client.get(f"{api}/stored-rwa/replay?from_s=-1").status_code == 422
    assert client.get(f"{api}/stored-rwa/replay?from_s=1&to_s=-1").status_code == 422
    assert client.get(f"{api}/stored-rwa/replay?from_s=nan-ish").status_code == 422
    r = client.get(f"{api}/stored-rwa/replay?from_s=10&to_s=5")
    assert r.status_code == 400 and "before" in r.json()["detail"]
    # a long window is cut to MAX_WINDOW_S; the last tick is served
    d = client.get(f"{api}/stored-rwa/replay?from_s=0&to_s=100000").json()
    assert d["to_s"] == pytest.approx(MAX_WINDOW_S) and len(d["frames"]) <= MAX_WINDOW_S / 0.1 + 1
    d = client.get(f"{api}/stored-rwa/replay?from_s={end_s}").json()
    assert d["from_s"] == pytest.approx(end_s)
    # the live stream of a run that is not playing ends at once
    with client.stream("GET", f"{api}/stored-rwa/live") as r:
        body = "".join(r.iter_text())
    assert r.status_code == 200 and "event: hello" in body and "event: end" in body


def test_a_stalled_live_client_never_holds_up_the_watcher(stored_runs):
    """A client that never reads keeps at most its queue's length, counts what it lost, and the
    watcher's figures and stored replay are those of the run."""
    _, results = stored_runs
    store = Store(":memory:")
    watcher = Watcher(bus=None, store=store)  # fed by hand, no bus
    watcher.hub.max_queue = 50
    stalled = watcher.hub.subscribe("stalled")
    assert stalled is not None
    cfg = results["rwa"].config
    t0 = time.monotonic()
    own = run_inprocess(cfg, keep_trace=True, run_id="stalled", tap=watcher.handle)
    wall = time.monotonic() - t0
    assert len(stalled.queue) <= 50 and stalled.dropped > 0 and stalled.ended
    assert watcher.hub.frames_built >= own.last_tick
    seen = store.run("stalled")
    assert seen["status"] == "finished"
    keep = lambda s: {k: v for k, v in s.items() if k not in ("wall_s", "transport")}  # noqa: E731
    assert keep(seen["summary"]) == keep(build_summary(own, wall_s=0.0))
    assert store.replay("stalled") is not None
    assert wall < 120
