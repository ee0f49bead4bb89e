"""Liveness and readiness of the service."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException

from ..deps import LiveDep, StoreDep
from ..models import Health

router = APIRouter(prefix="/api/v1")


@router.get("/health", response_model=Health)
def health() -> Health:
    return Health(status="ok")


@router.get("/ready", response_model=Health, responses={503: {"model": Health}})
def ready(store: StoreDep, live: LiveDep):
    try:
        store.runs(1, 0)
    except Exception as exc:  # the database is not usable
        raise HTTPException(status_code=503, detail=f"store not ready: {exc}") from None
    if live is not None and not live.connected:
        raise HTTPException(status_code=503, detail="not connected to the bus")
    return Health(status="ready")
