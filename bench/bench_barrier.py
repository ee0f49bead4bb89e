"""The lockstep barrier: ms per tick of empty runs over Zenoh, variants measured in alternation.

    python bench/bench_barrier.py                          # agents 1,2,4; the router's ACL on and off; 3 rounds
    python bench/bench_barrier.py --agents 1,4 --rounds 5 --variants acl --json bench/barrier.json
    # this tree against another checkout (e.g. the commit before a change), in alternation:
    python bench/bench_barrier.py --agents 1,2,4 --rounds 3 --variants acl,against --against /tmp/before
    # the clock hosting the router (what `rowsim run` does), in both trees:
    python bench/bench_barrier.py --rounds 5 --variants clock,against --against /tmp/before --against-variant clock

Method (docs/benchmarks.md, "The lockstep barrier"): for each variant, a fresh router, then empty
runs (λ = 0, no drain) of 30 s and 150 s of simulated time; the slope of wall time over the 1200
ticks between them is the cost of one tick (the clock's ``Tick`` out, every agent process's part
back — its frame and checkpoint in one sample — relayed in the next ``Tick``, the recorder
following), with start-up removed. Beside it, the
median interval between consecutive ticks the recorder saw complete in the longer run: the same
cost, robust to a burst of load elsewhere on the machine (which the slope of two wall times is
not). The machine is shared, so the variants are run in alternation, round after round, and the
median of each is reported with the load average seen before and after. Variants:

- ``acl``: the router as every run has it (authenticated, default-deny access control);
- ``noacl``: the same users and passwords, the access control off (what the ACL costs);
- ``unix``: ``acl`` with the router listening on a Unix socket in a private directory instead of
  TCP on the loopback (one machine's links without the TCP stack);
- ``clock``: the clock hosts the router (``run_distributed(clock_router=True)``, what ``rowsim
  run --transport zenoh`` does): a fresh one in each run, the same users and access control;
- ``against``: ``acl`` (or the variant ``--against-variant`` names, e.g. ``clock``) as the source
  tree given by ``--against`` has it (its own ``bench/bench_barrier.py``, one case per subprocess
  with ``PYTHONPATH`` on that tree).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_rss import machine  # noqa: E402

from rowsim.launcher import free_port, run_distributed, shared_access, start_router, stop_processes  # noqa: E402
from shared.config import RunConfig  # noqa: E402

VARIANTS = ("acl", "noacl", "unix", "clock", "against")
SHORT_S, LONG_S = 30.0, 150.0


def empty_run_s(agents: int, duration_s: float, endpoint: str | None, access) -> tuple[float, list[float]]:
    """Wall time of one empty run on the router at ``endpoint`` (None: the clock hosts one), s,
    and the recorder's intervals between consecutive completed ticks, s."""
    cfg = RunConfig(rate_veh_per_lane_h=0.0, duration_s=duration_s, agents=agents, max_drain_s=0)
    seen: list[float] = []
    t0 = time.perf_counter()

    def watch(*_) -> None:
        seen.append(time.perf_counter())

    if endpoint is None:
        rec = run_distributed(cfg, clock_router=True, watch=watch)
    else:
        rec = run_distributed(cfg, router_endpoint=endpoint, access=access, watch=watch)
    wall = time.perf_counter() - t0
    assert rec.end is not None and rec.end.last_tick == cfg.n_demand_ticks, "the run did not end as expected"
    return wall, [b - a for a, b in zip(seen, seen[1:])]


def barrier_ms(agents: int, variant: str) -> tuple[float, float]:
    """ms per tick of ``variant`` with ``agents`` processes: the slope between the two empty runs,
    and the median interval between ticks the recorder saw complete (in the longer run)."""
    ticks = (LONG_S - SHORT_S) / RunConfig().model.dt_s
    if variant == "clock":
        (short, _), (long, gaps) = (empty_run_s(agents, d, None, None) for d in (SHORT_S, LONG_S))
        return 1000 * (long - short) / ticks, 1000 * statistics.median(gaps)
    access = shared_access()
    if variant == "noacl":
        access = replace(access, enforce=False)
    with tempfile.TemporaryDirectory(prefix="rowsim-bench-") as private:  # 0700
        endpoint = f"unixsock-stream/{private}/router.sock" if variant == "unix" else f"tcp/127.0.0.1:{free_port()}"
        router = start_router(endpoint, access=access)
        try:
            (short, _), (long, gaps) = (empty_run_s(agents, d, endpoint, access) for d in (SHORT_S, LONG_S))
        finally:
            stop_processes([router])
    return 1000 * (long - short) / ticks, 1000 * statistics.median(gaps)


