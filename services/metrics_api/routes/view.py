"""What the web page needs of a run: its replay (frames in a window of time, the charts' series,
the junction to scale) and, while it plays, a live stream of its frames."""

from __future__ import annotations

import asyncio
import json
import threading
from collections import OrderedDict
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query, Request
from fastapi.responses import StreamingResponse

from shared.config import RunConfig

from ..deps import UNKNOWN_RUN, LiveDep, Origin, RunId, StoreDep, load_run
from ..replay import FORMAT, MAX_WINDOW_S, NoReplay, Replay, decode, geometry
from ..store import Store

router = APIRouter(prefix="/api/v1/runs")

#: the latest time a replay window may name, s (a run is at most days long; a bound keeps every
#: number of a query finite)
MAX_TIME_S = 1e9

#: decoded replays of finished runs (they never change), most recently used last
_CACHE: OrderedDict[tuple[str, str], Replay] = OrderedDict()  # by (run id, origin)
_CACHE_SIZE = 4
_CACHE_LOCK = threading.Lock()

NO_REPLAY: dict[int | str, dict[str, Any]] = {
    **UNKNOWN_RUN,
    409: {
        "description": "the run has no replay data (stored without its trace) or is still playing; or the run "
        "id was announced from several origins: say which with `origin`"
    },
    400: {"description": "the window ends before it starts"},
    416: {"description": "the window starts past the run's end"},
}


def load_replay(store: Store, run_id: str, origin: str | None = None) -> tuple[dict, Replay | None, str]:
    """The stored run, its decoded replay (or None) and, without one, why not."""
    r = load_run(store, run_id, origin)
    if r["status"] != "finished":
        return r, None, "the run is still playing: its replay is stored once it finishes (watch it live)"
    key = (run_id, r["origin"])
    with _CACHE_LOCK:
        hit = _CACHE.get(key)
        if hit is not None:
            _CACHE.move_to_end(key)
            return r, hit, ""
    blob = store.replay(*key)
    if blob is None:
        return r, None, "the run was stored without its trace, so it cannot be replayed (rowsim run --no-trace)"
    fmt, data = blob
    if fmt != FORMAT:
        return r, None, f"the run's replay is in format {fmt!r}, this service reads {FORMAT!r}"
    try:
        rp = decode(data, RunConfig.from_dict(r["config"]))
    except (NoReplay, ValueError, KeyError) as exc:
        return r, None, f"the run's replay cannot be read: {exc}"
    with _CACHE_LOCK:
        _CACHE[key] = rp
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return r, rp, ""


@router.get("/{run_id}/view", responses=UNKNOWN_RUN)
def view(run_id: RunId, store: StoreDep, live: LiveDep, origin: Origin = None) -> dict:
    """Everything the page draws of a run that is not frames: the junction to scale, whether a
    replay is stored (and why not), its time span and V2X kinds, the charts' series."""
    r, rp, reason = load_replay(store, run_id, origin)
    watching = live is not None and getattr(live, "watching", lambda _: False)(run_id)
    cfg = RunConfig.from_dict(r["config"])
    out: dict[str, Any] = {
        "run_id": run_id,
        "origin": r["origin"],
        "status": r["status"],
        "live": bool(watching),
        "config": r["config"],
        "summary": r["summary"],
        "geometry": geometry(cfg.model),
        "replay": {"available": rp is not None, "reason": reason},
        "max_window_s": MAX_WINDOW_S,
    }
    if rp is not None:
        out["replay"] |= {
            "start_s": round(rp.first_tick * rp.dt_s, 6),
            "end_s": rp.end_s,
            "dt_s": rp.dt_s,
            "v2x_kept": rp.v2x_kept,
            "v2x_kinds": rp.v2x_kinds,
            "rows": int(len(rp.tick)),
            "v2x_messages": int(len(rp.v2x_tick)),
        }
        out["series"] = rp.series()
    return out


