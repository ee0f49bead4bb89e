"""Markdown tables of a set of runs (each a folder with summary.json), for docs/results.md.

    python bench/tabulate.py runs/reference/*/        # any number of run folders

For every (strategy, λ): the mean over seeds (± the sample standard deviation) of the average
delay over vehicles that exited in the window and over all vehicles after draining, throughput
against ideal, and V2X messages and bytes per vehicle by kind; then the congestion onset of each
strategy (SPEC §7: the smallest λ at which the mean throughput falls below 95 % of ideal) and the
safety verdict of every run.
"""

from __future__ import annotations

import json
import statistics
import sys
from collections import defaultdict
from pathlib import Path


def mean_sd(xs: list[float]) -> str:
    xs = [x for x in xs if x is not None]
    if not xs:
        return "—"
    m = statistics.fmean(xs)
    return f"{m:.1f} ± {statistics.stdev(xs):.1f}" if len(xs) > 1 else f"{m:.1f}"


def main(folders: list[str]) -> None:
    runs = []
    for f in folders:
        p = Path(f) / "summary.json"
        if p.exists():
            runs.append(json.loads(p.read_text()))
    cells: dict[tuple[str, float], list[dict]] = defaultdict(list)
    for s in runs:
        cells[(s["strategy"], s["rate_veh_per_lane_h"])].append(s)
    print("| strategy | λ veh/(lane·h) | seeds | delay, exited in window (s) | delay, all arrived (s) | throughput / ideal | V2X msgs / veh | V2X bytes / veh | safe |")
    print("|---|---|---|---|---|---|---|---|---|")
    onset: dict[str, float | None] = {}
    for (strategy, rate), ss in sorted(cells.items()):
        ratio = statistics.fmean(s["throughput"] / s["ideal_throughput"] for s in ss)
        if ratio < 0.95 and strategy not in onset:
            onset[strategy] = rate
        lb = " (lower bound)" if any(s["avg_delay_all_is_lower_bound"] for s in ss) else ""
        print(
            f"| {strategy} | {rate:g} | {len(ss)} | {mean_sd([s['avg_delay_exited_s'] for s in ss])} | "
            f"{mean_sd([s['avg_delay_all_s'] for s in ss])}{lb} | "
            f"{statistics.fmean(s['throughput'] for s in ss):.0f} / {statistics.fmean(s['ideal_throughput'] for s in ss):.0f} ({ratio:.0%}) | "
            f"{statistics.fmean(s['v2x_messages_per_vehicle'] for s in ss):.1f} | {statistics.fmean(s['v2x_bytes_per_vehicle'] for s in ss):.0f} | "
            f"{sum(s['safe']['safe'] for s in ss)}/{len(ss)} |"
        )
    print("\n| strategy | congestion onset, λ veh/(lane·h) |")
    print("|---|---|")
    for strategy in sorted({k[0] for k in cells}):
        print(f"| {strategy} | {onset.get(strategy, 'none in the grid')} |")
    kinds = sorted({k for s in runs for k in s["v2x"]})
    if kinds:
        print("\nV2X messages per vehicle by kind (mean over seeds):\n")
        print("| strategy | λ | " + " | ".join(kinds) + " |")
        print("|---|---|" + "---|" * len(kinds))
        for (strategy, rate), ss in sorted(cells.items()):
            if not any(s["v2x"] for s in ss):
                continue
            vals = [statistics.fmean(s["v2x"].get(k, {"messages": 0})["messages"] / s["generated"] for s in ss) for k in kinds]
            print(f"| {strategy} | {rate:g} | " + " | ".join(f"{v:.2f}" for v in vals) + " |")
    notes = defaultdict(int)
    for s in runs:
        notes[(s["strategy"], "lane-order ties")] += s.get("rss_lane_order_ties", 0)
        notes[(s["strategy"], "deadlock breaks")] += s.get("rwa_deadlock_breaks", 0)
    print("\n" + ", ".join(f"{k[0]} {k[1]}: {v}" for k, v in sorted(notes.items()) if v) or "")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    main(sys.argv[1:])
