"""The Prometheus text exposition: runs in the store, each finished run's figures (labelled by run id
and origin: two runs of one id are two series), the watcher's counts and what its limits hold back."""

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
        "rowsim_run_throughput",
        "Vehicles that exited in the demand window",
        ["run_id", "origin", "strategy"],
        registry=reg,
    )
    delay = Gauge(
        "rowsim_run_avg_delay_seconds",
        "Average delay over vehicles that exited in the window",
        ["run_id", "origin", "strategy"],
        registry=reg,
    )
    v2x = Gauge("rowsim_run_v2x_messages", "V2X messages of a run by kind", ["run_id", "origin", "kind"], registry=reg)
    total, all_runs = store.runs(1000, 0)
    for status in ("running", "finished"):
        runs.labels(status).set(sum(1 for r in all_runs if r["status"] == status))
    for r in all_runs:
        s = r["summary"]
        if s is None:
            continue
        thr.labels(r["run_id"], r["origin"], s["strategy"]).set(s["throughput"])
        if s["avg_delay_exited_s"] is not None:
            delay.labels(r["run_id"], r["origin"], s["strategy"]).set(s["avg_delay_exited_s"])
        for kind, c in s["v2x"].items():
            v2x.labels(r["run_id"], r["origin"], kind).set(c["messages"])
    if live is not None:
        seen = Gauge(
            "rowsim_watcher_messages", "Messages the watcher has received, by channel", ["channel"], registry=reg
        )
        for ch, n in live.counters().items():
            seen.labels(ch).set(n)
        guards(reg, live.guards())
    return generate_latest(reg).decode()


def guards(reg, held: dict[str, int]) -> None:
    """What the watcher's limits hold back (``Watcher.guards``): the early-message buffer, the live
    runs, the announcements refused by reason."""
    from prometheus_client import Gauge

    early = Gauge("rowsim_watcher_early", "The early-message buffer (before a run's RunInfo)", ["what"], registry=reg)
    refused = Gauge(
        "rowsim_watcher_refused_announcements", "Announcements not followed, by reason", ["reason"], registry=reg
    )
    for k, n in held.items():
        if k.startswith("early_"):
            early.labels(k.removeprefix("early_")).set(n)
        elif k.startswith("refused_"):
            refused.labels(k.removeprefix("refused_")).set(n)
    Gauge("rowsim_watcher_live_runs", "Runs followed live now", registry=reg).set(held.get("live_runs", 0))
