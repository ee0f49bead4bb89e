"""Wall time of rowsim's strategies against SUMO's on the same demand, side by side in one run.

    python bench/bench_vs_sumo.py --strategies rss,rwa --rates 400,800 --repeats 3
    python bench/bench_vs_sumo.py --strategies rss,rwa,mcts --rates 400,800 --transports inprocess,zenoh \\
        --agents 4 --repeats 3 --json bench/vs_sumo.json

For every λ and every round, the runs alternate: rowsim's first (strategy, transport), SUMO as a
study runs it, the next (strategy, transport), SUMO as a study runs it again … and, once per
round, SUMO as rowsim's baseline runs it; whatever else the machine does falls on all alike. Each
figure is the median over ``--repeats`` rounds (SUMO-study's over all its runs at that λ).

* **rowsim** plays through ``rowsim.play.play``, the code path of ``rowsim run``: ``inprocess``
  with one agent process (the speed of a sweep), ``zenoh`` with ``--agents`` agent processes, a
  Zenoh router and the clock as processes of their own (``rowsim run --transport zenoh``). CPU is
  this process's plus its children's (the router, the clock, the agents) once they have exited.
* **SUMO-study** — the ``sumo`` binary as a study runs it: tripinfo (with collision output and
  log), no FCD (``run_sumo(fcd=False)``); its figure is the binary's wall time (``sumo_study_s``),
  the whole call — network build, routes, binary, reading tripinfo — is ``sumo_study_call_s``.
* **SUMO-baseline** — SUMO as rowsim's baseline runs it (``run_sumo``'s default, what
  ``rowsim run --strategy sumo_allway_stop`` does): FCD at every 0.1 s step, read back onto
  rowsim's paths and checked by rowsim's safety checker; its figure is the whole call.

The ratios are rowsim's median wall over SUMO-study's binary (``ratio_to_study``) and over
SUMO-baseline's whole call (``ratio_to_baseline``). Beside them, the work each simulated: the
vehicle-seconds on the road (``rowsim_vehicle_s``, ``sumo_vehicle_s``: Σ exit − insertion; a
strategy that holds vehicles in queues simulates more of them than SUMO's all-way stop does on the
same arrivals) and the wall time per vehicle per 0.1 s step (``rowsim_us_per_vehicle_step``,
``sumo_us_per_vehicle_step``, and their ratio ``ratio_per_vehicle_step``): the cost of the same
work, where the wall ratio is the cost of the same demand. Every run plays ``--duration`` seconds of demand
(seed ``--seed``) and drains at most ``--max-drain`` seconds. SUMO plays its all-way stop on
exactly the same arrivals. Before the timed runs, each strategy plays once in-process and SUMO
once, untimed, on 20 s of demand (first-use costs). Needs the sumo extra (``pip install -e '.[sumo]'``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_rss import machine  # noqa: E402
from timing import measure, ratio, spread, us_per_vehicle_step, vehicle_seconds  # noqa: E402

from rowsim.play import play  # noqa: E402
from rowsim.sumo import INSTALL_HINT, run_sumo, sumo_available  # noqa: E402
from rowsim.sumo.binaries import sumo_version  # noqa: E402
from shared.config import RunConfig  # noqa: E402
from shared.strategies import REGISTRY  # noqa: E402

TRANSPORTS = ("inprocess", "zenoh")
SUMO_MODES = ("study", "baseline")
SUMO_MODEL = "allway_stop"
WARMUP_S = 20.0  # demand of the untimed runs played first (s)


def time_rowsim(strategy: str, transport: str, agents: int, rate: float, args: argparse.Namespace) -> dict:
    """One rowsim run as ``rowsim run`` plays it: wall and CPU (s), safety, and its vehicles."""
    cfg = RunConfig(
        strategy=strategy,
        rate_veh_per_lane_h=rate,
        duration_s=args.duration,
        seed=args.seed,
        agents=agents,
        max_drain_s=args.max_drain,
    )
    played, wall, cpu = measure(lambda: play(cfg, transport))
    result = played.result
    vehicles = sorted((r.vehicle_id, r.insert_s, r.exit_s, r.enter_junction_s) for r in result.vehicles.values())
    vehicle_s = vehicle_seconds([(r.insert_s, r.exit_s) for r in result.vehicles.values()], result.t_s)
    return {
        "wall": wall,
        "cpu": cpu,
        "safe": bool(result.safe),
        "vehicles": vehicles,
        "ticks": result.last_tick,
        "vehicle_s": vehicle_s,
    }


def time_sumo(mode: str, rate: float, args: argparse.Namespace) -> dict:
    """One SUMO run: ``study`` (no FCD) or ``baseline`` (FCD read back and checked)."""
    run, wall, cpu = measure(
        lambda: run_sumo(SUMO_MODEL, args.seed, rate, args.duration, args.max_drain, fcd=mode == "baseline")
    )
    vehicle_s = vehicle_seconds([(v.insert_s, v.exit_s) for v in run.vehicles], run.end_s)
    return {"call": wall, "binary": run.sumo_wall_s, "cpu": cpu, "drained": run.drained, "vehicle_s": vehicle_s}


def warm_up(args: argparse.Namespace, modes: list[str]) -> None:
    """Untimed: each strategy in-process and SUMO once, on 20 s of demand, so that what this process
    pays once (imports, tables built on first use) and SUMO's first start from disk fall on no
    timed run."""
    short = argparse.Namespace(**{**vars(args), "duration": min(args.duration, WARMUP_S), "max_drain": 0.0})
    rate = float(args.rates.split(",")[0])
    for strategy in dict.fromkeys(args.strategies.split(",")):
        time_rowsim(strategy, "inprocess", 1, rate, short)
    if modes:
        time_sumo(modes[0], rate, short)


def variants(args: argparse.Namespace) -> list[tuple[str, str, int]]:
    """(strategy, transport, agent processes) of every rowsim run of a round, in order."""
    return [
        (s, t, 1 if t == "inprocess" else args.agents)
        for s in args.strategies.split(",")
        for t in args.transports.split(",")
    ]


def play_round(rate: float, k: int, args: argparse.Namespace, runs: dict, modes: list[str]) -> None:
    """One round at ``rate``: each rowsim variant then SUMO-study, then SUMO-baseline once."""
    for variant in variants(args):
        strategy, transport, agents = variant
        r = time_rowsim(strategy, transport, agents, rate, args)
        runs.setdefault(variant, []).append(r)
        line = f"λ={rate:g} round {k + 1}: {strategy}/{transport} {r['wall']:.2f} s (CPU {r['cpu']:.2f} s)"
        if "study" in modes:
            s = time_sumo("study", rate, args)
            runs.setdefault("study", []).append(s)
            line += f", sumo-study {s['binary']:.2f} s (call {s['call']:.2f} s)"
        print(line, file=sys.stderr, flush=True)
    if "baseline" in modes:
        b = time_sumo("baseline", rate, args)
        runs.setdefault("baseline", []).append(b)
        print(f"λ={rate:g} round {k + 1}: sumo-baseline {b['call']:.2f} s", file=sys.stderr, flush=True)


def rows_of(rate: float, runs: dict) -> tuple[list[dict], dict]:
    """The figures at ``rate``: one row per rowsim variant, and SUMO's own."""
    sumo: dict = {"rate_veh_per_lane_h": rate}
    for mode in SUMO_MODES:
        if mode in runs:
            sumo[mode] = {key: spread([r[key] for r in runs[mode]]) for key in ("call", "binary", "cpu")}
            sumo[mode]["drained"] = all(r["drained"] for r in runs[mode])
            sumo[mode]["vehicle_s"] = round(runs[mode][0]["vehicle_s"], 1)  # the same demand, every run
    study = sumo.get("study", {}).get("binary", {}).get("median")
    study_us = None
    if "study" in sumo:
        study_us = sumo["study"]["us_per_vehicle_step"] = us_per_vehicle_step(study, sumo["study"]["vehicle_s"])
    baseline = sumo.get("baseline", {}).get("call", {}).get("median")
    rows = []
    for (strategy, transport, agents), rs in ((v, r) for v, r in runs.items() if isinstance(v, tuple)):
        wall, cpu = spread([r["wall"] for r in rs]), spread([r["cpu"] for r in rs])
        reference = runs.get((strategy, "inprocess", 1), rs)[0]["vehicles"]
        vehicle_s = rs[0]["vehicle_s"]  # deterministic: the same in every round (same_as_inprocess)
        us = us_per_vehicle_step(wall["median"], vehicle_s)
        rows.append(
            {
                "strategy": strategy,
                "transport": transport,
                "agents": agents,
                "rate_veh_per_lane_h": rate,
                "rowsim_wall_s": wall["median"],
                "rowsim_cpu_s": cpu["median"],
                "rowsim_wall": wall,
                "rowsim_cpu": cpu,
                "ticks": rs[0]["ticks"],
                "safe": all(r["safe"] for r in rs),
                "same_as_inprocess": all(r["vehicles"] == reference for r in rs),
                "sumo_study_s": study,
                "sumo_study_call_s": sumo.get("study", {}).get("call", {}).get("median"),
                "sumo_baseline_s": baseline,
                "ratio_to_study": ratio(wall["median"], study),
                "ratio_to_baseline": ratio(wall["median"], baseline),
                "rowsim_vehicle_s": round(vehicle_s, 1),
                "sumo_vehicle_s": sumo.get("study", {}).get("vehicle_s"),
                "rowsim_us_per_vehicle_step": us,
                "sumo_us_per_vehicle_step": study_us,
                "ratio_per_vehicle_step": ratio(us, study_us),
            }
        )
    return rows, sumo


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--strategies", default="rss,rwa", help="comma-separated rowsim strategies (default rss,rwa)")
    ap.add_argument("--rates", default="400,800", help="comma-separated λ, veh/(lane·h) (default 400,800)")
    ap.add_argument("--transports", default="inprocess,zenoh", help="inprocess, zenoh or both (default both)")
    ap.add_argument("--agents", type=int, default=4, help="agent processes of a zenoh run (default 4)")
    ap.add_argument("--sumo", default="study,baseline", help="SUMO modes: study, baseline or both (default both)")
    ap.add_argument("--duration", type=float, default=1200.0, help="demand window, s (default 1200)")
    ap.add_argument("--max-drain", type=float, default=600.0, help="drain after the window, at most, s (default 600)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3, help="rounds; figures are medians over them (default 3)")
    ap.add_argument("--json", default=None, help="also write the figures to this file")
    args = ap.parse_args(argv)
    bad = [s for s in args.strategies.split(",") if s not in REGISTRY or REGISTRY[s].engine != "agents"]
    bad += [t for t in args.transports.split(",") if t not in TRANSPORTS]
    bad += [m for m in args.sumo.split(",") if m not in SUMO_MODES]
    if bad or args.repeats < 1 or args.agents < 1:
        ap.error(
            f"bad values {bad}: strategies rowsim's agents play, transports from {TRANSPORTS}, "
            f"SUMO modes from {SUMO_MODES}; --repeats and --agents at least 1"
        )
    return args


def _transport_name(row: dict) -> str:
    """``inprocess``, or ``zenoh ×N`` with its agent processes."""
    return row["transport"] + (f" ×{row['agents']}" if row["transport"] != "inprocess" else "")


def print_table(out: dict) -> None:
    def f(x: float | None, spec: str = ".2f") -> str:
        return "—" if x is None else format(x, spec)

    def times(x: float | None) -> str:
        return "—" if x is None else f"{x:.1f}×"

    print(
        f"\nmachine: {out['machine']}; {out['sumo_version']}; load average {out['load_before']} → {out['load_after']}\n"
    )
    print(
        "| strategy | transport | λ | rowsim wall s (CPU s) | SUMO-study s (whole call) | SUMO-baseline s "
        "| rowsim / SUMO-study | rowsim / SUMO-baseline |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in out["rows"]:
        name = _transport_name(r)
        flags = ("" if r["safe"] else " UNSAFE") + ("" if r["same_as_inprocess"] else " DIFFERS")
        print(
            f"| {r['strategy']}{flags} | {name} | {r['rate_veh_per_lane_h']:g} | {f(r['rowsim_wall_s'])} "
            f"({f(r['rowsim_cpu_s'])}) | {f(r['sumo_study_s'])} ({f(r['sumo_study_call_s'])}) "
            f"| {f(r['sumo_baseline_s'])} "
            f"| {times(r['ratio_to_study'])} | {times(r['ratio_to_baseline'])} |"
        )
    print(
        "\nThe same work: vehicle-seconds on the road, and wall time per vehicle per 0.1 s step "
        "(rowsim's median wall, SUMO-study's binary)\n"
    )
    print("| strategy | transport | λ | rowsim veh·s | SUMO veh·s | rowsim µs/veh-step | SUMO µs/veh-step | ratio |")
    print("|---|---|---|---|---|---|---|---|")
    for r in out["rows"]:
        name = _transport_name(r)
        print(
            f"| {r['strategy']} | {name} | {r['rate_veh_per_lane_h']:g} | {f(r['rowsim_vehicle_s'], '.0f')} "
            f"| {f(r['sumo_vehicle_s'], '.0f')} | {f(r['rowsim_us_per_vehicle_step'])} "
            f"| {f(r['sumo_us_per_vehicle_step'])} | {times(r['ratio_per_vehicle_step'])} |"
        )


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    modes = args.sumo.split(",")
    if not sumo_available():
        print(f"bench_vs_sumo: {INSTALL_HINT}", file=sys.stderr)
        return 2
    load_before = [round(x, 2) for x in os.getloadavg()]
    warm_up(args, modes)
    rows, sumo = [], []
    for rate in (float(x) for x in args.rates.split(",")):
        runs: dict = {}
        for k in range(args.repeats):
            play_round(rate, k, args, runs, modes)
        rate_rows, rate_sumo = rows_of(rate, runs)
        rows += rate_rows
        sumo.append(rate_sumo)
    out = {
        "machine": machine(),
        "sumo_version": sumo_version(),
        "command": " ".join(["python", "bench/bench_vs_sumo.py", *(sys.argv[1:] if argv is None else argv)]),
        "load_before": load_before,
        "load_after": [round(x, 2) for x in os.getloadavg()],
        **{k: getattr(args, k) for k in ("seed", "duration", "max_drain", "repeats", "agents", "transports")},
        "sumo_model": SUMO_MODEL,
        "rows": rows,
        "sumo": sumo,
    }
    print_table(out)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
