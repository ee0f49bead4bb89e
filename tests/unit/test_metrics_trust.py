"""What the bus can do to the metrics store (issue 17): a forged announcement never squats a run
id, a flood of never-announced run ids holds at most the early buffer's limits, announcements are
bounded; and the API's query numbers are bounded (a 422, never a 500)."""

from __future__ import annotations

import json
import os
import re
import sqlite3
import tracemalloc

import msgpack
import pytest
from fastapi.testclient import TestClient

from rowsim.inprocess import run_inprocess
from services.metrics_api.app import create_app
from services.metrics_api.early import EarlyBuffer
from services.metrics_api.store import Store
from services.metrics_api.watcher import Watcher, WatcherLimits
from shared.bus import Sample
from shared.config import RunConfig
from shared.protocol.messages import SCHEMA_VERSION, End, MessageError, RunInfo, decode, encode
from shared.protocol.topics import Topics
from shared.results.outputs import build_summary

CFG = RunConfig(strategy="rwa", rate_veh_per_lane_h=600, duration_s=40, seed=11, agents=1, max_drain_s=60)


def announce(watcher: Watcher, run_id: str, origin: str, config: RunConfig = CFG, end: int | None = None) -> None:
    """What a process that is not the run's clock can publish: a RunInfo, and an End if ``end``."""
    t = Topics(run_id)
    watcher.handle(Sample(t.info, encode(RunInfo(json.dumps(config.to_dict()), 1, origin))))
    if end is not None:
        watcher.handle(Sample(t.end, encode(End(end, True, ()))))


def keep(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in ("wall_s", "transport")}


# --- RunInfo's origin ------------------------------------------------------------------------------
def test_run_info_without_an_origin_still_decodes():
    old = msgpack.packb([SCHEMA_VERSION, 5, '{"strategy": "rss"}', 2], use_bin_type=True)  # a clock before origins
    assert decode(old) == RunInfo('{"strategy": "rss"}', 2, "")
    assert decode(encode(RunInfo("{}", 3, "00ff"))) == RunInfo("{}", 3, "00ff")
    for bad in ([SCHEMA_VERSION, 5, "{}"], [SCHEMA_VERSION, 5, "{}", 2, "a", "b"], [SCHEMA_VERSION, 5, "{}", 2, 7]):
        with pytest.raises(MessageError):
            decode(msgpack.packb(bad))
    # a watcher follows such a run under origin "bus"; an origin token it cannot store is malformed
    watcher = Watcher(bus=None, store=Store(":memory:"))
    cfg = json.dumps(CFG.to_dict())
    watcher.handle(Sample("rowsim/old/info", msgpack.packb([SCHEMA_VERSION, 5, cfg, 1], use_bin_type=True)))
    assert list(watcher.live["old"]) == ["bus"]
    watcher.handle(Sample("rowsim/odd/info", encode(RunInfo(cfg, 1, "no/slashes or spaces"))))
    assert "odd" not in watcher.live and watcher.counters()["malformed"] == 1


def test_the_clock_draws_an_origin_per_run():
    seen = []
    tap = lambda d: seen.append(decode(d.payload)) if d.topic.endswith("/info") else None  # noqa: E731
    for _ in range(2):
        run_inprocess(CFG, run_id="o", tap=tap)
    origins = [m.origin for m in seen]
    assert len(origins) == 2 and origins[0] != origins[1]
    assert all(re.fullmatch(r"[0-9a-f]{16}", o) for o in origins)


