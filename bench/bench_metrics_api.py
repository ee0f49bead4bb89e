"""Load benchmark of the metrics API (issue 17): requests per second and latency at 50 clients.

A store holding a few finished runs (in-process runs of each strategy, stored as ``rowsim run --db``
stores them) is served by the metrics service as a process (uvicorn on 127.0.0.1, as
``python -m services.metrics_api`` starts it); ``--clients`` threads, each with its own keep-alive
HTTP connection (``http.client``), ask in turn for the list of runs, one run, its figures, a page
of its vehicles, its message counts, a comparison of two runs and the Prometheus exposition, for
``--seconds`` seconds. Printed (and written as JSON with ``--out``): requests per second overall,
latency p50 / p90 / p99 / max overall and per route, and errors (any answer but 200, or none).

    PYTHONPATH=. python bench/bench_metrics_api.py [--clients 50] [--seconds 30] [--token] [--out FILE.json]

``--token`` runs the service with ``ROWSIM_API_TOKEN`` set and every client sending it.
"""

from __future__ import annotations

import argparse
import http.client
import json
import os
import platform
import secrets
import tempfile
import threading
import time
from pathlib import Path

from rowsim.inprocess import run_inprocess
from rowsim.launcher import free_port, service_env, start_metrics_service, stop_processes
from services.metrics_api.access import TOKEN_ENV
from services.metrics_api.ingest import save_result
from services.metrics_api.store import Store
from shared.config import RunConfig
from shared.results.outputs import build_summary

STRATEGIES = ("rss", "rwa", "aim", "overpass")


def fill_store(db: Path, duration_s: float) -> list[str]:
    """One finished run per strategy (λ = 600, seed 1, in-process); their run ids."""
    store = Store(db)
    ids = []
    try:
        for strategy in STRATEGIES:
            cfg = RunConfig(strategy=strategy, rate_veh_per_lane_h=600, duration_s=duration_s, seed=1, agents=1)
            rec = run_inprocess(cfg, keep_trace=True, run_id=f"bench-{strategy}")
            save_result(store, rec, source="rowsim-run", summary=build_summary(rec, wall_s=0.0, transport="inprocess"))
            ids.append(rec.run_id)
    finally:
        store.close()
    return ids


def routes(ids: list[str]) -> list[tuple[str, str]]:
    """(label, path) of the requests each client makes in turn."""
    a, b = ids[0], ids[1]
    return [
        ("runs", "/api/v1/runs?limit=100"),
        ("run", f"/api/v1/runs/{a}"),
        ("metrics", f"/api/v1/runs/{b}/metrics"),
        ("vehicles", f"/api/v1/runs/{a}/vehicles?limit=100&offset=10"),
        ("messages", f"/api/v1/runs/{b}/messages"),
        ("compare", f"/api/v1/compare?run={a}&run={b}"),
        ("prometheus", "/metrics"),
    ]


def client(port: int, plan: list[tuple[str, str]], start: int, until: float, headers: dict, out: list) -> None:
    """Ask ``plan`` round-robin (from ``start``) until ``until`` (monotonic s); append (label, s, ok)."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    i = start
    while time.monotonic() < until:
        label, path = plan[i % len(plan)]
        i += 1
        t0 = time.perf_counter()
        try:
            conn.request("GET", path, headers=headers)
            res = conn.getresponse()
            res.read()
            ok = res.status == 200
        except (OSError, http.client.HTTPException):
            ok = False
            conn.close()
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        out.append((label, time.perf_counter() - t0, ok))
    conn.close()


def pct(xs: list[float], p: float) -> float:
    """The ``p``-th percentile of ``xs`` (nearest rank), in ms."""
    s = sorted(xs)
    return 1000 * s[min(len(s) - 1, max(0, round(p / 100 * len(s)) - 1))]


def summary_of(samples: list[tuple[str, float, bool]], seconds: float) -> dict:
    lat = [s for _, s, _ in samples]
    by_route: dict[str, dict] = {}
    for label in dict.fromkeys(label for label, _, _ in samples):
        xs = [s for lb, s, _ in samples if lb == label]
        by_route[label] = {"requests": len(xs), "p50_ms": round(pct(xs, 50), 1), "p99_ms": round(pct(xs, 99), 1)}
    return {
        "requests": len(samples),
        "requests_per_s": round(len(samples) / seconds, 1),
        "errors": sum(1 for *_, ok in samples if not ok),
        "p50_ms": round(pct(lat, 50), 1),
        "p90_ms": round(pct(lat, 90), 1),
        "p99_ms": round(pct(lat, 99), 1),
        "max_ms": round(1000 * max(lat), 1),
        "by_route": by_route,
    }


def bench(clients: int, seconds: float, duration_s: float, token: bool) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        db = Path(tmp) / "bench.sqlite"
        t0 = time.monotonic()
        ids = fill_store(db, duration_s)
        print(f"store: {len(ids)} runs in {time.monotonic() - t0:.1f} s")
        secret = secrets.token_urlsafe(24) if token else None
        env = service_env() | ({TOKEN_ENV: secret} if secret else {})
        port = free_port()
        service = start_metrics_service(port, str(db), env=env)
        headers = {"Authorization": f"Bearer {secret}"} if secret else {}
        try:
            plan = routes(ids)
            samples: list[list] = [[] for _ in range(clients)]
            until = time.monotonic() + seconds
            threads = [
                threading.Thread(target=client, args=(port, plan, i, until, headers, samples[i]), daemon=True)
                for i in range(clients)
            ]
            t1 = time.monotonic()
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            wall = time.monotonic() - t1
        finally:
            stop_processes([service])
    result = summary_of([s for per in samples for s in per], wall)
    return {"clients": clients, "seconds": round(wall, 2), "token": token, "runs_stored": len(ids), **result}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--clients", type=int, default=50)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--run-duration", type=float, default=120.0, help="demand window of each stored run, s")
    ap.add_argument("--token", action="store_true", help="require a token (ROWSIM_API_TOKEN) and send it")
    ap.add_argument("--out", type=Path, default=None, help="write the figures as JSON")
    args = ap.parse_args()
    res = bench(args.clients, args.seconds, args.run_duration, args.token)
    res["machine"] = {
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "load_average_1min_at_end": round(os.getloadavg()[0], 2),
    }
    print(json.dumps(res, indent=2))
    print(
        f"{res['clients']} clients, {res['seconds']:.0f} s: {res['requests_per_s']:.0f} requests/s, "
        f"p50 {res['p50_ms']:.1f} ms, p99 {res['p99_ms']:.1f} ms, errors {res['errors']}"
    )
    if args.out:
        args.out.write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
