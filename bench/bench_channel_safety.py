"""Every strategy under a lossy, late V2X channel (issue 14): the independent checker's verdict,
delay and throughput against loss, burst length and latency.

    python bench/bench_channel_safety.py [--duration 120] [--rates 400,800] [--jobs 2] [--out bench/channel_safety.json]
    python bench/bench_channel_safety.py --table bench/channel_safety.json   # the markdown table again

The grid (one seed, in-process, each run checked at every tick by shared/results/safety.py):
for rwa, mcts and aim — loss 0, 1, 5, 10, 20, 30 % with Gilbert–Elliott bursts of mean length
1 and 5 ticks at no latency; latency 1, 2, 3 ticks at no loss; latency 0 with 0–3 ticks of jitter
(messages overtake each other) at 10 % loss; and the worst corner, 30 % loss in bursts of 5 with
3 ticks of latency. RSS sends no V2X: ideal and that worst corner. MCTS and AIM are told the
channel's worst delay (``mcts_channel_delay_ticks`` / ``aim_channel_delay_ticks`` = latency +
jitter), which is also their default now (-1: follow the channel); RWA takes its default, which
follows the channel too (its reply time-out waits 2 × latency + jitter longer). The RWA runs of
``bench/channel_safety.json`` were made with that default, the others reused from the run before
(``--reuse bench/channel_safety.json --reuse-strategies rss,mcts,aim``: their code is
unchanged). A folder per run is not written; the figures go to ``--out`` (JSON, one object per
run) and a table to stdout.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from multiprocessing import Pool
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rowsim.inprocess import run_inprocess  # noqa: E402
from shared.config import RunConfig, default_strategy_params  # noqa: E402
from shared.model.channel import ChannelParams  # noqa: E402
from shared.results.outputs import build_summary  # noqa: E402

LOSSES = (0.01, 0.05, 0.1, 0.2, 0.3)
BURSTS = (1.0, 5.0)


def grid(rates: list[float]) -> list[tuple]:
    """(strategy, rate, loss, burst ticks, latency ticks, jitter ticks) of every run."""
    points = [(0.0, 0.0, 0, 0)]
    points += [(loss, b, 0, 0) for loss in LOSSES for b in BURSTS]
    points += [(0.0, 0.0, lat, 0) for lat in (1, 2, 3)]
    points += [(0.1, 0.0, 0, 3), (0.3, 1.0, 0, 3), (0.3, 5.0, 3, 0)]
    runs = [(s, r, *pt) for r in rates for s in ("rwa", "mcts", "aim") for pt in points]
    runs += [("rss", r, *pt) for r in rates for pt in (points[0], points[-1])]
    return runs


def one(args: tuple) -> dict:
    strategy, rate, loss, burst, latency, jitter, duration = args
    sp = default_strategy_params()
    if strategy in ("mcts", "aim"):
        sp[strategy] = dataclasses.replace(sp[strategy], channel_delay_ticks=latency + jitter)
    channel = ChannelParams(v2x_loss=loss, v2x_burst_ticks=burst, v2x_latency_ticks=latency, v2x_jitter_ticks=jitter)
    cfg = RunConfig(
        strategy=strategy,
        rate_veh_per_lane_h=rate,
        seed=1,
        duration_s=duration,
        max_drain_s=120,
        agents=1,
        channel=channel,
        strategy_params=sp,
    )
    t0 = time.process_time()
    rec = run_inprocess(cfg)
    s = build_summary(rec, wall_s=0.0, transport="inprocess")
    safe = s["safe"]
    return {
        "strategy": strategy,
        "rate": rate,
        "loss": loss,
        "burst_ticks": burst,
        "latency_ticks": latency,
        "jitter_ticks": jitter,
        "duration_s": duration,
        "safe": bool(safe["safe"]),
        "collisions": int(safe["violations"].get("collision", 0)),
        "violations": safe["violations"],
        "throughput": s["throughput"],
        "ideal_throughput": s["ideal_throughput"],
        "avg_delay_exited_s": s["avg_delay_exited_s"],
        "v2x_messages_per_vehicle": s["v2x_messages_per_vehicle"],
        "v2x_retransmissions": s.get("v2x_retransmissions"),
        "cpu_s": round(time.process_time() - t0, 1),
    }


def table(rows: list[dict]) -> str:
    out = [
        "| strategy | λ | loss | burst (ticks) | latency + jitter (ticks) | collisions | throughput / ideal "
        "| delay (s) | V2X msgs/veh |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    key = lambda r: (r["strategy"], r["rate"], r["latency_ticks"] + r["jitter_ticks"], r["loss"], r["burst_ticks"])
    for r in sorted(rows, key=key):
        lat = f"{r['latency_ticks']} + {r['jitter_ticks']}"
        delay = r["avg_delay_exited_s"]
        out.append(
            f"| {r['strategy']} | {r['rate']:g} | {r['loss']:.0%} | {r['burst_ticks']:g} | {lat} | "
            f"{r['collisions']}{'' if r['safe'] else ' (UNSAFE)'} | {r['throughput']} / {r['ideal_throughput']} | "
            f"{delay:.2f} | {r['v2x_messages_per_vehicle']:.1f} |"
        )
    return "\n".join(out) + "\n"


def _key(row: dict) -> tuple:
    names = ("strategy", "rate", "loss", "burst_ticks", "latency_ticks", "jitter_ticks", "duration_s")
    return tuple(row[n] for n in names)


def _key_of(run: tuple) -> tuple:
    return tuple(run)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=120.0)
    ap.add_argument("--rates", default="400,800")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="bench/channel_safety.json")
    ap.add_argument("--table", help="print the table of an earlier --out file and stop")
    ap.add_argument("--reuse", help="an earlier --out file: its runs of --reuse-strategies are not run again")
    ap.add_argument("--reuse-strategies", default="", help="comma-separated strategies whose earlier runs stand")
    a = ap.parse_args()
    if a.table:
        print(table(json.loads(Path(a.table).read_text())["runs"]), end="")
        return
    runs = [(*g, a.duration) for g in grid([float(x) for x in a.rates.split(",")])]
    rows = []
    if a.reuse:
        keep = set(a.reuse_strategies.split(","))
        old = {_key(r): r for r in json.loads(Path(a.reuse).read_text())["runs"] if r["strategy"] in keep}
        rows = [old[_key_of(r)] for r in runs if _key_of(r) in old]
        runs = [r for r in runs if _key_of(r) not in old]
    t0 = time.time()
    with Pool(a.jobs) as pool:
        for row in pool.imap_unordered(one, runs):
            rows.append(row)
            print(f"[{len(rows)} {time.time() - t0:.0f} s] {json.dumps(row)}", file=sys.stderr, flush=True)
            Path(a.out).write_text(json.dumps({"command": " ".join(sys.argv), "runs": rows}, indent=1) + "\n")
    print(table(rows), end="")


if __name__ == "__main__":
    main()
