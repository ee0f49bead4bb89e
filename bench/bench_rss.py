"""Wall time of a 20-minute RSS run, in-process and over Zenoh, and the per-tick barrier cost.

    python bench/bench_rss.py                      # λ = 800, 1200 s, agents 1 and 4, and in-process
    python bench/bench_rss.py --rate 400 --agents 1,2,4 --json bench/rss.json

The barrier cost is the slope of wall time against ticks for runs with no vehicles at all (λ = 0),
over Zenoh: what one lockstep tick costs (tick out, one frame back from every process) when no
vehicle has anything to compute. Every timed run also checks its vehicles.csv is identical to the
in-process run's, so the figures are for the same simulation.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import TypedDict

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rowsim.inprocess import run_inprocess  # noqa: E402
from rowsim.launcher import run_distributed  # noqa: E402
from shared.config import RunConfig  # noqa: E402
from shared.results.outputs import write_vehicles  # noqa: E402


def machine() -> str:
    model = "unknown CPU"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import os

    return (
        f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()} {platform.release()}"
    )


class Row(TypedDict):
    """One measured run, as it goes into the table and the JSON."""

    transport: str
    agents: int
    wall_s: float
    ticks: int
    vehicles_sha256: str


def timed(cfg: RunConfig, transport: str) -> tuple[float, str, int]:
    t0 = time.perf_counter()
    rec = (run_inprocess if transport == "inprocess" else run_distributed)(cfg)
    wall = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "vehicles.csv"
        write_vehicles(p, rec)
        digest = hashlib.sha256(p.read_bytes()).hexdigest()[:16]
    assert rec.safe, rec.safety
    assert rec.end is not None, "the run did not end"
    return wall, digest, rec.end.last_tick


def barrier_cost(agents: int, short_s: float = 30.0, long_s: float = 150.0) -> float:
    """Seconds per tick of an empty run over Zenoh with ``agents`` processes (slope, start-up removed)."""
    walls = []
    for d in (short_s, long_s):
        cfg = RunConfig(rate_veh_per_lane_h=0.0, duration_s=d, agents=agents, max_drain_s=0)
        walls.append(timed(cfg, "zenoh")[0])
    ticks = (long_s - short_s) / cfg.model.dt_s
    return (walls[1] - walls[0]) / ticks


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rate", type=float, default=800.0)
    ap.add_argument("--duration", type=float, default=1200.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--agents", default="1,4", help="comma-separated agent-process counts over Zenoh")
    ap.add_argument("--json", type=Path, help="also write the figures here")
    args = ap.parse_args()
    counts = [int(x) for x in args.agents.split(",")]
    rows: list[Row] = []
    base = dict(strategy="rss", rate_veh_per_lane_h=args.rate, duration_s=args.duration, seed=args.seed, max_drain_s=0)
    wall, ref, ticks = timed(RunConfig(**base, agents=1), "inprocess")
    rows.append({"transport": "inprocess", "agents": 1, "wall_s": wall, "ticks": ticks, "vehicles_sha256": ref})
    print(f"inprocess 1: {wall:.1f} s", file=sys.stderr)
    for n in counts:
        wall, digest, ticks = timed(RunConfig(**base, agents=n), "zenoh")
        if digest != ref:
            raise SystemExit(f"zenoh with {n} agents gave different vehicles.csv ({digest} != {ref})")
        rows.append({"transport": "zenoh", "agents": n, "wall_s": wall, "ticks": ticks, "vehicles_sha256": digest})
        print(f"zenoh {n}: {wall:.1f} s", file=sys.stderr)
    barrier = {n: barrier_cost(n) for n in counts}
    out = {
        "machine": machine(),
        "command": " ".join(["python", "bench/bench_rss.py", *sys.argv[1:]]),
        "run": {"strategy": "rss", "rate_veh_per_lane_h": args.rate, "duration_s": args.duration, "seed": args.seed},
        "runs": rows,
        "barrier_ms_per_tick": {str(n): round(1000 * v, 3) for n, v in barrier.items()},
    }
    print(f"\nmachine: {out['machine']}")
    print(f"RSS, λ = {args.rate:g} veh/(lane·h), {args.duration:g} s of demand, seed {args.seed}, no drain\n")
    print("| transport | agent processes | wall time (s) | ms per tick | vehicles.csv |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['transport']} | {r['agents']} | {r['wall_s']:.1f} | {1000 * r['wall_s'] / r['ticks']:.2f} "
            f"| {r['vehicles_sha256']} |"
        )
    print("\n| agent processes | barrier cost, empty run (ms per tick) |")
    print("|---|---|")
    for n, v in barrier.items():
        print(f"| {n} | {1000 * v:.2f} |")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