# --- squatting -------------------------------------------------------------------------------------
def test_a_forged_announcement_first_never_keeps_the_real_run_from_being_stored():
    """The issue's probe: a forged RunInfo + End stored ``demo`` as finished with throughput 0, and
    the real ``demo`` was never stored after it. Now the real one is stored beside it, whole."""
    store = Store(":memory:")
    watcher = Watcher(bus=None, store=store)
    announce(watcher, "demo", "f0f0f0f0", end=0)
    forged = store.run("demo", "bus-f0f0f0f0")
    assert forged["status"] == "finished" and forged["summary"]["throughput"] == 0
    own = run_inprocess(CFG, keep_trace=True, run_id="demo", tap=watcher.handle)
    _, rows = store.runs(10, 0)
    assert len(rows) == 2 and {r["run_id"] for r in rows} == {"demo"}
    (real,) = [r for r in rows if r["origin"] != "bus-f0f0f0f0"]
    assert real["status"] == "finished" and re.fullmatch(r"bus-[0-9a-f]{16}", real["origin"])
    assert keep(real["summary"]) == keep(build_summary(own, wall_s=0.0))
    assert real["summary"]["exited_total"] > 0  # the real figures, not the forged zeros
    assert store.run("demo", "bus-f0f0f0f0") == forged  # the forged one is kept apart, unchanged
    # the API: the id alone is ambiguous now (a 409 naming both origins); ?origin= says which
    with TestClient(create_app(store)) as c:
        res = c.get("/api/v1/runs/demo")
        assert res.status_code == 409
        assert "bus-f0f0f0f0" in res.json()["detail"] and real["origin"] in res.json()["detail"]
        assert c.get("/api/v1/runs/demo/metrics").status_code == 409
        body = c.get("/api/v1/runs/demo", params={"origin": real["origin"]}).json()
        assert keep(body["summary"]) == keep(real["summary"])
        page = c.get("/api/v1/runs/demo/vehicles", params={"origin": real["origin"], "limit": 1000}).json()
        assert page["total"] == len(own.vehicles)
        assert c.get("/api/v1/runs/demo/vehicles", params={"origin": "bus-f0f0f0f0"}).json()["total"] == 0
        assert c.get("/api/v1/runs/demo", params={"origin": "bus-nope"}).status_code == 404
    store.close()


def test_a_forged_announcement_during_the_run_never_changes_it():
    """A second RunInfo of a live run id, from another origin, is a run of its own: the real one is
    stored exactly as it played, and never blocked."""
    store = Store(":memory:")
    watcher = Watcher(bus=None, store=store)
    injected = []

    def tap(d):
        watcher.handle(d)
        if d.topic.endswith("/tick") and not injected and decode(d.payload).tick == 50:
            other = RunConfig(strategy="rss", rate_veh_per_lane_h=100, duration_s=10, seed=1, agents=1)
            announce(watcher, "demo", "baadf00d", config=other)
            injected.append(True)

    own = run_inprocess(CFG, keep_trace=True, run_id="demo", tap=tap)
    assert injected
    _, rows = store.runs(10, 0)
    (real,) = [r for r in rows if r["origin"] != "bus-baadf00d"]
    assert real["status"] == "finished" and keep(real["summary"]) == keep(build_summary(own, wall_s=0.0))
    forged = store.run("demo", "bus-baadf00d")
    assert forged["config"]["strategy"] == "rss" and forged["status"] == "running"
    store.close()


def test_an_announcement_of_a_stored_run_is_refused():
    """A replay of a finished run's own RunInfo (same origin) changes nothing and is counted."""
    store = Store(":memory:")
    watcher = Watcher(bus=None, store=store)
    announce(watcher, "r", "aa", end=0)
    before = store.run("r")
    announce(watcher, "r", "aa", end=0)
    assert store.run("r") == before and watcher.guards()["refused_already_stored"] == 1
    assert not watcher.live
    store.close()


def test_live_announcements_are_bounded_per_run_id_and_in_all():
    store = Store(":memory:")
    watcher = Watcher(bus=None, store=store, limits=WatcherLimits(max_origins_per_run=3, max_live_runs=5))
    for i in range(10):
        announce(watcher, "x", f"o{i}")
    assert list(watcher.live["x"]) == ["bus-o0", "bus-o1", "bus-o2"]  # the first ones, never displaced
    for i in range(4):
        announce(watcher, f"y{i}", "o")
    g = watcher.guards()
    assert g["live_runs"] == 5 and g["refused_origins_per_run"] == 7 and g["refused_live_runs"] == 2
    # a run silent for idle_evict_s makes room (0 s here: any run is silent long enough)
    watcher.limits = WatcherLimits(max_live_runs=5, idle_evict_s=0.0)
    announce(watcher, "z", "o")
    g = watcher.guards()
    assert g["live_runs"] == 5 and g["refused_evicted_idle"] == 1 and "z" in watcher.live
    assert list(watcher.live.get("x", {})) == ["bus-o1", "bus-o2"]  # the one silent longest went
    store.close()


