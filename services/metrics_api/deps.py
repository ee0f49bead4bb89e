"""What the routes depend on, each read from ``request.app.state`` (set by ``create_app``) through
a function, so that a test can replace any of them with ``app.dependency_overrides[get_…]``."""

from __future__ import annotations

from typing import Annotated, Any, Protocol

from fastapi import Depends, HTTPException, Path, Query, Request

from .store import AmbiguousRun, RunNotFound, Store


class LiveRuns(Protocol):
    """What the watcher offers the API: live figures of runs being played now."""

    connected: bool

    def live_figures(self, run_id: str, origin: str | None = None) -> dict | None: ...

    def counters(self) -> dict[str, int]: ...

    def guards(self) -> dict[str, int]: ...


def get_store(request: Request) -> Store:
    return request.app.state.store


def get_live(request: Request) -> LiveRuns | None:
    """The watcher of the bus, or None when the service only serves its store."""
    return request.app.state.live


def get_stream_interval(request: Request) -> float:
    """Seconds between two events of a run's stream."""
    return request.app.state.stream_interval_s


StoreDep = Annotated[Store, Depends(get_store)]
LiveDep = Annotated[LiveRuns | None, Depends(get_live)]
StreamIntervalDep = Annotated[float, Depends(get_stream_interval)]

#: A run id in a path: a key-expression chunk (``shared.runtime.settings.RUN_ID_PATTERN``).
RunId = Annotated[str, Path(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$", examples=["demo"])]

#: Which of the runs stored under one run id (``Run.origin``); needed only when several have it.
Origin = Annotated[
    str | None,
    Query(
        min_length=1,
        max_length=40,
        pattern=r"^[A-Za-z0-9_-]+$",
        description="who announced the run (its `origin` in the list): needed only when a run id was "
        "announced from more than one origin (else a 409 lists them)",
    ),
]

#: The 404 and 409 of every route that names a run.
UNKNOWN_RUN: dict[int | str, dict[str, Any]] = {
    404: {"description": "unknown run"},
    409: {"description": "the run id was announced from several origins: say which with `origin`"},
}


def load_run(store: Store, run_id: str, origin: str | None = None) -> dict:
    """The stored run, a 404, or a 409 naming the origins when ``run_id`` alone is ambiguous."""
    try:
        return store.run(run_id, origin)
    except RunNotFound:
        shown = run_id if origin is None else f"{run_id} of origin {origin}"
        raise HTTPException(status_code=404, detail=f"unknown run {shown!r}") from None
    except AmbiguousRun as exc:
        raise HTTPException(
            status_code=409,
            detail=f"run id {run_id!r} was announced from {len(exc.origins)} origins: "
            f"{', '.join(exc.origins)}; say which with ?origin=",
        ) from None
