"""The stored runs: the list, one run, its figures, vehicles and message counts."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query

from ..deps import UNKNOWN_RUN, Origin, RunId, StoreDep, load_run
from ..models import ChannelCount, Messages, Metrics, Run, RunList, Vehicle, VehiclePage, metrics_of, run_of

router = APIRouter(prefix="/api/v1/runs")

#: Every integer of a query is bounded, so that none reaches SQLite out of its 64-bit range (a 422).
MAX_OFFSET = 2**31 - 1
Limit = Annotated[int, Query(ge=1, le=1000)]
Offset = Annotated[int, Query(ge=0, le=MAX_OFFSET)]


@router.get("", response_model=RunList)
def list_runs(
    store: StoreDep,
    limit: Limit = 100,
    offset: Offset = 0,
    strategy: Annotated[str | None, Query(pattern=r"^[a-z]+$")] = None,
    status: Annotated[str | None, Query(pattern=r"^(running|finished)$")] = None,
) -> RunList:
    total, runs = store.runs(limit, offset, strategy, status)
    return RunList(total=total, limit=limit, offset=offset, runs=[run_of(r) for r in runs])


@router.get("/{run_id}", response_model=Run, responses=UNKNOWN_RUN)
def get_run(run_id: RunId, store: StoreDep, origin: Origin = None) -> Run:
    return run_of(load_run(store, run_id, origin))


@router.get("/{run_id}/metrics", response_model=Metrics, responses=UNKNOWN_RUN)
def run_metrics(run_id: RunId, store: StoreDep, origin: Origin = None) -> Metrics:
    return metrics_of(load_run(store, run_id, origin))


@router.get("/{run_id}/vehicles", response_model=VehiclePage, responses=UNKNOWN_RUN)
def run_vehicles(
    run_id: RunId, store: StoreDep, limit: Limit = 100, offset: Offset = 0, origin: Origin = None
) -> VehiclePage:
    r = load_run(store, run_id, origin)
    total, rows = store.vehicles(run_id, limit, offset, r["origin"])
    vehicles = [Vehicle.model_validate(row) for row in rows]
    return VehiclePage(run_id=run_id, total=total, limit=limit, offset=offset, vehicles=vehicles)


@router.get("/{run_id}/messages", response_model=Messages, responses=UNKNOWN_RUN)
def run_messages(run_id: RunId, store: StoreDep, origin: Origin = None) -> Messages:
    r = load_run(store, run_id, origin)
    s = r["summary"] or {}
    return Messages(
        run_id=run_id,
        v2x_messages_per_vehicle=s.get("v2x_messages_per_vehicle"),
        v2x_bytes_per_vehicle=s.get("v2x_bytes_per_vehicle"),
        counts=[ChannelCount.model_validate(c) for c in store.messages(run_id, r["origin"])],
    )
