"""What "the same run" means, for tests that compare a run with the same run played another way
(another process layout, another transport, in containers): everything but what the layout
decides by nature — wall time, the number of processes, and the tick and frame messages."""

from __future__ import annotations

import json
import urllib.request
from collections.abc import Callable

LAYOUT_KEYS = {"wall_s", "transport", "agents", "transport_messages"}  # documented as layout-dependent


def comparable(summary: dict) -> dict:
    s = {k: v for k, v in summary.items() if k not in LAYOUT_KEYS}
    s["config"] = {k: v for k, v in s["config"].items() if k != "agents"}
    # whose frames the safety verdict was computed from: the processes of the layout
    s["safety_basis"] = {k: v for k, v in s.get("safety_basis", {}).items() if k != "frames_of"}
    return s


def get_json(url: str, timeout_s: float = 5.0) -> dict:
    with urllib.request.urlopen(url, timeout=timeout_s) as r:
        return json.loads(r.read())


def rest_views(get: Callable[[str], dict], run_id: str) -> dict:
    """A finished run as the metrics API serves it (``get`` takes a path under /api/v1), less the
    layout: its summary, every vehicle, its metrics, its V2X and sensing counts."""
    run = get(f"/runs/{run_id}")
    vehicles = get(f"/runs/{run_id}/vehicles?limit=1000")
    assert vehicles["total"] <= 1000, "a run too long for one page of vehicles"
    messages = get(f"/runs/{run_id}/messages")
    messages["counts"] = [c for c in messages["counts"] if c["channel"] != "transport"]
    return {
        "status": run["status"],
        "summary": comparable(run["summary"]),
        "vehicles": vehicles["vehicles"],
        "metrics": get(f"/runs/{run_id}/metrics"),
        "messages": messages,
    }


def inprocess_views(config, run_id: str) -> dict:
    """The same run played in this process, stored and served by the metrics API's own code."""
    from fastapi.testclient import TestClient

    from rowsim.inprocess import run_inprocess
    from services.metrics_api.app import create_app
    from services.metrics_api.ingest import save_result
    from services.metrics_api.store import Store

    rec = run_inprocess(config, run_id=run_id)
    store = Store(":memory:")
    try:
        save_result(store, rec, source="watched", transport="inprocess")
        with TestClient(create_app(store)) as client:
            return rest_views(lambda path: client.get(f"/api/v1{path}").raise_for_status().json(), run_id)
    finally:
        store.close()
