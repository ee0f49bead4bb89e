"""The cost of a tick against the vehicles on the road: does it grow no faster than linearly?

    python bench/bench_tick_cost.py                                  # rss, rwa, mcts, aim; λ = 100 … 2000; 300 s
    python bench/bench_tick_cost.py --strategies rwa --rates 100,800,2000 --repeats 3 --json bench/tick_cost.json

Each run is in-process with one agent process (``run_inprocess``, a sweep's layout), ``--duration``
seconds of demand (seed ``--seed``) and at most ``--max-drain`` seconds of drain (default none:
every tick is in the demand window). For each run:

* **ms/tick** — CPU time of the run (this process: the clock, the agents, the recorder and its
  safety checker, the manager for AIM) over its ticks (``RunResult.last_tick``);
* **vehicles** — the mean number of vehicles on the road per tick: every vehicle state of every
  frame (``RunResult.sensing.messages``, one per vehicle on the road per tick; the same count as
  the rows of the run's trace) over the ticks. Vehicles waiting in a lane's point queue are not
  on the road;
* **µs per vehicle-tick** — ms/tick over vehicles.

Per strategy, a least-squares line of ms/tick against vehicles (slope: µs per extra vehicle on the
road; intercept: ms per tick with none), and the growth: the per-vehicle cost at the top of the
range of λ over the one in its middle (``--rates``' middle entry; 800 for the default). A growth
of about 1.2 or less means the cost grows (at most) linearly; a fixed cost per tick spread over
more vehicles gives less than 1. With ``--repeats`` the rounds alternate (every strategy and λ once
per round) and each figure is the median. Before the timed runs, every strategy plays one
untimed run of 20 s at the first λ, so that what is paid once per process (imports, tables built on
first use) is not charged to the first timed run's ticks.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_rss import machine  # noqa: E402
from timing import fit_line, growth, measure, per_vehicle_us, spread  # noqa: E402

from rowsim.inprocess import run_inprocess  # noqa: E402
from shared.config import RunConfig  # noqa: E402
from shared.strategies import REGISTRY  # noqa: E402

DEFAULT_RATES = "100,200,400,800,1200,1600,2000"
WARMUP_S = 20.0  # demand of the untimed run each strategy plays first (s)


def tick_cost(strategy: str, rate: float, args: argparse.Namespace) -> dict:
    """One in-process run: CPU and wall (s), ticks, and vehicle-ticks on the road."""
    cfg = RunConfig(
        strategy=strategy,
        rate_veh_per_lane_h=rate,
        duration_s=args.duration,
        seed=args.seed,
        agents=1,
        max_drain_s=args.max_drain,
    )
    result, wall, cpu = measure(lambda: run_inprocess(cfg))
    return {"cpu": cpu, "wall": wall, "ticks": result.last_tick, "vehicle_ticks": result.sensing.messages}


def row_of(strategy: str, rate: float, runs: list[dict]) -> dict:
    """The figures of one strategy at one λ, medians over its runs (the vehicles are the same in each)."""
    ticks, vehicle_ticks = runs[0]["ticks"], runs[0]["vehicle_ticks"]
    ms = spread([r["cpu"] * 1000.0 / r["ticks"] for r in runs])
    vehicles = vehicle_ticks / ticks if ticks else 0.0
    return {
        "strategy": strategy,
        "rate_veh_per_lane_h": rate,
        "ticks": ticks,
        "vehicle_ticks": vehicle_ticks,
        "vehicles_per_tick": round(vehicles, 2),
        "ms_per_tick": ms["median"],
        "ms_per_tick_spread": ms,
        "wall_ms_per_tick": round(spread([r["wall"] * 1000.0 / r["ticks"] for r in runs])["median"], 3),
        "us_per_vehicle_tick": _round(per_vehicle_us(ms["median"], vehicles), 2),
    }


def _round(x: float | None, digits: int) -> float | None:
    return None if x is None else round(x, digits)


def fits_of(rows: list[dict], rates: list[float]) -> list[dict]:
    """Per strategy: the line of ms/tick against vehicles, and the growth top over middle."""
    out = []
    for strategy in dict.fromkeys(r["strategy"] for r in rows):
        mine = [r for r in rows if r["strategy"] == strategy]
        by_rate = {r["rate_veh_per_lane_h"]: r for r in mine}
        xs, ys = [r["vehicles_per_tick"] for r in mine], [r["ms_per_tick"] for r in mine]
        slope, intercept = fit_line(xs, ys) if len(set(xs)) >= 2 else (None, None)
        top, middle = by_rate[rates[-1]], by_rate[rates[len(rates) // 2]]
        out.append(
            {
                "strategy": strategy,
                "slope_us_per_vehicle": _round(None if slope is None else slope * 1000.0, 2),
                "intercept_ms": _round(intercept, 3),
                "top_rate": rates[-1],
                "middle_rate": rates[len(rates) // 2],
                "growth_top_over_middle": growth(top["us_per_vehicle_tick"], middle["us_per_vehicle_tick"]),
            }
        )
    return out


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--strategies", default="rss,rwa,mcts,aim", help="comma-separated (default rss,rwa,mcts,aim)")
    ap.add_argument("--rates", default=DEFAULT_RATES, help=f"comma-separated λ, veh/(lane·h) (default {DEFAULT_RATES})")
    ap.add_argument("--duration", type=float, default=300.0, help="demand window, s (default 300)")
    ap.add_argument("--max-drain", type=float, default=0.0, help="drain after the window, at most, s (default 0)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=1, help="rounds; figures are medians over them (default 1)")
    ap.add_argument("--json", default=None, help="also write the figures to this file")
    args = ap.parse_args(argv)
    bad = [s for s in args.strategies.split(",") if s not in REGISTRY or REGISTRY[s].engine != "agents"]
    if bad or args.repeats < 1:
        ap.error(f"strategies must be ones rowsim's agents play (not {bad}); --repeats at least 1")
    return args


def print_table(out: dict) -> None:
    def f(x: float | None, spec: str = ".2f") -> str:
        return "—" if x is None else format(x, spec)

    print(f"\nmachine: {out['machine']}; load average {out['load_before']} → {out['load_after']}\n")
    print("| strategy | λ veh/(lane·h) | vehicles on the road (mean per tick) | CPU ms/tick | µs per vehicle-tick |")
    print("|---|---|---|---|---|")
    for r in out["rows"]:
        print(
            f"| {r['strategy']} | {r['rate_veh_per_lane_h']:g} | {r['vehicles_per_tick']:.1f} | "
            f"{r['ms_per_tick']:.3f} | {f(r['us_per_vehicle_tick'], '.1f')} |"
        )
    print("\n| strategy | slope, µs per vehicle | intercept, ms/tick | per-vehicle cost, top λ / middle λ |")
    print("|---|---|---|---|")
    for r in out["fits"]:
        print(
            f"| {r['strategy']} | {f(r['slope_us_per_vehicle'], '.1f')} | {f(r['intercept_ms'], '.3f')} | "
            f"{f(r['growth_top_over_middle'])} ({r['top_rate']:g} / {r['middle_rate']:g}) |"
        )


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    strategies, rates = args.strategies.split(","), [float(x) for x in args.rates.split(",")]
    load_before = [round(x, 2) for x in os.getloadavg()]
    runs: dict[tuple[str, float], list[dict]] = {}
    for s in strategies:  # imports, tables built on first use: paid here, not by the first timed run
        warm = argparse.Namespace(**{**vars(args), "duration": min(args.duration, WARMUP_S), "max_drain": 0.0})
        tick_cost(s, rates[0], warm)
    for k in range(args.repeats):
        for rate in rates:
            for s in strategies:
                r = tick_cost(s, rate, args)
                runs.setdefault((s, rate), []).append(r)
                print(
                    f"round {k + 1}: {s} λ={rate:g}: {r['cpu'] * 1000 / r['ticks']:.3f} ms/tick, "
                    f"{r['vehicle_ticks'] / r['ticks']:.1f} vehicles",
                    file=sys.stderr,
                    flush=True,
                )
    rows = [row_of(s, rate, runs[(s, rate)]) for s in strategies for rate in rates]
    out = {
        "machine": machine(),
        "command": " ".join(["python", "bench/bench_tick_cost.py", *(sys.argv[1:] if argv is None else argv)]),
        "load_before": load_before,
        "load_after": [round(x, 2) for x in os.getloadavg()],
        **{k: getattr(args, k) for k in ("seed", "duration", "max_drain", "repeats")},
        "rows": rows,
        "fits": fits_of(rows, rates),
    }
    print_table(out)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
