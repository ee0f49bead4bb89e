"""``rowsim``: the command-line tool.

Exit codes: 0 a safe run; 2 a bad argument; 3 the run finished but broke the safety invariant
(SPEC §8) — its results are written and marked unsafe; 4 the run finished but saw protocol
violations (a message a process was not allowed to send: its results are written, marked, and not
to be trusted); 1 the run itself failed. ``rowsim sweep`` says the same of its runs (3 if any was
unsafe, 1 if any failed). A run whose results cannot be written after it is exit 1 (its figures
printed, the file named). Stopped by a signal: 128 + its number (130 SIGINT, 143 SIGTERM, 129
SIGHUP); `rowsim up` exits 0 on each, a stack stopped on request.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import sys
import uuid
from pathlib import Path

from shared.config import RunConfig, param_names, parse_param, split_flat
from shared.model.params import ConfigError
from shared.results.files import BadDestination, check_db, check_out_dir
from shared.runtime.loop import Stopped, stopped_by
from shared.strategies import REGISTRY

from .play import ROUTERS

EXIT_UNSAFE = 3
EXIT_VIOLATIONS = 4


def _param_overrides(pairs: list[str]) -> dict:
    """``NAME=VALUE`` pairs of ``--param`` as flat parameters (``shared.config``)."""
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep:
            raise ConfigError(f"--param takes NAME=VALUE with NAME one of: {', '.join(param_names())}; got {pair!r}")
        out[key] = parse_param(key, value)
    return out


def shared_run_options(args: argparse.Namespace) -> dict:
    """The RunConfig fields of the options a run and a sweep share (all but strategy, rate, seed)."""
    return {
        "duration_s": args.duration,
        "agents": args.agents,
        "max_drain_s": args.max_drain,
        **dict(zip(("model", "strategy_params", "channel"), split_flat(_param_overrides(args.param or [])))),
    }


def config_from_args(args: argparse.Namespace) -> RunConfig:
    return RunConfig(
        strategy=args.strategy, rate_veh_per_lane_h=args.rate, seed=args.seed, **shared_run_options(args)
    ).validate()


def env_or_option(variable: str, value: str, option: str) -> str:
    """What to call a setting in an error: the variable it came from if that holds it, else the option."""
    return variable if os.environ.get(variable) == value else option


def print_summary(s: dict, out_dir: Path, stream=sys.stdout, written: bool = True) -> None:
    def f(x, spec=".2f"):
        return "—" if x is None else format(x, spec)

    safe = s["safe"]
    rows = [
        ("strategy", s["strategy"]),
        ("arrival rate", f"{s['rate_veh_per_lane_h']:g} veh/(lane·h)"),
        ("seed / duration", f"{s['seed']} / {s['duration_s']:g} s"),
        ("transport", f"{s['transport']} ({s['agents']} agent process{'es' if s['agents'] != 1 else ''})"),
        ("generated", str(s["generated"])),
        ("throughput / ideal", f"{s['throughput']} / {s['ideal_throughput']}  ({f(s['throughput_ratio'], '.1%')})"),
        ("avg delay, exited in window", f"{f(s['avg_delay_exited_s'])} s"),
        (
            "avg delay, all arrived",
            f"{f(s['avg_delay_all_s'])} s"
            + ("  (lower bound: not drained)" if s["avg_delay_all_is_lower_bound"] else ""),
        ),
        ("V2X per vehicle", f"{s['v2x_messages_per_vehicle']:.2f} messages, {s['v2x_bytes_per_vehicle']:.1f} bytes"),
        *((key.replace("_", " "), str(s[key])) for key in REGISTRY[s["strategy"]].counts),
        *channel_rows(s),
        ("safety", "OK" if safe["safe"] else f"FAILED {safe['violations']}"),
        *[("protocol violations", f"{n} — NOT TRUSTED") for n in [violations_of(s)] if n],
        *(
            [("reference: across lanes", f"{safe['cross_lane']} (expected: movements on bridges)")]
            if "cross_lane" in safe
            else []
        ),
        ("wall time", f"{f(s['wall_s'], '.1f')} s"),
        ("results", str(out_dir) if written else f"NOT WRITTEN to {out_dir} (see the error below)"),
    ]
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        stream.write(f"  {k:<{width}}  {v}\n")


def cmd_run(args: argparse.Namespace) -> int:
    try:
        config = config_from_args(args)
        check_out_dir(Path(args.out))  # before the run, so that it is not computed to be lost
        if args.db:
            check_db(Path(args.db), env_or_option("ROWSIM_DB", args.db, "--db"))
    except (ConfigError, TypeError, BadDestination) as exc:
        print(f"rowsim run: error: {exc}", file=sys.stderr)
        return 2
    trace = args.trace if args.trace is not None else config.duration_s < 600
    keep_trace = trace or bool(args.db)  # the store keeps the run's replay, even without trace.csv
    out_dir = Path(args.out)
    from .play import play
    from .sumo import SumoMissing

    try:
        played = play(
            config,
            args.transport,
            keep_trace=keep_trace,
            progress=not args.quiet,
            run_id=uuid.uuid4().hex[:12],
            router=args.router,
        )
    except KeyboardInterrupt:
        print("rowsim run: interrupted", file=sys.stderr)
        return 130
    except Stopped as why:  # SIGTERM, SIGHUP: the run's processes are stopped on the way out
        print(f"rowsim run: stopped by {why}", file=sys.stderr)
        return why.exit_code
    except SumoMissing as exc:  # a SUMO baseline without the optional sumo extra
        print(f"rowsim run: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # a failed run: say what, loudly
        print(f"rowsim run: FAILED: {exc}", file=sys.stderr)
        return 1
    summary = played.summary
    errors = keep_run(played, out_dir, trace, args.db)
    print_summary(summary, out_dir, written=not any(e.startswith("results") for e in errors))
    for error in errors:  # the figures above are the run's; what follows is what was lost
        print(f"rowsim run: FAILED: {error}", file=sys.stderr)
    if errors:
        return 1
    if violations_of(summary):
        print(
            f"rowsim run: PROTOCOL VIOLATIONS — {violations_of(summary)} message(s) the stack must not believe "
            f"{summary['protocol_violations']['by_kind']}; first: {summary['protocol_violations']['first'][:3]}; "
            "the results are not to be trusted",
            file=sys.stderr,
        )
        return EXIT_VIOLATIONS
    if not summary["safe"]["safe"]:
        print(
            f"rowsim run: UNSAFE RUN — the safety invariant was broken: {summary['safe']['violations']}; "
            f"first: {summary['safe']['first_violations'][:3]}"
            + (" (a finding about SUMO's junction model: docs/sumo.md)" if "sumo" in summary else ""),
            file=sys.stderr,
        )
        return EXIT_UNSAFE
    return 0


def keep_run(played, out_dir: Path, trace: bool, db: str | None) -> list[str]:
    """Write the run's folder and store it in ``db``; what could not be done, one line each (a
    failed write leaves the folder's old files, never a truncated one: shared.results.files)."""
    import sqlite3

    errors = []
    try:
        played.write(out_dir, trace)  # trace.csv only if asked: the replay is for the store
    except OSError as exc:
        errors.append(f"results not written: {exc}")
    if db:
        from services.metrics_api.ingest import save_result
        from services.metrics_api.store import Store

        try:
            store = Store(db)
            try:
                save_result(store, played.result, source="rowsim-run", summary=played.summary)
            finally:
                store.close()
        except (OSError, sqlite3.Error) as exc:
            errors.append(f"run not stored in {db}: {exc}")
    return errors