# --- the early-message buffer --------------------------------------------------------------------
def test_the_early_buffer_drops_the_oldest_whatever_its_run_id():
    buf = EarlyBuffer(max_messages=3, max_bytes=10_000)
    msgs = [Sample(f"rowsim/{rid}/tick", bytes([i])) for i, rid in enumerate("abacd")]
    for m in msgs:
        buf.add(m.topic.split("/")[1], m)
    assert buf.stats().held_messages == 3 and buf.dropped_messages == 2
    assert buf.take("a") == [msgs[2]] and buf.take("b") == [] and buf.take("d") == [msgs[4]]
    assert buf.stats().held_messages == 1 and buf.stats().held_bytes == len(msgs[3].topic) + 1
    big = EarlyBuffer(max_messages=100, max_bytes=100)
    big.add("a", Sample("rowsim/a/tick", b"x" * 200))  # larger than the whole buffer
    assert big.stats().held_messages == 0 and big.dropped_bytes == 200 + len("rowsim/a/tick")


def test_early_messages_of_an_announced_run_are_replayed_to_it():
    """Traffic before the RunInfo is held, then fed to the run: its stored result is the run's."""
    store = Store(":memory:")
    watcher = Watcher(bus=None, store=store)
    info, before = [], []

    def tap(d):
        if d.topic.endswith("/info"):
            info.append(d)  # the announcement arrives late: after 40 other messages
            return
        watcher.handle(d)
        before.append(watcher.guards()["early_held_messages"])
        if len(before) == 40:
            watcher.handle(info[0])

    own = run_inprocess(CFG, keep_trace=True, run_id="late", tap=tap)
    assert before[39] == 40 and watcher.guards()["early_held_messages"] == 0
    assert keep(store.run("late")["summary"]) == keep(build_summary(own, wall_s=0.0))
    store.close()


def test_a_flood_to_never_announced_run_ids_holds_at_most_the_limits():
    """The issue's probe: 100 000 messages of 8 KiB to 2 000 run ids never announced grew the
    service from 77 to 922 MiB. The buffer holds at most its limits (bytes counted, and the
    memory the flood leaves allocated measured with tracemalloc), drops the rest, counts them."""
    limits = WatcherLimits(max_early_messages=10_000, max_early_bytes=16 * 2**20)
    store = Store(":memory:")
    watcher = Watcher(bus=None, store=store, limits=limits)
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    sent = 0
    for i in range(100_000):
        t = Topics(f"flood{i % 2000}")
        payload = os.urandom(8192)
        sent += len(payload) + len(t.tick)
        watcher.handle(Sample(t.tick, payload))
    held_now = tracemalloc.get_traced_memory()[0] - base
    tracemalloc.stop()
    g = watcher.guards()
    assert g["early_held_bytes"] <= limits.max_early_bytes and g["early_held_messages"] <= limits.max_early_messages
    assert g["early_held_messages"] + g["early_dropped_messages"] == 100_000
    assert g["early_held_bytes"] + g["early_dropped_bytes"] == sent  # every byte is held or counted dropped
    assert g["early_held_bytes"] > limits.max_early_bytes - 8300  # full, not emptied
    assert held_now < 1.25 * limits.max_early_bytes  # what stays allocated: the limit and bookkeeping
    assert g["live_runs"] == 0 and store.runs(10, 0)[0] == 0  # no run is created by traffic
    with TestClient(create_app(store, watcher)) as c:
        text = c.get("/metrics").text
    assert f'rowsim_watcher_early{{what="dropped_messages"}} {float(g["early_dropped_messages"])}' in text
    store.close()


# --- the REST API's numbers ------------------------------------------------------------------------
def test_query_integers_out_of_range_are_422_not_500():
    store = Store(":memory:")
    store.save("r1", "running", "watched", CFG.to_dict(), None, None, [], None)
    with TestClient(create_app(store), raise_server_exceptions=False) as c:
        for huge in (2**63, 2**64, 2**31):
            assert c.get("/api/v1/runs", params={"offset": huge}).status_code == 422, huge
            assert c.get("/api/v1/runs/r1/vehicles", params={"offset": huge}).status_code == 422, huge
            assert c.get("/api/v1/runs", params={"limit": huge}).status_code == 422, huge
            assert c.get("/api/v1/runs/r1/stream", params={"max_events": huge}).status_code == 422, huge
        assert c.get("/api/v1/runs", params={"offset": 2**31 - 1}).json()["runs"] == []
        for t in ("inf", "nan", "-inf", "1e300"):
            assert c.get("/api/v1/runs/r1/replay", params={"from_s": t}).status_code == 422, t
            assert c.get("/api/v1/runs/r1/replay", params={"to_s": t}).status_code == 422, t
    store.close()


