"""What the routes depend on, each read from ``request.app.state`` (set by ``create_app``) through
a function, so that a test can replace any of them with ``app.dependency_overrides[get_…]``."""

from __future__ import annotations

from typing import Annotated, Any, Protocol

from fastapi import Depends, HTTPException, Path, Request

from .store import RunNotFound, Store


class LiveRuns(Protocol):
    """What the watcher offers the API: live figures of runs being played now."""

    connected: bool

    def live_figures(self, run_id: str) -> dict | None: ...

    def counters(self) -> dict[str, int]: ...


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
RunId = Annotated[str, Path(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")]

#: The 404 of every route that names a run.
UNKNOWN_RUN: dict[int | str, dict[str, Any]] = {404: {"description": "unknown run"}}


def load_run(store: Store, run_id: str) -> dict:
    """The stored run, or a 404."""
    try:
        return store.run(run_id)
    except RunNotFound:
        raise HTTPException(status_code=404, detail=f"unknown run {run_id!r}") from None
