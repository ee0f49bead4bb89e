"""MCTS against the exact optimum on random snapshots: optimality gap and planning time.

    python bench/bench_mcts.py [--sizes 4,8,...] [--budgets 50,...] [--beam 32,48,...] [--snapshots 20]
                               [--snapshots-at 40=20] [--out bench/mcts_gap.json]
    python bench/bench_mcts.py --in-run 200,500,800 [--duration 300] [--param mcts_planner=beam]
    python bench/bench_mcts.py --effect 400,800 [--duration 300]

For every snapshot size, ``--snapshots`` random instances (``shared.strategies.mcts.snapshots.random_problem``:
vehicles over four lanes, movements 3 : 3 : 4, releases 1.5 s apart on average — a congested
junction) are solved exactly (``exact_order``), greedily, by tree search at each budget and by
beam search (``shared.strategies.mcts.beam``) at each width (``--beam``; ``--snapshots-at N=K``
takes K snapshots at size N instead).
Gap = (delay − optimum) / optimum over the instances (instances with a zero optimum are counted
by their absolute delay only). CPU time by ``time.process_time``. Prints a Markdown table.

``--in-run``: planning time per replan inside real runs (in-process, seed 1, the default
budget; ``--param NAME=VALUE`` to change it): every call of the planner is timed, with the
number of vehicles it ordered.

``--effect``: whole in-process runs (seed 1, no drain) with the tree and the beam planner at
their default budgets: throughput / ideal, mean delay, V2X messages per vehicle, safety and the
CPU time of the whole run (``time.process_time``).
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
from shared.strategies.mcts.beam import BeamResult, beam_order
from shared.strategies.mcts.params import MctsParams
from shared.strategies.mcts.schedule import exact_order, greedy_order
from shared.strategies.mcts.search import SearchResult, search
from shared.strategies.mcts.snapshots import random_problem


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="4,8,12,20,30,40")
    ap.add_argument("--budgets", default="50,200,1000,5000")
    ap.add_argument("--beam", default="32,48,64", help="beam widths")
    ap.add_argument("--snapshots", type=int, default=20)
    ap.add_argument("--snapshots-at", default="", metavar="N=K,...", help="K snapshots at size N instead")
    ap.add_argument("--out", default=None, help="write the raw figures as JSON here")
    ap.add_argument(
        "--in-run", default=None, metavar="RATES", help="time the planner inside runs at these rates instead"
    )
    ap.add_argument("--duration", type=float, default=300.0, help="demand window of --in-run runs (s)")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE", help="for --in-run")
    ap.add_argument("--effect", default=None, metavar="RATES", help="whole runs, tree against beam planner")
    args = ap.parse_args()
    if args.in_run:
        in_run([float(x) for x in args.in_run.split(",")], args.duration, args.param)
        return
    if args.effect:
        effect([float(x) for x in args.effect.split(",")], args.duration)
        return
    gaps(args)


def gaps(args: argparse.Namespace) -> None:
    """The optimality-gap table."""
    p, m = ModelParams(), MctsParams()
    sizes = [int(x) for x in args.sizes.split(",")]
    budgets = [int(x) for x in args.budgets.split(",")]
    widths = [int(x) for x in args.beam.split(",")] if args.beam else []
    counts = {int(n): int(k) for n, _, k in (x.partition("=") for x in args.snapshots_at.split(",") if x)}
    rows = []
    for n in sizes:
        acc: dict[str, list[float]] = {}
        for k in range(counts.get(n, args.snapshots)):
            for key, value in _snapshot(p, m, n, k, budgets, widths).items():
                acc.setdefault(key, []).append(value)
        rows.append(
            {"vehicles": n, "snapshots": len(acc["exact_s"])}
            | {key: (max if key.startswith("max_") else statistics.fmean)(v) for key, v in acc.items()}
        )
    _print_table(rows, budgets, widths)
    print(
        f"\n{args.snapshots} snapshots per size ({args.snapshots_at or 'no exceptions'}); the beam's largest gap over "
        f"the snapshots in brackets; machine: {platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}"
    )
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"snapshots": args.snapshots, "snapshots_at": counts, "rows": rows}, f, indent=1)


def _snapshot(p: ModelParams, m: MctsParams, n: int, k: int, budgets: list[int], widths: list[int]) -> dict[str, float]:
    """Snapshot ``k`` of size ``n``: every planner's gap and CPU time (s)."""
    problem = random_problem(p, n, np.random.default_rng([n, k]))
    out: dict[str, float] = {}
    found: dict[str, SearchResult | BeamResult] = {}
    for b in budgets:
        t0 = time.process_time()
        found[f"{b}"] = search(problem, b, np.random.default_rng([n, k, b]), m.uct_c, m.rollout_greedy_prob)
        out[f"time_{b}"] = time.process_time() - t0
    for w in widths:
        t0 = time.process_time()
        found[f"beam{w}"] = beam_order(problem, w)
        out[f"time_beam{w}"] = time.process_time() - t0
    t0 = time.process_time()
    # the best result as the incumbent bound only speeds the exact solver up
    best = min(found.values(), key=lambda r: r.delay_s).order if found else None
    _, opt = exact_order(problem, max_labels=5_000_000, incumbent=best)
    out["exact_s"] = time.process_time() - t0
    out["greedy_gap"] = _gap(greedy_order(problem)[1], opt)
    for key, r in found.items():
        out[f"gap_{key}"] = _gap(r.delay_s, opt)
    for w in widths:
        out[f"max_beam{w}"] = out[f"gap_beam{w}"]  # the table takes the largest over the snapshots
    return out


