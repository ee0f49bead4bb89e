"""A run's figures as it plays, as Server-Sent Events."""

from __future__ import annotations

import asyncio
import json
from typing import Annotated

from fastapi import APIRouter, Query, Request
from fastapi.responses import StreamingResponse

from ..deps import UNKNOWN_RUN, LiveDep, Origin, RunId, StoreDep, StreamIntervalDep, load_run
from ..models import metrics_of
from .view import EVENT_STREAM

router = APIRouter(prefix="/api/v1/runs")


@router.get("/{run_id}/stream", responses=EVENT_STREAM | UNKNOWN_RUN, response_class=StreamingResponse)
async def stream(
    run_id: RunId,
    request: Request,
    store: StoreDep,
    live: LiveDep,
    interval_s: StreamIntervalDep,
    max_events: Annotated[int, Query(ge=1, le=100000)] = 100000,
    origin: Origin = None,
):
    origin = load_run(store, run_id, origin)["origin"]

    async def events():
        for _ in range(max_events):
            r = load_run(store, run_id, origin)
            fig = (live.live_figures(run_id, origin) if live is not None else None) or metrics_of(r).model_dump()
            yield f"event: figures\ndata: {json.dumps(fig)}\n\n"
            if r["status"] == "finished" or await request.is_disconnected():
                yield "event: end\ndata: {}\n\n"
                return
            await asyncio.sleep(interval_s)

    return StreamingResponse(events(), media_type="text/event-stream")
