"""One ``rowsim run`` in two source trees, alternated: wall and CPU time of each, medians.

    python bench/bench_trees.py --against /tmp/before --strategy rwa --rate 800 --duration 300 \\
        --transport zenoh --agents 4 --rounds 3 --json bench/trees16c_zenoh.json

On a shared machine the speed of the same run moves by ±20 % within minutes, so a change is
measured against the tree before it (``git worktree add /tmp/before <commit>``, then
``python setup.py build_ext --inplace`` there for its compiled modules) in alternation: round
after round, this tree's run and the other's, the order turning each round (ABBA: a drift of the
machine's speed favours neither), the same configuration and seed. Each run is a
fresh process (``python -c 'from rowsim.cli import main; …' run …``, with ``PYTHONPATH`` and the
working directory on its tree, which the processes of a Zenoh run inherit); its CPU is its own
and its children's — every agent process, the clock and the router (``resource`` counts the
children a process waited for). Both trees' results are checked equal (``vehicles.csv``), so
what is compared is one run played two ways. Derived tables come from each tree's own cache
(``ROWSIM_CACHE_DIR``, warm after the first round, as for a user after the first run).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_rss import machine  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RUN = "import sys; from rowsim.cli import main; sys.exit(main())"


def one_run(tree: Path, args: argparse.Namespace, out: Path) -> dict:
    """Wall and CPU seconds (this run's processes, children included) of one run in ``tree``."""
    cmd = [sys.executable, "-c", RUN, "run", "--strategy", args.strategy, "--rate", str(args.rate)]
    cmd += ["--duration", str(args.duration), "--max-drain", str(args.max_drain), "--seed", str(args.seed)]
    cmd += ["--transport", args.transport, "--agents", str(args.agents), "--no-trace", "--quiet", "--no-db"]
    cmd += ["--out", str(out)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(
        cmd, cwd=tree, env={**_env(), "PYTHONPATH": str(tree)}, capture_output=True, text=True, check=False
    )
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"the run in {tree} failed:\n{done.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall": wall, "cpu": cpu, "vehicles": (out / "vehicles.csv").read_text()}


def _env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--against", type=Path, required=True, help="the other source tree (its extensions built)")
    ap.add_argument("--strategy", default="rwa")
    ap.add_argument("--rate", type=float, default=800.0)
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--max-drain", type=float, default=0.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--transport", choices=("inprocess", "zenoh"), default="inprocess")
    ap.add_argument("--agents", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    trees = {"this": ROOT, "against": args.against.resolve()}
    runs: dict[str, list[dict]] = {name: [] for name in trees}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(1, args.rounds + 1):
            # the order turns round by round (this, against; against, this; …): on a machine whose
            # speed drifts one way over the rounds, a fixed order would favour one tree every round
            # (seen: this tree 19 % slower, all three rounds first during a speed-up; 1.01 in ABBA)
            for name in ("this", "against") if r % 2 else ("against", "this"):
                tree = trees[name]
                got = one_run(tree, args, Path(tmp) / f"{name}{r}")
                runs[name].append(got)
                print(f"round {r}: {name} wall {got['wall']:.2f} s, CPU {got['cpu']:.2f} s", flush=True)
    if len({run["vehicles"] for rs in runs.values() for run in rs}) != 1:
        raise SystemExit("the two trees' runs differ (vehicles.csv): not one run played two ways")
    summary = {
        name: {
            "wall_s": [round(x["wall"], 3) for x in rs],
            "cpu_s": [round(x["cpu"], 3) for x in rs],
            "median_wall_s": round(statistics.median(x["wall"] for x in rs), 3),
            "median_cpu_s": round(statistics.median(x["cpu"] for x in rs), 3),
        }
        for name, rs in runs.items()
    }
    this, other = summary["this"], summary["against"]
    print(f"\nmachine: {machine()}")
    run = f"{args.strategy} λ = {args.rate:g}, {args.duration:g} s, {args.transport} ×{args.agents}"
    print(f"{run}, {args.rounds} rounds")
    print(f"against ({trees['against']}): wall {other['median_wall_s']:.2f} s, CPU {other['median_cpu_s']:.2f} s")
    print(f"this    ({trees['this']}): wall {this['median_wall_s']:.2f} s, CPU {this['median_cpu_s']:.2f} s")
    print(
        f"this / against: wall {this['median_wall_s'] / other['median_wall_s']:.3f}, "
        f"CPU {this['median_cpu_s'] / other['median_cpu_s']:.3f}"
    )
    if args.json:
        record = {
            "machine": machine(),
            "command": "python bench/bench_trees.py " + " ".join(sys.argv[1:] if argv is None else argv),
            "config": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items() if k != "json"},
            **summary,
        }
        args.json.write_text(json.dumps(record, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