@router.get("/{run_id}/replay", responses=NO_REPLAY)
def replay(
    run_id: RunId,
    store: StoreDep,
    from_s: Annotated[
        float, Query(ge=0, le=MAX_TIME_S, allow_inf_nan=False, description="first time, s (a tick at or after it)")
    ] = 0.0,
    to_s: Annotated[
        float | None,
        Query(
            ge=0,
            le=MAX_TIME_S,
            allow_inf_nan=False,
            description=f"last time, s (default from_s + 10; at most from_s + {MAX_WINDOW_S:g})",
        ),
    ] = None,
    origin: Origin = None,
) -> dict:
    """The frames of a stored run in ``[from_s, to_s]``: every vehicle on the road at each tick
    (``columns``) and the V2X messages sent in those ticks (``v2x_columns``)."""
    _, rp, reason = load_replay(store, run_id, origin)
    if rp is None:
        raise HTTPException(status_code=409, detail=f"run {run_id!r} has no replay: {reason}")
    to = from_s + 10.0 if to_s is None else to_s
    if to < from_s:
        raise HTTPException(status_code=400, detail=f"to_s ({to:g}) is before from_s ({from_s:g})")
    if from_s > rp.end_s + 1e-9:
        raise HTTPException(
            status_code=416, detail=f"from_s ({from_s:g}) is past the end of run {run_id!r} ({rp.end_s:g} s)"
        )
    return {"run_id": run_id, **rp.window(from_s, to)}


#: the 200 of a Server-Sent Events route, as the OpenAPI document says it
EVENT_STREAM: dict[int | str, dict[str, Any]] = {
    200: {"description": "Server-Sent Events", "content": {"text/event-stream": {}}}
}


@router.get(
    "/{run_id}/live",
    response_class=StreamingResponse,
    responses=EVENT_STREAM | UNKNOWN_RUN | {429: {"description": "too many clients"}},
)
async def live_stream(run_id: RunId, request: Request, store: StoreDep, live: LiveDep, origin: Origin = None):
    """Server-Sent Events while the run plays: ``frame`` per tick (``columns`` of ``/replay``,
    with the V2X messages counted since the last frame), ``stats`` per simulated second (the
    charts' figures), ``dropped`` when this client was too slow and lost frames, and ``end`` once
    the run is over and stored (then its ``/replay`` serves it). A run that is not playing gets
    ``end`` at once. While several origins play one run id, the stream is of the first announced."""
    hub = getattr(live, "hub", None)
    watching = live is not None and hub is not None and getattr(live, "watching", lambda _: False)(run_id)
    if not watching:
        load_run(store, run_id, origin)  # a 404 if the run is unknown here too
    sub = hub.subscribe(run_id) if watching and hub is not None else None
    if watching and sub is None:
        raise HTTPException(status_code=429, detail=f"run {run_id!r} has too many live clients")

    async def events():
        try:
            yield f"event: hello\ndata: {json.dumps({'run_id': run_id, 'live': sub is not None})}\n\n"
            if sub is None:
                yield "event: end\ndata: {}\n\n"
                return
            dropped, idle = 0, 0.0
            while True:
                items = sub.take()
                if items:
                    idle = 0.0
                    if sub.dropped != dropped:
                        dropped = sub.dropped
                        yield f"event: dropped\ndata: {json.dumps({'dropped': dropped})}\n\n"
                    yield "".join(items)
                    continue
                if sub.ended:
                    yield "event: end\ndata: {}\n\n"
                    return
                if await request.is_disconnected():
                    return
                await asyncio.sleep(0.02)
                idle += 0.02
                if idle >= 10.0:  # a comment now and then, so that proxies keep the stream open
                    idle = 0.0
                    yield ": keep-alive\n\n"
        finally:
            if sub is not None and hub is not None:
                hub.unsubscribe(run_id, sub)

    return StreamingResponse(events(), media_type="text/event-stream", headers={"Cache-Control": "no-store"})
