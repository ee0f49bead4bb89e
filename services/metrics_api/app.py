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
    GET /api/v1/runs/{run_id}/view         what the web page draws: the junction, replay span, charts' series
    GET /api/v1/runs/{run_id}/replay?from_s&to_s   frames of a stored run in a window of time
    GET /api/v1/runs/{run_id}/live         Server-Sent Events: every tick's frame while the run plays
    GET /metrics                           Prometheus text exposition
    GET /                                  the web page (static files under /web/)

A run is (run id, origin): ``origin`` (in every run's JSON) tells apart two runs announced under
one id; every route that names a run takes ``?origin=`` and needs it only then (else a 409).
With a token (``access``), every route but health and readiness needs it.
"""

from __future__ import annotations

from fastapi import Depends, FastAPI
from fastapi.staticfiles import StaticFiles

from .access import UNAUTHORIZED, require_token
from .deps import LiveRuns
from .routes import ROUTERS, health, web
from .routes.web import WEB_DIR
from .store import Store

__all__ = ["LiveRuns", "create_app"]


def create_app(
    store: Store, live: LiveRuns | None = None, stream_interval_s: float = 1.0, token: str | None = None
) -> FastAPI:
    """The API over ``store``; ``live``: the watcher of the bus, if any (its live figures, its
    counts, whether it is connected); ``stream_interval_s``: between two events of a run's stream;
    ``token``: what every route but health, readiness and the page needs (None: open; see
    ``access``). Each is what a dependency of ``deps`` reads, and can be overridden there."""
    app = FastAPI(title="rowsim metrics", version="1", description=__doc__)
    app.state.store = store
    app.state.live = live
    app.state.stream_interval_s = stream_interval_s
    app.state.token = token
    for router in ROUTERS:
        if token is None or router in (health.router, web.router):
            app.include_router(router)
        else:
            app.include_router(router, dependencies=[Depends(require_token)], responses=UNAUTHORIZED)
    app.mount("/web", StaticFiles(directory=WEB_DIR), name="web")
    return app
