"""Instructions a run executes, counted by valgrind's callgrind: a figure that does not move with
the load on the machine, for changes too small for CPU seconds to show on a shared one.

    python bench/bench_instructions.py                                   # rss and rwa, λ 800, 60 s
    python bench/bench_instructions.py --strategies rss --rate 800 --duration 60 --json out.json
    # this tree against another checkout (its own extensions built: setup.py build_ext --inplace):
    python bench/bench_instructions.py --against /tmp/before

Each case is two in-process runs under callgrind (about 50 times slower than natively): one of
``--duration`` seconds of demand (drained) and one of 1 s, whose count is the start-up (imports,
the geometry's sampled facts, a strategy's tables). What a tick costs is the difference over the
ticks between them. Counts are of this interpreter and build: compare trees on one machine.
The start-up tables (conflict table, path facts) come from the disk cache, warmed by an uncounted
1 s run first (``shared.model.table_cache``); run with ``ROWSIM_CACHE_DIR=off`` to count their
computation in every run.
Needs ``valgrind`` (Debian's package).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUN = "import sys; from rowsim.cli import main; sys.exit(main())"


def instructions(tree: Path, strategy: str, rate: float, duration_s: float, seed: int) -> tuple[int, int]:
    """(instructions, ticks) of one in-process run of ``tree``'s code under callgrind."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        cmd = [
            "valgrind",
            "--tool=callgrind",
            f"--callgrind-out-file={tmp}/callgrind.out",
            sys.executable,
            "-c",
            RUN,
            "run",
            "--transport",
            "inprocess",
            "--agents",
            "1",
            "--strategy",
            strategy,
            "--rate",
            str(rate),
            "--duration",
            str(duration_s),
            "--seed",
            str(seed),
            "--no-trace",
            "--quiet",
            "--no-db",
            "--out",
            str(out),
        ]
        env = {**os.environ, "PYTHONPATH": str(tree)}
        done = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, check=False)
        found = re.search(r"Collected : (\d+)", done.stderr)
        if done.returncode != 0 or found is None:
            raise SystemExit(f"{strategy} run under callgrind failed in {tree}:\n{done.stderr[-2000:]}")
        ticks = json.loads((out / "summary.json").read_text())["safe"]["ticks_checked"]
        return int(found.group(1)), int(ticks)


def warm(tree: Path, strategy: str, seed: int) -> None:
    """One uncounted 1 s run of ``tree``'s code, so that both counted runs find the start-up tables
    in the disk cache: a table computed in one and read in the other would move its instructions
    between the start-up and the ticks (a rebuilt tree has new cache keys)."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-c", RUN, "run", "--transport", "inprocess", "--agents", "1", "--strategy", strategy]
        cmd += ["--duration", "1", "--seed", str(seed), "--no-trace", "--quiet", "--no-db", "--out", f"{tmp}/run"]
        env = {**os.environ, "PYTHONPATH": str(tree)}
        subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, check=True)


def case(tree: Path, strategy: str, rate: float, duration_s: float, seed: int) -> dict:
    if os.environ.get("ROWSIM_CACHE_DIR") != "off":
        warm(tree, strategy, seed)
    total, ticks = instructions(tree, strategy, rate, duration_s, seed)
    start, start_ticks = instructions(tree, strategy, rate, 1.0, seed)
    return {
        "tree": str(tree),
        "strategy": strategy,
        "rate": rate,
        "duration_s": duration_s,
        "ticks": ticks,
        "instructions": total,
        "startup_instructions": start,
        "per_tick": round((total - start) / max(1, ticks - start_ticks)),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--strategies", default="rss,rwa")
    ap.add_argument("--rate", type=float, default=800.0)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--against", type=Path, help="another source tree, counted the same way")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    if shutil.which("valgrind") is None:
        raise SystemExit("valgrind is not installed (apt-get install valgrind)")
    trees = [ROOT] + ([a.against.resolve()] if a.against else [])
    rows = []
    for strategy in a.strategies.split(","):
        for tree in trees:
            row = case(tree, strategy, a.rate, a.duration, a.seed)
            rows.append(row)
            print(
                f"{strategy} λ {a.rate:g}, {a.duration:g} s, {tree}: {row['instructions'] / 1e9:.2f} G instructions "
                f"({row['ticks']} ticks), start-up {row['startup_instructions'] / 1e9:.2f} G, "
                f"{row['per_tick'] / 1e6:.2f} M per tick",
                flush=True,
            )
    if a.json:
        a.json.write_text(json.dumps({"command": " ".join(sys.argv), "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
