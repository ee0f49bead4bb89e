"""Where a run over Zenoh spends its CPU: each process's user and system seconds, per tick.

    python bench/bench_process_cpu.py                                    # rwa, λ 800, 1200 s, 4 agent processes
    python bench/bench_process_cpu.py --strategy rss --rate 400 --duration 300 --agents 2 --json out.json

The run is ``run_distributed(clock_router=True)``, what ``rowsim run --transport zenoh`` does: the
clock (hosting the router) and the agent processes are children of this one, which records. A
thread reads every child's ``/proc/<pid>/stat`` every ``--every`` seconds and keeps the last
figures it saw; a child that has exited but is not yet waited for still shows its final ones, so
little if anything is missed. This process's own CPU (the recorder, and the launcher) comes from
``os.times()``. Beside them, the same configuration in-process: what the whole run costs in one
process. Linux only (``/proc``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_rss import machine  # noqa: E402

from rowsim.inprocess import run_inprocess  # noqa: E402
from rowsim.launcher import run_distributed  # noqa: E402
from shared.config import RunConfig  # noqa: E402


def cpu_of_stat(stat: str, clock_ticks_per_s: int) -> tuple[int, float, float]:
    """(parent pid, user s, system s) of one ``/proc/<pid>/stat`` line. The command name, in
    brackets, may hold spaces or brackets itself: the fields are read after its last ``)``."""
    fields = stat.rsplit(")", 1)[1].split()
    # after the name: state ppid pgrp session tty tpgid flags minflt cminflt majflt cmajflt utime stime
    return int(fields[1]), int(fields[11]) / clock_ticks_per_s, int(fields[12]) / clock_ticks_per_s


def role_of(cmdline: str) -> str:
    """What a child process is, from its command line."""
    words = cmdline.split()
    if "services.vehicle_agent" in words and "--host-id" in words[:-1]:
        return words[words.index("--host-id") + 1]
    for module, role in (("services.clock", "clock"), ("services.router", "router")):
        if module in words:
            return role
    return "other"


class ChildCpu:
    """The last CPU figures seen of each child of this process, by pid: (role, user s, system s)."""

    def __init__(self, every_s: float):
        self.every_s = every_s
        self.seen: dict[int, tuple[str, float, float]] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)
        self._ticks = os.sysconf("SC_CLK_TCK")

    def __enter__(self) -> ChildCpu:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()

    def _watch(self) -> None:
        me = os.getpid()
        while not self._stop.is_set():
            for name in os.listdir("/proc"):
                if not name.isdigit():
                    continue
                try:
                    ppid, user, system = cpu_of_stat(Path(f"/proc/{name}/stat").read_text(), self._ticks)
                    if ppid == me:
                        pid = int(name)
                        role = self.seen[pid][0] if pid in self.seen else "other"
                        if role == "other":  # (an exited child, not yet waited for, has no command line)
                            role = role_of(Path(f"/proc/{name}/cmdline").read_bytes().replace(b"\0", b" ").decode())
                        self.seen[pid] = (role, user, system)
                except (OSError, ValueError, IndexError):
                    continue  # gone meanwhile
            self._stop.wait(self.every_s)


def _row(process: str, user_s: float, sys_s: float, ticks: int) -> dict:
    """One process's line of the table: its CPU (s) and that CPU per tick (ms)."""
    return {
        "process": process,
        "user_s": round(user_s, 2),
        "sys_s": round(sys_s, 2),
        "ms_per_tick": round((user_s + sys_s) * 1e3 / ticks, 3),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--strategy", default="rwa")
    ap.add_argument("--rate", type=float, default=800.0)
    ap.add_argument("--duration", type=float, default=1200.0)
    ap.add_argument("--max-drain", type=float, default=600.0)
    ap.add_argument("--agents", type=int, default=4)
    ap.add_argument("--every", type=float, default=0.2, help="seconds between two readings of /proc")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    if not Path("/proc/self/stat").exists():
        ap.error("needs Linux's /proc")
    cfg = RunConfig(
        strategy=a.strategy,
        rate_veh_per_lane_h=a.rate,
        duration_s=a.duration,
        agents=a.agents,
        max_drain_s=a.max_drain,
    )
    t0, c0 = time.perf_counter(), os.times()
    with ChildCpu(a.every) as children:
        result = run_distributed(cfg, clock_router=True)
    wall, c1 = time.perf_counter() - t0, os.times()
    ticks = result.last_tick
    rows = [_row(role, u, s, ticks) for role, u, s in sorted(children.seen.values())]
    rows.append(_row("launcher (recorder)", c1.user - c0.user, c1.system - c0.system, ticks))
    t = time.process_time()
    alone = run_inprocess(replace(cfg, agents=1))
    inprocess_s = time.process_time() - t
    print(f"machine: {machine()}")
    print(f"{a.strategy} λ = {a.rate:g}, {a.duration:g} s over Zenoh ×{a.agents}: {ticks} ticks, wall {wall:.2f} s\n")
    print("| process | user s | system s | ms per tick |")
    print("|---|---|---|---|")
    for r in rows:
        print(f"| {r['process']} | {r['user_s']:.2f} | {r['sys_s']:.2f} | {r['ms_per_tick']:.3f} |")
    per_tick = inprocess_s * 1e3 / alone.last_tick
    print(f"\nthe same run in-process: {inprocess_s:.2f} s of CPU, {per_tick:.3f} ms per tick")
    if a.json:
        out = {
            "machine": machine(),
            "command": " ".join(["python", "bench/bench_process_cpu.py", *(sys.argv[1:] if argv is None else argv)]),
            "ticks": ticks,
            "wall_s": round(wall, 3),
            "processes": rows,
            "inprocess_cpu_s": round(inprocess_s, 3),
            "inprocess_ms_per_tick": round(per_tick, 3),
        }
        a.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
