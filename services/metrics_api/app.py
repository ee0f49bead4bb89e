"""The REST API of the metrics service (FastAPI). ``create_app`` is the composition root's
half that needs no bus: it serves whatever is in the store, plus the live figures a watcher holds.

Routes (all JSON unless said otherwise; the OpenAPI document at /openapi.json is the contract):

    GET /api/v1/health                     the process is up
    GET /api/v1/ready                      the store is open (and, if watching, the bus is connected)
    GET /api/v1/runs?limit&offset&strategy&status
    GET /api/v1/runs/{run_id}              configuration, status, summary
    GET /api/v1/runs/{run_id}/metrics      SPEC §7 figures overall, per lane, per movement, per minute; cross-checks
    GET /api/v1/runs/{run_id}/vehicles?limit&offset
    GET /api/v1/runs/{run_id}/messages     messages, bytes and receivers by channel and kind
    GET /api/v1/runs/{run_id}/stream       Server-Sent Events: the run's figures as it plays
    GET /api/v1/compare?run=A&run=B…       runs side by side, with ratios to the first
    GET /metrics                           Prometheus text exposition
"""

from __future__ import annotations

import asyncio
import json
from typing import Annotated, Any, Protocol

from fastapi import Depends, FastAPI, HTTPException, Path, Query, Request
from fastapi.responses import PlainTextResponse, StreamingResponse
from pydantic import BaseModel, Field

from .store import RunNotFound, Store

