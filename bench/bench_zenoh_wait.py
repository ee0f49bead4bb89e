"""How a process waits for a Zenoh sample: round trips between two processes, per way of waiting.

    python bench/bench_zenoh_wait.py                                  # 15 000 round trips, 3 rounds
    python bench/bench_zenoh_wait.py --round-trips 5000 --rounds 5 --json bench/zenoh_wait16m.json

This process opens a router-mode session on the loopback (as the clock hosting a run's router
does) and a child process connects as a client; each publishes on its key (300 bytes, BLOCK, one
priority, as the bus does) and waits for the other's, ``--round-trips`` times after a warm-up. The
ways of waiting, in alternation round after round:

- ``callback``: zenoh-python's default callback, run in a Python thread of its own (``indirect``),
  putting the sample into a ``queue.SimpleQueue`` the waiting thread takes it from — what every
  subscription of :class:`~shared.bus.zenoh_bus.ZenohBus` did before issue 16's fifteenth step;
- ``direct``: the same callback run in Zenoh's network thread (``Callback(indirect=False)``);
- ``fifo``: a ``FifoChannel`` the waiting thread blocks on (``recv``, the GIL released) — the bus's
  main subscription since the fifteenth step.

Reported per way: wall µs per round trip, and CPU µs per round trip of each side (user + system,
``resource.getrusage``), medians over the rounds.
"""

from __future__ import annotations

import argparse
import json
import queue
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import zenoh  # noqa: E402
from bench_rss import machine  # noqa: E402

from rowsim.launcher import free_port  # noqa: E402

WAYS = ("callback", "direct", "fifo")
PAYLOAD = b"x" * 300
WARMUP = 200


def _session(router: bool, endpoint: str) -> zenoh.Session:
    cfg = zenoh.Config()
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("mode", json.dumps("router" if router else "client"))
    cfg.insert_json5("listen/endpoints" if router else "connect/endpoints", json.dumps([endpoint]))
    if router:
        cfg.insert_json5("scouting/delay", "0")
    return zenoh.open(cfg)


def _receiver(session: zenoh.Session, key: str, way: str):
    """(subscriber, take, poll): ``take()`` waits for the next sample's payload as ``way`` does;
    ``poll()`` returns one if it is in, else None."""
    if way == "fifo":
        sub = session.declare_subscriber(key, zenoh.handlers.FifoChannel(1024))

        def poll() -> bytes | None:
            s = sub.try_recv()
            return None if s is None else s.payload.to_bytes()

        return sub, lambda: sub.recv().payload.to_bytes(), poll
    inbox: queue.SimpleQueue[bytes] = queue.SimpleQueue()

    def on_sample(s: zenoh.Sample) -> None:
        inbox.put(s.payload.to_bytes())

    def poll_inbox() -> bytes | None:
        return None if inbox.empty() else inbox.get_nowait()

    handler = on_sample if way == "callback" else zenoh.handlers.Callback(on_sample, indirect=False)
    return session.declare_subscriber(key, handler), inbox.get, poll_inbox


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def responder(way: str, endpoint: str) -> None:
    """The child: answer every ping until the empty one, then print its CPU per round trip."""
    with _session(False, endpoint) as s:
        pub = s.declare_publisher("bench/pong", congestion_control=zenoh.CongestionControl.BLOCK)
        sub, take, _ = _receiver(s, "bench/ping", way)
        n, t0 = 0, 0.0
        while (p := take()) != b"":
            n += 1
            if n == WARMUP + 1:
                t0 = _cpu_s()
            pub.put(p)
        print(json.dumps({"cpu_us": 1e6 * (_cpu_s() - t0) / max(1, n - WARMUP)}), flush=True)
        sub.undeclare()


def one_round(way: str, round_trips: int) -> dict:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with _session(True, endpoint) as s:
        pub = s.declare_publisher("bench/ping", congestion_control=zenoh.CongestionControl.BLOCK)
        sub, take, poll = _receiver(s, "bench/pong", way)
        child = subprocess.Popen(
            [sys.executable, __file__, "--responder", way, endpoint], stdout=subprocess.PIPE, text=True
        )
        while True:  # until the child is connected and subscribed: a ping then comes back
            pub.put(b"hello")
            time.sleep(0.05)
            if poll() is not None:
                break
        time.sleep(0.2)
        while poll() is not None:  # the other hellos' answers
            pass
        for _ in range(WARMUP):
            pub.put(PAYLOAD)
            take()
        t0, c0 = time.perf_counter(), _cpu_s()
        for _ in range(round_trips):
            pub.put(PAYLOAD)
            take()
        wall, cpu = time.perf_counter() - t0, _cpu_s() - c0
        pub.put(b"")
        out, _ = child.communicate(timeout=60)
        sub.undeclare()
    return {"wall_us": 1e6 * wall / round_trips, "cpu_us": 1e6 * cpu / round_trips, **_child(out)}


def _child(out: str) -> dict:
    return {"child_cpu_us": json.loads(out.strip().splitlines()[-1])["cpu_us"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--round-trips", type=int, default=15000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--ways", default=",".join(WAYS), help=f"comma-separated, of {', '.join(WAYS)}")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--responder", nargs=2, metavar=("WAY", "ENDPOINT"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.responder:
        responder(*args.responder)
        return
    ways = args.ways.split(",")
    if unknown := set(ways) - set(WAYS):
        ap.error(f"unknown ways {sorted(unknown)}; known: {', '.join(WAYS)}")
    rows: dict[str, list[dict]] = {w: [] for w in ways}
    for r in range(args.rounds):
        for w in ways:
            got = one_round(w, args.round_trips)
            rows[w].append(got)
            print(f"round {r + 1}: {w}: " + ", ".join(f"{k} {v:.1f}" for k, v in got.items()), file=sys.stderr)
    med = {w: {k: round(statistics.median(x[k] for x in xs), 1) for k in xs[0]} for w, xs in rows.items()}
    print(f"\nmachine: {machine()}; {args.round_trips} round trips, {args.rounds} rounds in alternation (medians)\n")
    print("| way | wall µs per round trip | CPU µs per round trip, this side | the other side |")
    print("|---|---|---|---|")
    for w, m in med.items():
        print(f"| {w} | {m['wall_us']:.0f} | {m['cpu_us']:.0f} | {m['child_cpu_us']:.0f} |")
    if args.json:
        record = {"machine": machine(), "command": "python bench/bench_zenoh_wait.py " + " ".join(sys.argv[1:])}
        args.json.write_text(json.dumps({**record, "rounds": rows, "medians": med}, indent=1) + "\n")


if __name__ == "__main__":
    main()
