"""Benchmark of the web view (issue 15), in a headless chromium driven by Playwright.

1. Frames per second the page draws while it replays a stored run at λ = 800 at its busiest
   (the most vehicles on the road), at 1×.
2. What the live stream adds to a run's wall time (first tick to last, without the processes'
   start-up): the same Zenoh run watched by the metrics service, with no client on its live
   stream, with a plain SSE reader, and with the page open (chromium drawing it, on the same cores).

    PYTHONPATH=. python bench/bench_web.py [--duration 400] [--live-duration 120] [--repeats 2]

Needs Playwright's Python package and Debian's chromium (``ROWSIM_CHROMIUM`` to point elsewhere).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

from playwright.sync_api import sync_playwright

from rowsim.inprocess import run_inprocess
from rowsim.launcher import (
    free_port,
    run_distributed,
    shared_access,
    start_metrics_service,
    start_router,
    stop_processes,
)
from services.metrics_api.ingest import save_result
from services.metrics_api.store import Store
from shared.config import RunConfig

CHROMIUM = os.environ.get("ROWSIM_CHROMIUM", "/usr/bin/chromium")


def get(url: str) -> dict:
    with urllib.request.urlopen(url, timeout=10) as r:
        return json.loads(r.read())


def launch(p):
    return p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])


def replay_fps(duration_s: float, rate: float, work: Path) -> dict:
    cfg = RunConfig(strategy="rwa", rate_veh_per_lane_h=rate, duration_s=duration_s, seed=1, agents=1, max_drain_s=60)
    t0 = time.monotonic()
    rec = run_inprocess(cfg, keep_trace=True, run_id="bench-replay")
    db = work / "replay.sqlite"
    store = Store(db)
    save_result(store, rec, source="rowsim-run")
    blob = store.replay("bench-replay")
    store.close()
    assert blob is not None
    print(f"replay run: {time.monotonic() - t0:.1f} s, {len(rec.trace or ())} trace rows, replay {len(blob[1])} bytes")
    port = free_port()
    service = start_metrics_service(port, str(db))
    try:
        series = get(f"http://127.0.0.1:{port}/api/v1/runs/bench-replay/view")["series"]
        busiest = max(range(len(series["on_road"])), key=lambda i: series["on_road"][i])
        t_busy = series["t_s"][busiest]
        with sync_playwright() as p:
            b = launch(p)
            page = b.new_page(viewport={"width": 1400, "height": 900})
            page.goto(f"http://127.0.0.1:{port}/?run=bench-replay")
            page.wait_for_function("window.rowsimView && window.rowsimView.state().mode === 'replay'")
            page.click("button[data-zoom=all]")
            page.locator("#seek").evaluate(
                "(el, t) => { el.value = String(t); el.dispatchEvent(new Event('input')); }", max(0.0, t_busy - 3)
            )
            page.wait_for_function("!window.rowsimView.state().loading")
            page.select_option("#speed", "1")
            page.click("#play")
            page.wait_for_timeout(1500)
            fps, vehicles, arrows = [], [], []
            for _ in range(10):
                page.wait_for_timeout(500)
                st = page.evaluate("window.rowsimView.state()")
                fps.append(page.evaluate("window.rowsimView.fps()"))
                vehicles.append(len(st["vehicles"]))
                arrows.append(len(st["arrows"]))
            page.screenshot(path=str(work / "busy.png"))
            b.close()
    finally:
        service.terminate()
        service.wait(timeout=15)
    return {
        "on_road_max": series["on_road"][busiest],
        "t_busy_s": t_busy,
        "vehicles_drawn": statistics.mean(vehicles),
        "arrows_drawn": statistics.mean(arrows),
        "fps_mean": statistics.mean(fps),
        "fps_min": min(fps),
        "replay_bytes": len(blob[1]),
        "trace_rows": len(rec.trace or ()),
        "v2x_messages": len(rec.v2x_log or ()),
    }


def sse_reader(url: str, stop: threading.Event, counts: dict) -> None:
    with urllib.request.urlopen(url, timeout=60) as r:
        for line in r:
            if line.startswith(b"event: frame"):
                counts["frames"] = counts.get("frames", 0) + 1
            if line.startswith(b"event: end") or stop.is_set():
                return


def live_overhead(duration_s: float, rate: float, repeats: int, work: Path) -> dict:
    cfg = RunConfig(strategy="rwa", rate_veh_per_lane_h=rate, duration_s=duration_s, seed=2, agents=2, max_drain_s=60)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    access = shared_access()
    router = start_router(endpoint, access=access)
    port = free_port()
    service = start_metrics_service(
        port, str(work / "live.sqlite"), endpoint, credentials=access.credentials("metrics")
    )
    walls: dict[str, list[float]] = {"no client": [], "SSE reader": [], "page": []}
    frames: dict[str, list[int]] = {"SSE reader": [], "page": []}
    try:
        with sync_playwright() as p:
            b = launch(p)
            for i in range(repeats):
                for mode in walls:
                    run_id = f"live-{i}-{mode.replace(' ', '')}"
                    stop, counts = threading.Event(), dict[str, int]()
                    page = None
                    if mode == "page":
                        page = b.new_page(viewport={"width": 1400, "height": 900})
                        page.goto(f"http://127.0.0.1:{port}/?run={run_id}")  # waits for the run to start
                    out: dict = {}
                    ticks: dict[str, float] = {}

                    def watch(rec, _agents, ticks=ticks) -> None:  # the ticks' wall time, without start-up
                        ticks.setdefault("first", time.monotonic())
                        ticks["last"] = time.monotonic()

                    def play(run_id=run_id, out=out, watch=watch) -> None:
                        out["r"] = run_distributed(
                            cfg, router_endpoint=endpoint, access=access, run_id=run_id, watch=watch
                        )

                    th = threading.Thread(target=play)
                    th.start()
                    reader = None
                    if mode == "SSE reader":
                        while True:
                            try:
                                if get(f"http://127.0.0.1:{port}/api/v1/runs/{run_id}")["status"] == "running":
                                    break
                            except OSError:
                                pass
                            time.sleep(0.05)
                        url = f"http://127.0.0.1:{port}/api/v1/runs/{run_id}/live"
                        reader = threading.Thread(target=sse_reader, args=(url, stop, counts), daemon=True)
                        reader.start()
                    th.join()
                    wall = ticks["last"] - ticks["first"]
                    walls[mode].append(wall)
                    if page is not None:
                        frames["page"].append(page.evaluate("window.rowsimView.state().drawn"))
                        page.close()
                    if reader is not None:
                        stop.set()
                        reader.join(timeout=30)
                        frames["SSE reader"].append(counts.get("frames", 0))
                    print(f"  {mode:>10}: run wall {wall:.2f} s ({out['r'].last_tick} ticks)")
            b.close()
    finally:
        stop_processes([service])
        stop_processes([router])
    base = statistics.mean(walls["no client"])
    return {
        "wall_s": {k: [round(w, 2) for w in v] for k, v in walls.items()},
        "added_pct": {k: round(100 * (statistics.mean(v) / base - 1), 1) for k, v in walls.items() if k != "no client"},
        "frames": frames,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rate", type=float, default=800)
    ap.add_argument("--duration", type=float, default=400, help="the replayed run's demand window, s")
    ap.add_argument("--live-duration", type=float, default=120, help="the live runs' demand window, s")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--screenshot", help="copy the busy replay's screenshot here")
    ap.add_argument("--skip-replay", action="store_true", help="only the live stream's cost")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        if not args.skip_replay:
            fps = replay_fps(args.duration, args.rate, work)
            print(json.dumps({"replay": fps}, indent=2))
            if args.screenshot:
                Path(args.screenshot).write_bytes((work / "busy.png").read_bytes())
        live = live_overhead(args.live_duration, args.rate, args.repeats, work)
        print(json.dumps({"live": live}, indent=2))


if __name__ == "__main__":
    main()
