"""The Prometheus text exposition: runs in the store, each finished run's figures, the watcher's counts."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import PlainTextResponse

from ..deps import LiveDep, LiveRuns, StoreDep
from ..store import Store

router = APIRouter()


@router.get("/metrics", response_class=PlainTextResponse)
def prometheus(store: StoreDep, live: LiveDep) -> PlainTextResponse:
    return PlainTextResponse(exposition(store, live), media_type="text/plain; version=0.0.4")


def exposition(store: Store, live: LiveRuns | None) -> str:
    from prometheus_client import CollectorRegistry, Gauge, generate_latest

    reg = CollectorRegistry()
    runs = Gauge("rowsim_runs", "Runs in the store", ["status"], registry=reg)
    thr = Gauge(
        "rowsim_run_throughput", "Vehicles that exited in the demand window", ["run_id", "strategy"], registry=reg
    )
    delay = Gauge(
        "rowsim_run_avg_delay_seconds",
        "Average delay over vehicles that exited in the window",
        ["run_id", "strategy"],
        registry=reg,
    )
    v2x = Gauge("rowsim_run_v2x_messages", "V2X messages of a run by kind", ["run_id", "kind"], registry=reg)
    total, all_runs = store.runs(1000, 0)
    for status in ("running", "finished"):
        runs.labels(status).set(sum(1 for r in all_runs if r["status"] == status))
    for r in all_runs:
        s = r["summary"]
        if s is None:
            continue
        thr.labels(r["run_id"], s["strategy"]).set(s["throughput"])
        if s["avg_delay_exited_s"] is not None:
            delay.labels(r["run_id"], s["strategy"]).set(s["avg_delay_exited_s"])
        for kind, c in s["v2x"].items():
            v2x.labels(r["run_id"], kind).set(c["messages"])
    if live is not None:
        seen = Gauge(
            "rowsim_watcher_messages", "Messages the watcher has received, by channel", ["channel"], registry=reg
        )
        for ch, n in live.counters().items():
            seen.labels(ch).set(n)
    return generate_latest(reg).decode()