def against_ms(tree: Path, agents: int, variant: str = "acl") -> tuple[float, float]:
    """The ``variant`` case as the source tree ``tree`` plays it: its own bench script, one round."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "one.json"
        cmd = [sys.executable, str(tree / "bench" / "bench_barrier.py"), "--agents", str(agents), "--rounds", "1"]
        env = dict(os.environ, PYTHONPATH=str(tree))
        done = subprocess.run([*cmd, "--variants", variant, "--json", str(out)], cwd=tree, env=env, capture_output=True)
        if done.returncode != 0:
            sys.exit(f"the bench of {tree} failed (exit {done.returncode}):\n{done.stderr.decode()[-2000:]}")
        got = json.loads(out.read_text())
    return got["slope_ms_per_tick"][f"{variant}/{agents}"][0], got["median_tick_ms"][f"{variant}/{agents}"][0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--agents", default="1,2,4", help="comma-separated agent-process counts")
    ap.add_argument("--variants", default=",".join(VARIANTS), help=f"comma-separated, of {', '.join(VARIANTS)}")
    ap.add_argument("--rounds", type=int, default=3, help="rounds of alternation (each runs every case once)")
    ap.add_argument("--json", type=Path, help="also write the figures here")
    ap.add_argument("--against", type=Path, help="the source tree the `against` variant runs")
    ap.add_argument(
        "--against-variant", default="acl", help="what the `against` tree plays: acl (default), noacl, unix or clock"
    )
    args = ap.parse_args()
    counts = [int(x) for x in args.agents.split(",")]
    variants = args.variants.split(",")
    if unknown := set(variants) - set(VARIANTS):
        ap.error(f"unknown variants {sorted(unknown)}; known: {', '.join(VARIANTS)}")
    if args.rounds < 1:
        ap.error("--rounds must be at least 1")
    if ("against" in variants) != (args.against is not None):
        ap.error("the `against` variant and --against go together")
    if args.against_variant not in set(VARIANTS) - {"against"}:
        ap.error(f"--against-variant must be one of {', '.join(v for v in VARIANTS if v != 'against')}")
    if args.against is not None and not (args.against / "bench" / "bench_barrier.py").is_file():
        ap.error(f"{args.against} has no bench/bench_barrier.py")
    load_before = os.getloadavg()
    slope: dict[str, list[float]] = {f"{v}/{n}": [] for v in variants for n in counts}
    gap: dict[str, list[float]] = {k: [] for k in slope}
    for r in range(args.rounds):
        for n in counts:
            for v in variants:
                if v == "against":
                    s, g = against_ms(args.against.resolve(), n, args.against_variant)
                else:
                    s, g = barrier_ms(n, v)
                slope[f"{v}/{n}"].append(s)
                gap[f"{v}/{n}"].append(g)
                print(f"round {r + 1}: {v}, {n} agents: slope {s:.3f}, median tick {g:.3f} ms", file=sys.stderr)
    load_after = os.getloadavg()
    print(f"\nmachine: {machine()}")
    print(f"load average (1, 5, 15 min): before {fmt(load_before)}, after {fmt(load_after)}")
    print(f"{args.rounds} rounds in alternation; ms per tick, median over rounds (each round's in brackets)\n")
    print("| agent processes | " + " | ".join(f"{v}: slope | {v}: median tick" for v in variants) + " |")
    print("|---|" + "---|---|" * len(variants))
    for n in counts:
        cells = [cell(d[f"{v}/{n}"]) for v in variants for d in (slope, gap)]
        print(f"| {n} | " + " | ".join(cells) + " |")
    if args.json:
        out = {
            "machine": machine(),
            "command": " ".join(["python", "bench/bench_barrier.py", *sys.argv[1:]]),
            "against": str(args.against) if args.against is not None else None,
            "against_variant": args.against_variant if args.against is not None else None,
            "load_average_before": load_before,
            "load_average_after": load_after,
            "slope_ms_per_tick": {k: [round(x, 3) for x in v] for k, v in slope.items()},
            "median_tick_ms": {k: [round(x, 3) for x in v] for k, v in gap.items()},
        }
        args.json.write_text(json.dumps(out, indent=2) + "\n")


def fmt(load: tuple[float, float, float]) -> str:
    return ", ".join(f"{x:.1f}" for x in load)


def cell(xs: list[float]) -> str:
    return f"{statistics.median(xs):.2f} ({', '.join(f'{x:.2f}' for x in xs)})"


if __name__ == "__main__":
    main()