def _print_table(rows: list[dict], budgets: list[int], widths: list[int]) -> None:
    head = ["vehicles", "snapshots", "exact (ms)", "greedy gap"]
    head += [f"MCTS {b}: gap / ms" for b in budgets] + [f"beam {w}: gap (max) / ms" for w in widths]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        cells = [str(r["vehicles"]), str(r["snapshots"]), f"{1e3 * r['exact_s']:.1f}", f"{100 * r['greedy_gap']:.1f} %"]
        cells += [f"{100 * r[f'gap_{b}']:.1f} % / {1e3 * r[f'time_{b}']:.1f}" for b in budgets]
        cells += [
            f"{100 * r[f'gap_beam{w}']:.1f} % ({100 * r[f'max_beam{w}']:.1f} %) / {1e3 * r[f'time_beam{w}']:.1f}"
            for w in widths
        ]
        print("| " + " | ".join(cells) + " |")


def in_run(rates: list[float], duration_s: float, params: list[str]) -> None:
    from rowsim.inprocess import run_inprocess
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
            run_inprocess(_config(rate, duration_s, params))
        finally:
            REGISTRY["mcts"] = saved
        sizes = [n for n, _ in calls]
        cpu = [c for _, c in calls]
        print(
            f"| {rate:.0f} | {len(calls)} | {statistics.fmean(sizes):.1f} / {max(sizes)} | "
            f"{1e3 * statistics.fmean(cpu):.1f} / {1e3 * max(cpu):.1f} |"
        )


def _config(rate: float, duration_s: float, params: list[str]):
    from rowsim.cli import _param_overrides
    from shared.config import RunConfig

    cfg = RunConfig(strategy="mcts", rate_veh_per_lane_h=rate, duration_s=duration_s, seed=1, agents=1, max_drain_s=0)
    return cfg.with_params(_param_overrides(params)).validate()


def effect(rates: list[float], duration_s: float) -> None:
    """Whole runs with each planner: what the plans' quality and cost do to a run."""
    from rowsim.inprocess import run_inprocess
    from shared.results.outputs import build_summary

    print(
        "| λ veh/(lane·h) | planner | throughput / ideal | delay of exited (s) | messages / vehicle | safe | CPU (s) |"
    )
    print("|---|---|---|---|---|---|---|")
    for rate in rates:
        for planner in ("tree", "beam"):
            cfg = _config(rate, duration_s, [f"mcts_planner={planner}"])
            t0 = time.process_time()
            rec = run_inprocess(cfg)
            cpu = time.process_time() - t0
            s = build_summary(rec, wall_s=0.0, transport="inprocess")
            print(
                f"| {rate:.0f} | {planner} | {_num(s['throughput_ratio'], 3)} | {_num(s['avg_delay_exited_s'], 2)} | "
                f"{s['v2x_messages_per_vehicle']:.1f} | {s['safe']['safe']} | {cpu:.1f} |",
                flush=True,
            )
    m = MctsParams()
    print(f"\nin-process, seed 1, {duration_s:.0f} s, no drain; {m.iterations} iterations, beam width {m.beam_width}")


def _num(x: float | None, digits: int) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def _gap(delay: float, opt: float) -> float:
    return (delay - opt) / opt if opt > 1e-9 else 0.0


if __name__ == "__main__":
    main()