def test_a_store_of_the_layout_before_origins_is_migrated(tmp_path):
    """Runs stored before runs had an origin keep every figure, under origin ``local`` (rowsim run)
    or ``bus`` (watched)."""
    path = tmp_path / "old.sqlite"
    db = sqlite3.connect(path)
    db.executescript(
        """CREATE TABLE runs (run_id TEXT PRIMARY KEY, status TEXT NOT NULL, source TEXT NOT NULL,
        created_unix REAL NOT NULL, updated_unix REAL NOT NULL, config_json TEXT NOT NULL, summary_json TEXT,
        metrics_json TEXT);
        CREATE TABLE vehicles (run_id TEXT NOT NULL, vehicle_id INTEGER NOT NULL, lane_in INTEGER NOT NULL,
        movement TEXT NOT NULL, arrival_s REAL NOT NULL, insert_s REAL, exit_s REAL, path_length_m REAL NOT NULL,
        free_flow_s REAL NOT NULL, delay_s REAL, PRIMARY KEY (run_id, vehicle_id));
        CREATE TABLE messages (run_id TEXT NOT NULL, channel TEXT NOT NULL, kind TEXT NOT NULL,
        messages INTEGER NOT NULL, bytes INTEGER NOT NULL, receivers INTEGER, PRIMARY KEY (run_id, channel, kind));
        CREATE TABLE replays (run_id TEXT PRIMARY KEY, format TEXT NOT NULL, data BLOB NOT NULL);
        INSERT INTO runs VALUES ('a', 'finished', 'rowsim-run', 1, 2, '{"strategy": "rss"}', '{"x": 1}', NULL);
        INSERT INTO runs VALUES ('b', 'running', 'watched', 3, 4, '{}', NULL, NULL);
        INSERT INTO vehicles VALUES ('a', 7, 1, 'S', 0.5, 1.0, 9.0, 100.0, 8.0, 0.5);
        INSERT INTO messages VALUES ('a', 'v2x', 'intent', 5, 500, 10);
        INSERT INTO replays VALUES ('a', 'f1', x'0102');"""
    )
    db.close()
    store = Store(path)
    a = store.run("a")
    assert a["origin"] == "local" and a["summary"] == {"x": 1} and a["config"] == {"strategy": "rss"}
    assert store.run("b")["origin"] == "bus"
    assert store.vehicles("a", 10, 0) == (1, [store.vehicles("a", 10, 0)[1][0]])
    assert store.vehicles("a", 10, 0)[1][0]["vehicle_id"] == 7
    assert store.messages("a") == [{"channel": "v2x", "kind": "intent", "messages": 5, "bytes": 500, "receivers": 10}]
    assert store.replay("a") == ("f1", b"\x01\x02")
    store.close()
    assert Store(path).run("a") == a  # opening it again changes nothing


def test_a_watcher_that_lost_its_router_says_so_in_readiness():
    """A restarted router is not the same bus (``RouterLost``): the watcher stops watching, and
    ``/api/v1/ready`` answers 503 from then on, instead of a service that silently ingests nothing."""
    from shared.bus.zenoh_bus import RouterLost

    class LostBus:
        def subscribe(self, prefix: str, main: bool = False) -> None:
            pass

        def receive(self, timeout_s: float = 0.0):
            raise RouterLost("the router went away")

    store = Store(":memory:")
    watcher = Watcher(bus=LostBus(), store=store)
    watcher.start()
    client = TestClient(create_app(store, live=watcher))
    assert client.get("/api/v1/ready").status_code == 200
    watcher.serve()  # returns: nothing more to watch
    res = client.get("/api/v1/ready")
    assert res.status_code == 503 and res.json()["detail"] == "not connected to the bus"
