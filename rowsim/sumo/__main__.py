"""``python -m rowsim.sumo``: SUMO's junction models on rowsim's demand, one table row per run.

Example (issue 12's measurement)::

    python -m rowsim.sumo --rate 600 --duration 1200 --seed 1 --boxes 6,11 --out runs/sumo

Each run's ``summary.json`` and ``vehicles.csv`` go to ``OUT/<model>/box<size>/`` when ``--out``
is given; the table is printed (Markdown) and written to ``OUT/table.md``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from shared.results.files import write_text

from .binaries import SumoMissing
from .files import write_outputs
from .network import JUNCTION_TYPES
from .run import SumoRun, run_sumo

COLUMNS = (
    "model",
    "box (m)",
    "throughput / ideal",
    "mean delay exited in window (s)",
    "mean delay all (s)",
    "drained (end s)",
    "rowsim checker violations (ticks)",
    "overlapping pairs by rowsim conflict kind (of which opposing lefts)",
    "SUMO collisions (log / pairs)",
    "SUMO emergency braking",
    "wall (s): sumo / total",
)


def _f(x: float | None, digits: int = 1) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


def table_row(run: SumoRun) -> list[str]:
    s = run.summary()
    viol = ", ".join(f"{k} {v}" for k, v in run.safety["violations"].items()) or "none"
    kinds = ("cross", "merge", "near", "same_lane", "none", "opposing_left")
    pairs = ", ".join(f"{k} {run.overlap_pairs[k]}" for k in kinds if k in run.overlap_pairs) or "none"
    ratio = s["throughput_ratio"]
    return [
        run.model,
        f"{2 * run.junction_half_m:g}",
        f"{s['throughput']}/{s['ideal_throughput']} = {_f(None if ratio is None else 100 * ratio)} %",
        _f(s["avg_delay_exited_s"]),
        _f(s["avg_delay_all_s"]) + ("" if s["drained"] else " (lower bound)"),
        f"{'yes' if s['drained'] else 'no'} ({run.end_s:.1f})",
        viol,
        pairs,
        f"{run.sumo_warnings['collision']} / {run.sumo_collisions['pairs']}",
        str(run.sumo_warnings["emergency_braking"]),
        f"{run.sumo_wall_s:.1f} / {run.wall_s:.1f}",
    ]


def markdown(rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rowsim.sumo", description=__doc__.splitlines()[0])
    ap.add_argument("--models", default=",".join(JUNCTION_TYPES), help="comma-separated SUMO junction types")
    ap.add_argument("--boxes", default="6", help="comma-separated junction box sizes (m), e.g. 6,11")
    ap.add_argument("--rate", type=float, default=600.0, help="arrival rate, veh/(lane·h)")
    ap.add_argument("--duration", type=float, default=1200.0, help="demand window (s)")
    ap.add_argument("--max-drain", type=float, default=1800.0, help="time allowed to drain after it (s)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None, help="folder for summaries, vehicles.csv and table.md")
    args = ap.parse_args(argv)
    rows = []
    try:
        for box in (float(b) for b in args.boxes.split(",")):
            for model in args.models.split(","):
                run = run_sumo(model, args.seed, args.rate, args.duration, args.max_drain, junction_half_m=box / 2)
                rows.append(table_row(run))
                print(" | ".join(rows[-1]), file=sys.stderr, flush=True)
                if args.out is not None:
                    write_outputs(args.out / model / f"box{box:g}", run)
    except SumoMissing as e:
        print(e, file=sys.stderr)
        return 2
    text = markdown(rows)
    print(text)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        write_text(args.out / "table.md", text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
