"""CPU seconds of in-process runs (issue 16): CPU, not wall time, so that a machine shared with
other work still gives comparable figures.

    python bench/bench_inprocess_cpu.py [--duration 300] [--repeat 2] [--strategies rwa,rss] [--rates 400,800]

Each run: ``RunConfig(strategy, rate_veh_per_lane_h=rate, duration_s=duration, seed=1,
max_drain_s=0, agents=1)`` through ``rowsim.inprocess.run_inprocess``, timed with
``time.process_time()`` (setup of the nodes included), in a fresh process per run so that no
per-process cache (the paths' tables, the conflict table) carries over. Prints one line per run
and the median per (strategy, rate).

Measured 2026-12-15 on the 2-core Intel Xeon VM shared with other helpers, 300 s of demand, each
pair alternating the `auto` branch (10db254) and branch `speed`, two runs each (CPU s):

    rwa 400: 5.90, 5.79 -> 3.15, 3.20     rwa 800: 10.42, 9.46 -> 6.57, 6.95
    rss 400: 4.42, 4.50 -> 2.51, 2.66     rss 800:  7.12, 7.20 -> 5.29, 5.33
    1200 s of demand, one run each: rwa 400 14.86 -> 10.62; rss 400 19.62 -> 16.75
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

ONE_RUN = """
import sys, time
from rowsim.inprocess import run_inprocess
from shared.config import RunConfig
s, rate, dur = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
t = time.process_time()
run_inprocess(RunConfig(strategy=s, rate_veh_per_lane_h=rate, duration_s=dur, seed=1, max_drain_s=0, agents=1))
print(time.process_time() - t)
"""


def cpu_seconds(strategy: str, rate: float, duration: float) -> float:
    """CPU seconds of one in-process run, in a fresh interpreter."""
    out = subprocess.run(
        [sys.executable, "-c", ONE_RUN, strategy, str(rate), str(duration)],
        cwd=ROOT,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        check=True,
    )
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=300.0, help="demand window (s)")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--strategies", default="rwa,rss")
    ap.add_argument("--rates", default="400,800", help="veh/h per lane")
    a = ap.parse_args()
    for s in a.strategies.split(","):
        for rate in (float(r) for r in a.rates.split(",")):
            runs = [cpu_seconds(s, rate, a.duration) for _ in range(a.repeat)]
            print(f"{s} {rate:g}: " + ", ".join(f"{x:.2f}" for x in runs) + f"  median {statistics.median(runs):.2f}")


if __name__ == "__main__":
    main()
