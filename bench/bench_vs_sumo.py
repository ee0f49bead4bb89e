"""Wall time of rowsim's strategies against SUMO's on the same demand, side by side in one run.

    python bench/bench_vs_sumo.py                                   # rss, rwa at λ = 400 and 800, 3 repeats
    python bench/bench_vs_sumo.py --strategies rss,rwa,overpass,mcts --rates 800 --repeats 3 --json bench/vs_sumo.json

For every λ the runs alternate — rowsim's strategy, SUMO's all-way-stop model, the next strategy,
SUMO again … — so that whatever else the machine does falls on both alike; each figure is the
median over ``--repeats`` rounds, and the ratio is rowsim's median over SUMO's. rowsim plays
in-process with one agent process (``rowsim run --transport inprocess``, the speed of a sweep);
SUMO plays the same seed's arrivals with ``sumo`` (``rowsim.sumo.run_sumo``: its network build,
the run, and reading its outputs back into rowsim's terms; ``sumo_wall_s`` is the binary alone).
Both drain at most ``--max-drain`` seconds after the 20-minute window. Needs the sumo extra.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_rss import machine  # noqa: E402

from rowsim.inprocess import run_inprocess  # noqa: E402
from rowsim.sumo import run_sumo  # noqa: E402
from shared.config import RunConfig  # noqa: E402


def time_rowsim(strategy: str, rate: float, duration: float, drain: float, seed: int) -> float:
    cfg = RunConfig(
        strategy=strategy, rate_veh_per_lane_h=rate, duration_s=duration, seed=seed, agents=1, max_drain_s=drain
    )
    t0 = time.perf_counter()
    result = run_inprocess(cfg)
    wall = time.perf_counter() - t0
    assert result.safe or result.config.strategy == "overpass", result.safety
    return wall


def time_sumo(rate: float, duration: float, drain: float, seed: int) -> tuple[float, float]:
    t0 = time.perf_counter()
    run = run_sumo("allway_stop", seed, rate, duration, drain)
    return time.perf_counter() - t0, run.sumo_wall_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--strategies", default="rss,rwa")
    ap.add_argument("--rates", default="400,800")
    ap.add_argument("--duration", type=float, default=1200.0)
    ap.add_argument("--max-drain", type=float, default=600.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", default=None, help="also write the figures to this file")
    args = ap.parse_args()
    strategies = args.strategies.split(",")
    rows = []
    for rate in (float(x) for x in args.rates.split(",")):
        walls: dict[str, list[float]] = {s: [] for s in strategies}
        sumo_total: list[float] = []
        sumo_binary: list[float] = []
        for k in range(args.repeats):
            for s in strategies:  # alternate: strategy, SUMO, strategy, SUMO …
                walls[s].append(time_rowsim(s, rate, args.duration, args.max_drain, args.seed))
                total, binary = time_sumo(rate, args.duration, args.max_drain, args.seed)
                sumo_total.append(total)
                sumo_binary.append(binary)
                print(f"λ={rate:g} round {k + 1}: {s} {walls[s][-1]:.2f} s, sumo {total:.2f} s", file=sys.stderr)
        sumo_med, binary_med = statistics.median(sumo_total), statistics.median(sumo_binary)
        for s in strategies:
            med = statistics.median(walls[s])
            rows.append(
                {
                    "strategy": s,
                    "rate_veh_per_lane_h": rate,
                    "rowsim_wall_s": round(med, 3),
                    "sumo_wall_s": round(sumo_med, 3),
                    "sumo_binary_s": round(binary_med, 3),
                    "ratio": round(med / sumo_med, 2),
                    "ratio_to_binary": round(med / binary_med, 2),
                }
            )
    out = {
        "machine": machine(),
        "command": " ".join(["python", "bench/bench_vs_sumo.py", *sys.argv[1:]]),
        "seed": args.seed,
        "duration_s": args.duration,
        "max_drain_s": args.max_drain,
        "repeats": args.repeats,
        "rows": rows,
    }
    print(f"\nmachine: {out['machine']}\n")
    print(
        "| strategy | λ veh/(lane·h) | rowsim, s (median) | SUMO all-way stop, s | of which the sumo binary, s "
        "| rowsim / SUMO | rowsim / sumo binary |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['strategy']} | {r['rate_veh_per_lane_h']:g} | {r['rowsim_wall_s']:.2f} | {r['sumo_wall_s']:.2f} | "
            f"{r['sumo_binary_s']:.2f} | {r['ratio']:.1f}× | {r['ratio_to_binary']:.1f}× |"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