RUN_ID = Annotated[str, Path(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")]


class LiveRuns(Protocol):
    """What the watcher offers the API: live figures of runs being played now."""

    connected: bool

    def live_figures(self, run_id: str) -> dict | None: ...

    def counters(self) -> dict[str, int]: ...


# --- response models ------------------------------------------------------------------------
class MessageCount(BaseModel):
    messages: int
    bytes: int
    receivers: int | None = None


class Traffic(BaseModel):
    generated: int
    ideal_throughput: int
    throughput: int
    throughput_ratio: float | None
    avg_delay_exited_s: float | None
    avg_delay_all_s: float | None
    avg_delay_all_is_lower_bound: bool
    exited_total: int
    drained: bool


class Run(BaseModel):
    run_id: str
    status: str = Field(description="running | finished")
    source: str = Field(description="watched (over the bus) | rowsim-run")
    created_unix: float
    updated_unix: float
    config: dict[str, Any]
    summary: dict[str, Any] | None = Field(description="exactly the run's summary.json, once finished")


class RunList(BaseModel):
    total: int
    limit: int
    offset: int
    runs: list[Run]


class Minute(BaseModel):
    minute: int
    start_s: float
    arrived: int
    exited: int
    avg_delay_exited_s: float | None


class Metrics(BaseModel):
    run_id: str
    status: str
    t_s: float = Field(description="simulated time the figures are at")
    overall: Traffic | None
    by_lane: dict[str, Traffic]
    by_movement: dict[str, Traffic]
    per_minute: list[Minute]
    checks: dict[str, Any] = Field(
        description="wire counts against agents' reports; recomputed against reported delays"
    )


class Vehicle(BaseModel):
    vehicle_id: int
    lane_in: int
    movement: str
    arrival_s: float
    insert_s: float | None
    exit_s: float | None
    path_length_m: float
    free_flow_s: float
    delay_s: float | None


class VehiclePage(BaseModel):
    run_id: str
    total: int
    limit: int
    offset: int
    vehicles: list[Vehicle]


class ChannelCount(MessageCount):
    channel: str
    kind: str


class Messages(BaseModel):
    run_id: str
    v2x_messages_per_vehicle: float | None
    v2x_bytes_per_vehicle: float | None
    counts: list[ChannelCount]


class CompareRow(BaseModel):
    run_id: str
    strategy: str
    rate_veh_per_lane_h: float
    seed: int
    throughput: int
    ideal_throughput: int
    avg_delay_exited_s: float | None
    avg_delay_all_s: float | None
    v2x_messages_per_vehicle: float
    v2x_bytes_per_vehicle: float
    ratio_to_first: dict[str, float | None]


class Comparison(BaseModel):
    runs: list[CompareRow]


class Health(BaseModel):
    status: str
    detail: str = ""


def get_store(request: Request) -> Store:
    return request.app.state.store


StoreDep = Annotated[Store, Depends(get_store)]

TRAFFIC_KEYS = list(Traffic.model_fields)
RATIO_KEYS = (
    "throughput",
    "avg_delay_exited_s",
    "avg_delay_all_s",
    "v2x_messages_per_vehicle",
    "v2x_bytes_per_vehicle",
)


def _traffic(d: dict | None) -> dict | None:
    return None if d is None else {k: d[k] for k in TRAFFIC_KEYS}


def _ratio(a, b) -> float | None:
    if a is None or b is None or b == 0:
        return None
    return a / b


def create_app(store: Store, live: LiveRuns | None = None, stream_interval_s: float = 1.0) -> FastAPI:
    app = FastAPI(title="rowsim metrics", version="1", description=__doc__)
    app.state.store = store

    def load(store: Store, run_id: str) -> dict:
        try:
            return store.run(run_id)
        except RunNotFound:
            raise HTTPException(status_code=404, detail=f"unknown run {run_id!r}") from None

    @app.get("/api/v1/health", response_model=Health)
    def health() -> Health:
        return Health(status="ok")

    @app.get("/api/v1/ready", response_model=Health, responses={503: {"model": Health}})
    def ready(store: StoreDep):
        try:
            store.runs(1, 0)
        except Exception as exc:  # the database is not usable
            raise HTTPException(status_code=503, detail=f"store not ready: {exc}") from None
        if live is not None and not live.connected:
            raise HTTPException(status_code=503, detail="not connected to the bus")
        return Health(status="ready")

    @app.get("/api/v1/runs", response_model=RunList)
    def list_runs(
        store: StoreDep,
        limit: Annotated[int, Query(ge=1, le=1000)] = 100,
        offset: Annotated[int, Query(ge=0)] = 0,
        strategy: Annotated[str | None, Query(pattern=r"^[a-z]+$")] = None,
        status: Annotated[str | None, Query(pattern=r"^(running|finished)$")] = None,
    ) -> RunList:
        total, runs = store.runs(limit, offset, strategy, status)
        return RunList(
            total=total, limit=limit, offset=offset, runs=[Run(**{k: r[k] for k in Run.model_fields}) for r in runs]
        )

    @app.get("/api/v1/runs/{run_id}", response_model=Run, responses={404: {"description": "unknown run"}})
    def get_run(run_id: RUN_ID, store: StoreDep) -> Run:
        r = load(store, run_id)
        return Run(**{k: r[k] for k in Run.model_fields})

    def metrics_of(r: dict) -> Metrics:
        m = r["metrics"] or {"t_s": 0.0, "by_lane": {}, "by_movement": {}, "per_minute": [], "checks": {}}
        return Metrics(
            run_id=r["run_id"],
            status=r["status"],
            t_s=m["t_s"],
            overall=_traffic(r["summary"]),
            by_lane={k: _traffic(v) for k, v in m["by_lane"].items()},
            by_movement={k: _traffic(v) for k, v in m["by_movement"].items()},
            per_minute=m["per_minute"],
            checks=m["checks"],
        )

    @app.get("/api/v1/runs/{run_id}/metrics", response_model=Metrics, responses={404: {"description": "unknown run"}})
    def run_metrics(run_id: RUN_ID, store: StoreDep) -> Metrics:
        return metrics_of(load(store, run_id))

    @app.get(
        "/api/v1/runs/{run_id}/vehicles", response_model=VehiclePage, responses={404: {"description": "unknown run"}}
    )
    def run_vehicles(
        run_id: RUN_ID,
        store: StoreDep,
        limit: Annotated[int, Query(ge=1, le=1000)] = 100,
        offset: Annotated[int, Query(ge=0)] = 0,
    ) -> VehiclePage:
        load(store, run_id)
        total, rows = store.vehicles(run_id, limit, offset)
        return VehiclePage(run_id=run_id, total=total, limit=limit, offset=offset, vehicles=rows)

    @app.get("/api/v1/runs/{run_id}/messages", response_model=Messages, responses={404: {"description": "unknown run"}})
    def run_messages(run_id: RUN_ID, store: StoreDep) -> Messages:
        r = load(store, run_id)
        s = r["summary"] or {}
        return Messages(
            run_id=run_id,
            v2x_messages_per_vehicle=s.get("v2x_messages_per_vehicle"),
            v2x_bytes_per_vehicle=s.get("v2x_bytes_per_vehicle"),
            counts=store.messages(run_id),
        )

    @app.get("/api/v1/compare", response_model=Comparison, responses={404: {"description": "unknown run"}})
    def compare(
        store: StoreDep,
        run: Annotated[list[str], Query(min_length=2, max_length=10, description="run ids; ratios are to the first")],
    ) -> Comparison:
        rows = []
        for run_id in run:
            r = load(store, run_id)
            if r["summary"] is None:
                raise HTTPException(status_code=409, detail=f"run {run_id!r} has not finished")
            rows.append(r["summary"] | {"run_id": run_id})
        first = rows[0]
        out = [
            CompareRow(
                **{k: s[k] for k in CompareRow.model_fields if k != "ratio_to_first"},
                ratio_to_first={k: _ratio(s[k], first[k]) for k in RATIO_KEYS},
            )
            for s in rows
        ]
        return Comparison(runs=out)

    @app.get(
        "/api/v1/runs/{run_id}/stream",
        responses={404: {"description": "unknown run"}},
        response_class=StreamingResponse,
    )
    async def stream(
        run_id: RUN_ID, request: Request, store: StoreDep, max_events: Annotated[int, Query(ge=1, le=100000)] = 100000
    ):
        load(store, run_id)

        async def events():
            for _ in range(max_events):
                r = load(store, run_id)
                fig = (live.live_figures(run_id) if live is not None else None) or metrics_of(r).model_dump()
                yield f"event: figures\ndata: {json.dumps(fig)}\n\n"
                if r["status"] == "finished" or await request.is_disconnected():
                    yield "event: end\ndata: {}\n\n"
                    return
                await asyncio.sleep(stream_interval_s)

        return StreamingResponse(events(), media_type="text/event-stream")

    @app.get("/metrics", response_class=PlainTextResponse)
    def prometheus(store: StoreDep) -> PlainTextResponse:
        return PlainTextResponse(_exposition(store, live), media_type="text/plain; version=0.0.4")

    return app


def _exposition(store: Store, live: LiveRuns | None) -> str:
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
