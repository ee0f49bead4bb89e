"""Communication cost of each strategy, counted on the wire by the metrics service, checked
against the same runs in-process.

    python bench/bench_comm.py                                   # every strategy, λ = 200 and 600, 120 s
    python bench/bench_comm.py --strategies rwa --rates 400 --duration 300 --json bench/comm.json

For each (strategy, λ) the distributed stack plays the run over Zenoh (a router, the clock and
``--agents`` vehicle-agent processes) while the metrics service, a process of its own watching
the bus, counts every message itself; then the same configuration is played in-process. The
service's V2X counts by kind (messages, bytes, receivers) and its sensing counts must equal the
in-process run's exactly, or the benchmark fails. Wall times are reported, not checked.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_rss import machine  # noqa: E402

from rowsim.inprocess import run_inprocess  # noqa: E402
from rowsim.launcher import (  # noqa: E402
    free_port,
    run_distributed,
    shared_access,
    start_metrics_service,
    start_router,
    stop_processes,
)
from rowsim.sweep import parse_rates, parse_strategies  # noqa: E402
from shared.config import RunConfig  # noqa: E402
from shared.results.outputs import build_summary  # noqa: E402
from shared.strategies import REGISTRY  # noqa: E402


def get(url: str) -> dict:
    with urllib.request.urlopen(url, timeout=10) as r:
        return json.loads(r.read())


def watched(api: str, run_id: str, timeout_s: float = 60.0) -> dict:
    """The service's record of a run once it has seen the run end: summary and message counts."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            run = get(f"{api}/runs/{run_id}")
            if run["status"] == "finished":
                break
        except urllib.error.HTTPError as exc:
            if exc.code != 404:  # 404: not stored yet
                raise
        if time.monotonic() > deadline:
            raise SystemExit(f"the metrics service never saw run {run_id} finish")
        time.sleep(0.2)  # the service has no push for this; polling its REST API is what a client does
    return {"summary": run["summary"], "messages": get(f"{api}/runs/{run_id}/messages")}


def counted(messages: dict) -> tuple[dict, dict]:
    """V2X by kind and sensing, as the service's /messages lists them."""
    v2x = {
        c["kind"]: {"messages": c["messages"], "bytes": c["bytes"], "receivers": c["receivers"]}
        for c in messages["counts"]
        if c["channel"] == "v2x"
    }
    sensing = {
        c["kind"]: {"messages": c["messages"], "bytes": c["bytes"]}
        for c in messages["counts"]
        if c["channel"] == "sensing"
    }
    return v2x, sensing


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--strategies", default=",".join(REGISTRY.names), help="default: every strategy built")
    ap.add_argument("--rates", default="200,600")
    ap.add_argument("--duration", type=float, default=120.0)
    ap.add_argument("--max-drain", type=float, default=300.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--agents", type=int, default=2)
    ap.add_argument("--json", type=Path, help="also write the figures here")
    args = ap.parse_args()
    strategies, rates = parse_strategies(args.strategies), parse_rates(args.rates)
    endpoint, port = f"tcp/127.0.0.1:{free_port()}", free_port()
    api = f"http://127.0.0.1:{port}/api/v1"
    rows, mismatches = [], []
    with tempfile.TemporaryDirectory() as tmp:
        access = shared_access()
        router = start_router(endpoint, access=access)
        procs = [router]
        try:
            procs.append(
                start_metrics_service(
                    port, str(Path(tmp) / "bench.sqlite"), endpoint, credentials=access.credentials("metrics")
                )
            )
            for strategy in strategies:
                for rate in rates:
                    cfg = RunConfig(
                        strategy=strategy,
                        rate_veh_per_lane_h=rate,
                        duration_s=args.duration,
                        seed=args.seed,
                        agents=args.agents,
                        max_drain_s=args.max_drain,
                    ).validate()
                    run_id = f"comm-{strategy}-{rate:g}-{args.seed}"
                    t0 = time.perf_counter()
                    run_distributed(cfg, router_endpoint=endpoint, access=access, run_id=run_id)
                    wall_zenoh = time.perf_counter() - t0
                    seen = watched(api, run_id)
                    t0 = time.perf_counter()
                    local = build_summary(run_inprocess(cfg), transport="inprocess")
                    wall_inprocess = time.perf_counter() - t0
                    v2x, sensing = counted(seen["messages"])
                    equal = (
                        v2x == local["v2x"] and sensing == local["sensing"] and seen["summary"]["v2x"] == local["v2x"]
                    )
                    if not equal:
                        mismatches.append((strategy, rate, v2x, local["v2x"], sensing, local["sensing"]))
                    rows.append(
                        {
                            "strategy": strategy,
                            "rate_veh_per_lane_h": rate,
                            "generated": local["generated"],
                            "v2x_messages_wire": sum(c["messages"] for c in v2x.values()),
                            "v2x_messages_inprocess": local["v2x_messages"],
                            "v2x_bytes_wire": sum(c["bytes"] for c in v2x.values()),
                            "v2x_bytes_inprocess": local["v2x_bytes"],
                            "v2x_messages_per_vehicle": local["v2x_messages_per_vehicle"],
                            "v2x_bytes_per_vehicle": local["v2x_bytes_per_vehicle"],
                            "sensing_states": local["sensing"]["state"]["messages"],
                            "equal": equal,
                            "checks_ok": seen["summary"]["checks"]["ok"],
                            "wall_zenoh_s": round(wall_zenoh, 2),
                            "wall_inprocess_s": round(wall_inprocess, 2),
                        }
                    )
                    print(
                        f"{strategy} λ={rate:g}: {'equal' if equal else 'DIFFERENT'} "
                        f"({rows[-1]['v2x_messages_wire']} V2X messages on the wire)",
                        file=sys.stderr,
                    )
        finally:
            stop_processes(procs[::-1])
    out = {
        "machine": machine(),
        "command": " ".join(["python", "bench/bench_comm.py", *sys.argv[1:]]),
        "run": {"duration_s": args.duration, "max_drain_s": args.max_drain, "seed": args.seed, "agents": args.agents},
        "runs": rows,
    }
    print(f"\nmachine: {out['machine']}")
    print(
        f"{args.duration:g} s of demand, drain at most {args.max_drain:g} s, seed {args.seed}, "
        f"{args.agents} agent processes over Zenoh\n"
    )
    print(
        "| strategy | λ veh/(lane·h) | vehicles | V2X messages, wire / in-process | V2X bytes, wire / in-process "
        "| V2X msgs / veh | V2X bytes / veh | sensing states | equal | wall s, Zenoh / in-process |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['strategy']} | {r['rate_veh_per_lane_h']:g} | {r['generated']} | {r['v2x_messages_wire']} / "
            f"{r['v2x_messages_inprocess']} | {r['v2x_bytes_wire']} / {r['v2x_bytes_inprocess']} | "
            f"{r['v2x_messages_per_vehicle']:.2f} | {r['v2x_bytes_per_vehicle']:.1f} | {r['sensing_states']} | "
            f"{'yes' if r['equal'] else 'NO'} | {r['wall_zenoh_s']:.1f} / {r['wall_inprocess_s']:.1f} |"
        )
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")
    if mismatches:
        raise SystemExit(f"wire counts differ from the in-process runs: {mismatches}")


if __name__ == "__main__":
    main()
