"""MCTS against the exact optimum on random snapshots: optimality gap and planning time.

    python bench/bench_mcts.py [--sizes 4,8,...] [--budgets 50,...] [--snapshots 20] [--out bench/mcts_gap.json]
    python bench/bench_mcts.py --in-run 200,500,800 [--duration 300]

For every snapshot size, ``--snapshots`` random instances (``shared.strategies.mcts.snapshots.random_problem``:
vehicles over four lanes, movements 3 : 3 : 4, releases 1.5 s apart on average — a congested
junction) are solved exactly (``exact_order``), greedily, and by tree search at each budget.
Gap = (delay − optimum) / optimum over the instances (instances with a zero optimum are counted
by their absolute delay only). CPU time by ``time.process_time``. Prints a Markdown table.

``--in-run``: planning time per replan inside real runs (in-process, seed 1, the default
budget): every call of the planner is timed, with the number of vehicles it ordered.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import statistics
import time

import numpy as np

from shared.model.params import ModelParams
from shared.strategies.mcts.params import MctsParams
from shared.strategies.mcts.schedule import exact_order, greedy_order
from shared.strategies.mcts.search import search
from shared.strategies.mcts.snapshots import random_problem


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="4,8,12,20,30,40")
    ap.add_argument("--budgets", default="50,200,1000,5000")
    ap.add_argument("--snapshots", type=int, default=20)
    ap.add_argument("--out", default=None, help="write the raw figures as JSON here")
    ap.add_argument(
        "--in-run", default=None, metavar="RATES", help="time the planner inside runs at these rates instead"
    )
    ap.add_argument("--duration", type=float, default=300.0, help="demand window of --in-run runs (s)")
    args = ap.parse_args()
    if args.in_run:
        in_run([float(x) for x in args.in_run.split(",")], args.duration)
        return
    p, m = ModelParams(), MctsParams()
    sizes = [int(x) for x in args.sizes.split(",")]
    budgets = [int(x) for x in args.budgets.split(",")]
    rows = []
    for n in sizes:
        keys = ["exact_s", "greedy_gap", *(f"gap_{b}" for b in budgets), *(f"time_{b}" for b in budgets)]
        acc: dict[str, list[float]] = {key: [] for key in keys}
        for k in range(args.snapshots):
            problem = random_problem(p, n, np.random.default_rng([n, k]))
            found = {}
            for b in budgets:
                t0 = time.process_time()
                found[b] = search(problem, b, np.random.default_rng([n, k, b]), m.uct_c, m.rollout_greedy_prob)
                acc[f"time_{b}"].append(time.process_time() - t0)
            t0 = time.process_time()
            # the best search result as the incumbent bound only speeds the exact solver up
            _, opt = exact_order(
                problem, max_labels=5_000_000, incumbent=min(found.values(), key=lambda r: r.delay_s).order
            )
            acc["exact_s"].append(time.process_time() - t0)
            acc["greedy_gap"].append(_gap(greedy_order(problem)[1], opt))
            for b in budgets:
                acc[f"gap_{b}"].append(_gap(found[b].delay_s, opt))
        rows.append({"vehicles": n} | {key: statistics.fmean(v) for key, v in acc.items()})
    head = ["vehicles", "exact (ms)", "greedy gap"] + [f"MCTS {b}: gap / ms" for b in budgets]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        cells = [str(r["vehicles"]), f"{1e3 * r['exact_s']:.1f}", f"{100 * r['greedy_gap']:.1f} %"]
        cells += [f"{100 * r[f'gap_{b}']:.1f} % / {1e3 * r[f'time_{b}']:.1f}" for b in budgets]
        print("| " + " | ".join(cells) + " |")
    print(
        f"\n{args.snapshots} snapshots per size; machine: {platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}"
    )
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"snapshots": args.snapshots, "rows": rows}, f, indent=1)


def in_run(rates: list[float], duration_s: float) -> None:
    from rowsim.inprocess import run_inprocess
    from shared.config import RunConfig
    from shared.strategies.mcts.strategy import MctsStrategy

    print("| λ veh/(lane·h) | plans | vehicles ordered (mean / max) | CPU per plan, ms (mean / max) |")
    print("|---|---|---|---|")
    for rate in rates:
        calls: list[tuple[int, float]] = []

        class Timed(MctsStrategy):
            def plan(self, round_tick, shares, t_s, previous, rng, calls=calls):
                t0 = time.process_time()
                out = super().plan(round_tick, shares, t_s, previous, rng)
                calls.append((len(out.slots), time.process_time() - t0))
                return out

        from shared.strategies import REGISTRY

        saved = REGISTRY["mcts"]
        REGISTRY["mcts"] = dataclasses.replace(saved, build=Timed)
        try:
            run_inprocess(
                RunConfig(
                    strategy="mcts", rate_veh_per_lane_h=rate, duration_s=duration_s, seed=1, agents=1, max_drain_s=0
                )
            )
        finally:
            REGISTRY["mcts"] = saved
        sizes = [n for n, _ in calls]
        cpu = [c for _, c in calls]
        print(
            f"| {rate:.0f} | {len(calls)} | {statistics.fmean(sizes):.1f} / {max(sizes)} | "
            f"{1e3 * statistics.fmean(cpu):.1f} / {1e3 * max(cpu):.1f} |"
        )


def _gap(delay: float, opt: float) -> float:
    return (delay - opt) / opt if opt > 1e-9 else 0.0


if __name__ == "__main__":
    main()