def channel_rows(summary: dict) -> list[tuple[str, str]]:
    """The V2X channel's line of the printed summary, when it lost, delayed or repeated anything."""
    ch = summary.get("v2x_channel", {})
    if not (ch.get("lost") or ch.get("delayed") or summary.get("v2x_retransmissions")):
        return []
    return [
        (
            "V2X channel",
            f"{ch['lost']} of {ch['receivers']} deliveries lost, {ch['delayed']} late, "
            f"{summary.get('v2x_retransmissions', 0)} retransmissions; load {ch['load_mean_share']:.2%} mean, "
            f"{ch['load_peak_share']:.2%} peak",
        )
    ]


def violations_of(summary: dict) -> int:
    """How many protocol violations a run's summary reports (none in a SUMO baseline's)."""
    return summary.get("protocol_violations", {}).get("total", 0)


def cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep import Sweep, SweepConflict, parse_grid, parse_rates, parse_seeds, parse_strategies, run_sweep

    try:
        strategies, rates, seeds = parse_strategies(args.strategies), parse_rates(args.rates), parse_seeds(args.seeds)
        base = RunConfig(
            strategy=strategies[0], rate_veh_per_lane_h=rates[0], seed=seeds[0], **shared_run_options(args)
        )
        grid = parse_grid(args.grid or [])
        sweep = Sweep(strategies, rates, seeds, base, keep_trace=args.trace, grid=grid).validate()
        check_out_dir(Path(args.out))
        result = run_sweep(sweep, Path(args.out), jobs=args.jobs)
    except (ConfigError, TypeError, SweepConflict, BadDestination) as exc:
        print(f"rowsim sweep: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # the sweep folder cannot be written
        print(f"rowsim sweep: FAILED: {exc}", file=sys.stderr)
        return 1
    out = Path(args.out)
    if result.interrupted:
        print(
            f"rowsim sweep: interrupted; the same command resumes it ({out / 'runs.csv'} holds the runs so far)",
            file=sys.stderr,
        )
        return result.interrupted
    print(f"rowsim sweep: {result.cells} runs in {out}; {out / 'runs.csv'} (rowsim report {out} plots them)")
    for cell, error in result.failed:
        print(f"rowsim sweep: FAILED run {cell.label()}: {error}", file=sys.stderr)
    for cell in result.findings:
        print(
            f"rowsim sweep: finding: rowsim's checker found violations in the SUMO baseline run {cell.label()} "
            "(SUMO's junction model; kept in the report, see docs/sumo.md)",
            file=sys.stderr,
        )
    if result.unsafe:
        print(
            f"rowsim sweep: UNSAFE RUNS — the safety invariant was broken in {len(result.unsafe)}: "
            f"{', '.join(c.label() for c in result.unsafe)}; flagged in runs.csv, excluded by the report",
            file=sys.stderr,
        )
    if result.failed:
        return 1
    return EXIT_UNSAFE if result.unsafe else 0


def cmd_report(args: argparse.Namespace) -> int:
    from .report import ReportError, write_report

    try:
        check_out_dir(Path(args.out or args.dir[0]), "--out" if args.out else "the sweep folder")
        written = write_report([Path(d) for d in args.dir], Path(args.out) if args.out else None)
    except (ReportError, BadDestination) as exc:
        print(f"rowsim report: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a figure or report.md could not be written (each is whole or absent)
        print(f"rowsim report: FAILED: {exc}", file=sys.stderr)
        return 1
    for p in written.files:
        print(p)
    if written.unsafe:
        print(
            f"rowsim report: {written.unsafe} UNSAFE run(s) excluded from every figure and table (listed in report.md)",
            file=sys.stderr,
        )
    return 0


def cmd_metrics_api(args: argparse.Namespace) -> int:
    if not 0 < args.port < 65536:
        print(f"rowsim metrics-api: error: port must be 1–65535, got {args.port}", file=sys.stderr)
        return 2
    from shared.runtime.settings import check_endpoint, check_log_level

    try:
        check_db(Path(args.db), env_or_option("ROWSIM_DB", args.db, "--db"))
        if args.connect:
            name = env_or_option(
                "ROWSIM_ROUTER", args.connect, env_or_option("ROWSIM_ZENOH", args.connect, "--connect")
            )
            check_endpoint(name, args.connect)
        args.log_level = check_log_level("--log-level", args.log_level)
    except (BadDestination, ConfigError) as exc:
        print(f"rowsim metrics-api: error: {exc}", file=sys.stderr)
        return 2
    from services.metrics_api.__main__ import main as serve
    from services.metrics_api.access import api_token

    try:
        token = api_token(os.environ)  # ROWSIM_API_TOKEN: the API then needs it
    except ConfigError as exc:
        print(f"rowsim metrics-api: error: {exc}", file=sys.stderr)
        return 2
    serve(args.port, args.db, args.connect, args.host, args.log_level, token)
    return 0


def cmd_up(args: argparse.Namespace) -> int:
    from shared.runtime.settings import check_log_level, check_run_id, check_stack_strategy, settings_from_env

    try:
        env = settings_from_env()  # the ROWSIM_* defaults, each overridden by its option
        config = dataclasses.replace(
            env.run,
            **{
                k: v
                for k, v in (
                    ("strategy", args.strategy),
                    ("rate_veh_per_lane_h", args.rate),
                    ("duration_s", args.duration),
                    ("seed", args.seed),
                    ("agents", args.agents),
                    ("max_drain_s", args.max_drain),
                )
                if v is not None
            },
        ).validate()
        check_stack_strategy("--strategy", config)
        run_id = check_run_id(
            "--run-id", args.run_id or os.environ.get("ROWSIM_RUN_ID") or f"demo-{uuid.uuid4().hex[:8]}"
        )
        port = env.port if args.port is None else args.port
        for name, p in (("--port", port), ("--router-port", args.router_port)):
            if not 0 < p < 65536:
                raise ConfigError(f"{name}: a port is 1–65535, got {p}")
        db = args.db or env.db
        check_db(Path(db), "--db" if args.db else "ROWSIM_DB")
        level = args.log_level or env.log_level
        check_log_level("--log-level", level)
    except (ConfigError, TypeError, BadDestination) as exc:
        print(f"rowsim up: error: {exc}", file=sys.stderr)
        return 2
    from .stack import up

    return up(config, run_id, args.router_port, port, db, log_level=level)


def _add_run_options(p: argparse.ArgumentParser, agents: int) -> None:
    """The options of one run that a sweep shares across its cells."""
    p.add_argument("--duration", type=float, default=1200.0, help="demand window, s (default 1200)")
    p.add_argument("--agents", type=int, default=agents, help=f"vehicle-agent processes (default {agents})")
    p.add_argument(
        "--max-drain", type=float, default=1800.0, help="longest run-on after the window to let vehicles exit, s"
    )
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help="override a model parameter (repeatable)")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="rowsim", description="Right-of-way strategies at a non-signalized intersection.")
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="one run: clock and vehicle agents over Zenoh (or in-process)")
    run.add_argument("--strategy", default="rss", help=f"one of: {', '.join(REGISTRY.names)} (default rss)")
    run.add_argument("--rate", type=float, default=200.0, help="arrival rate λ, veh/(lane·h) (default 200)")
    run.add_argument("--seed", type=int, default=1, help="run seed (default 1)")
    _add_run_options(run, agents=2)
    run.add_argument(
        "--transport",
        choices=("zenoh", "inprocess"),
        default="zenoh",
        help="zenoh: separate processes over Zenoh on loopback (default); inprocess: same code, one process",
    )
    run.add_argument(
        "--router",
        choices=ROUTERS,
        default="clock",
        help="over Zenoh, where the router lives: clock (in the clock's process, one link per trip: the "
        "default) or process (a router process of its own, as compose runs it); the same results",
    )
    run.add_argument("--out", default="runs/latest", help="result folder (default runs/latest)")
    run.add_argument(
        "--trace", dest="trace", action="store_true", default=None, help="write trace.csv (default: runs under 600 s)"
    )
    run.add_argument("--no-trace", dest="trace", action="store_false")
    run.add_argument("--quiet", action="store_true", help="no progress line")
    run.add_argument(
        "--db",
        default=os.environ.get("ROWSIM_DB", "runs/rowsim.sqlite"),
        help="also store the run in this SQLite file, for the metrics API (env ROWSIM_DB)",
    )
    run.add_argument("--no-db", dest="db", action="store_const", const=None, help="do not store the run")
    run.set_defaults(func=cmd_run)
    sweep = sub.add_parser("sweep", help="every strategy × rate × seed of a grid, in-process in parallel; resumable")
    sweep.add_argument(
        "--strategies",
        default=",".join(REGISTRY.played_by("agents")),
        help=f"comma-separated, from: {', '.join(REGISTRY.names)} (default: every one rowsim's agents play, "
        f"{', '.join(REGISTRY.played_by('agents'))}; the sumo_* baselines need the sumo extra)",
    )
    sweep.add_argument(
        "--rates",
        default="100:800:100",
        help="λ in veh/(lane·h): FIRST:LAST:STEP (LAST included) or a comma-separated list (default 100:800:100)",
    )
    sweep.add_argument(
        "--seeds", default="5", help="N (seeds 1 … N), FIRST:LAST or a comma-separated list (default 5: seeds 1 … 5)"
    )
    sweep.add_argument(
        "--grid",
        action="append",
        metavar="NAME=V1,V2,…",
        help="one more axis of the grid, a V2X channel parameter (repeatable; e.g. --grid v2x_loss=0,0.1,0.2 "
        "--grid v2x_latency_ticks=0,1,2); run folders get a NAMEVALUE level per axis",
    )
    _add_run_options(sweep, agents=1)
    sweep.add_argument("--jobs", type=int, default=None, help="worker processes (default: one per core)")
    sweep.add_argument("--out", default="runs/sweep", help="sweep folder (default runs/sweep)")
    sweep.add_argument(
        "--trace", dest="trace", action="store_true", default=False, help="write every run's trace.csv (default off)"
    )
    sweep.set_defaults(func=cmd_sweep)
    report = sub.add_parser("report", help="figures (PNG) and report.md of a sweep folder (or of several together)")
    report.add_argument("dir", nargs="+", help="a folder written by rowsim sweep; several are reported together")
    report.add_argument(
        "--out", default=None, help="where to write the figures and report.md (default: the sweep folder)"
    )
    report.set_defaults(func=cmd_report)
    api = sub.add_parser("metrics-api", help="the metrics service: REST over the stored runs, watching the bus")
    api.add_argument("--port", type=int, default=8000)
    api.add_argument("--host", default="127.0.0.1")
    api.add_argument(
        "--db", default=os.environ.get("ROWSIM_DB", "runs/rowsim.sqlite"), help="SQLite file (env ROWSIM_DB)"
    )
    api.add_argument(
        "--connect",
        default=os.environ.get("ROWSIM_ROUTER") or os.environ.get("ROWSIM_ZENOH") or None,
        help="Zenoh router endpoint to watch, e.g. tcp/127.0.0.1:7447 (env ROWSIM_ROUTER, or ROWSIM_ZENOH); "
        "none: serve the store only",
    )
    api.add_argument("--log-level", default="WARNING")
    api.set_defaults(func=cmd_metrics_api)
    stack = sub.add_parser(
        "up",
        help="the compose stack as local processes: router, metrics API, a demo run; Ctrl-C stops it",
        description="Start a Zenoh router, the metrics service and a demo run (clock and vehicle agents) as local "
        "processes; print the metrics API's URL; serve until Ctrl-C. Options default to the ROWSIM_* "
        "variables of compose.yaml (README).",
    )
    stack.add_argument("--strategy", default=None, help="default $ROWSIM_STRATEGY or rss")
    stack.add_argument("--rate", type=float, default=None, help="veh/(lane·h) (default $ROWSIM_RATE or 400)")
    stack.add_argument(
        "--duration", type=float, default=None, help="demand window, s (default $ROWSIM_DURATION or 120)"
    )
    stack.add_argument("--seed", type=int, default=None, help="default $ROWSIM_SEED or 1")
    stack.add_argument("--agents", type=int, default=None, help="vehicle-agent processes (default $ROWSIM_AGENTS or 2)")
    stack.add_argument("--max-drain", type=float, default=None, help="s (default $ROWSIM_MAX_DRAIN or 300)")
    stack.add_argument("--run-id", default=None, help="the demo run's id (default $ROWSIM_RUN_ID or demo-<random>)")
    stack.add_argument("--port", type=int, default=None, help="metrics API port (default $ROWSIM_PORT or 8000)")
    stack.add_argument("--router-port", type=int, default=7447, help="Zenoh router port on 127.0.0.1 (default 7447)")
    stack.add_argument("--db", default=None, help="SQLite file (default $ROWSIM_DB or runs/rowsim.sqlite)")
    stack.add_argument("--log-level", default=None, help="default $ROWSIM_LOG_LEVEL or WARNING")
    stack.set_defaults(func=cmd_up)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    # SIGTERM and SIGHUP unwind a run or a sweep as SIGINT does, stopping every child process on
    # the way (``rowsim up`` and the metrics service handle their signals themselves)
    with stopped_by() if args.command in ("run", "sweep", "report") else contextlib.nullcontext():
        try:
            return args.func(args)
        except Stopped as why:  # a signal outside a run (while writing its files, say)
            print(f"rowsim {args.command}: stopped by {why}", file=sys.stderr)
            return why.exit_code


if __name__ == "__main__":
    sys.exit(main())
