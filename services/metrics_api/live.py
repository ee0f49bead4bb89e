"""Live frames of the runs the watcher follows, fanned out to the page's streams.

The watcher's thread calls :meth:`LiveHub.publish` after every delivery; only when a run has
subscribers does it build anything: one frame per tick the recorder completed (every vehicle's
pose, speed, delay so far), the V2X messages counted since, and every simulated second the
charts' figures. Each frame is encoded once and appended to every subscriber's bounded queue
(a ``deque`` with ``maxlen``): a slow or stalled client loses its oldest frames, counted in
``dropped``, and never holds up the watcher, which never waits on a client.
"""

from __future__ import annotations

import json
import threading
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from shared.model.geometry import World
from shared.results.recording import Recorder


@dataclass
class Subscriber:
    maxlen: int
    queue: deque = field(init=False)
    dropped: int = 0
    ended: bool = False

    def __post_init__(self) -> None:
        self.queue = deque(maxlen=self.maxlen)

    def put(self, item: str) -> None:
        if len(self.queue) >= self.maxlen:
            self.dropped += 1  # the deque drops the oldest itself
        self.queue.append(item)

    def take(self) -> list[str]:
        """Everything queued, oldest first (the watcher may append meanwhile: deque is thread-safe)."""
        out = []
        while True:
            try:
                out.append(self.queue.popleft())
            except IndexError:
                return out


@dataclass
class _Cursor:
    trace: int = 0  # rows of the recorder's trace already published
    tick: int = -1  # the last tick published; -1: none yet (or nobody watched)
    v2x: int = 0
    stats_tick: int = -1_000_000
    worlds: World | None = None


def stats_point(rec: Recorder) -> dict:
    """The charts' figures of a live run now (as ``Replay.series`` gives them for a stored one)."""
    t = rec.t_s
    cfg = rec.config
    in_window = min(t, cfg.duration_s)
    rows = list(rec.vehicles.values())
    exited = [r for r in rows if r.exit_s is not None]
    delays = [r.delay_s for r in exited if r.delay_s is not None]
    msgs = rec.v2x_observed
    nbytes = sum(c.bytes for c in rec.v2x.values())
    n = max(len(rows), 1)
    return {
        "t_s": round(t, 3),
        "throughput": sum(1 for r in exited if r.exit_s is not None and r.exit_s <= in_window),
        "ideal": sum(1 for r in rows if r.arrival_s + r.free_flow_s <= in_window),
        "avg_delay_s": round(sum(delays) / len(delays), 3) if delays else None,
        "v2x_per_vehicle": round(msgs / n, 3),
        "v2x_bytes_per_vehicle": round(nbytes / n, 1),
        "on_road": rec.on_road,
    }


class LiveHub:
    def __init__(self, max_queue: int = 256, max_clients_per_run: int = 16):
        self.max_queue = max_queue
        self.max_clients_per_run = max_clients_per_run
        self._subs: dict[str, list[Subscriber]] = {}
        self._cursors: dict[str, _Cursor] = {}
        self._lock = threading.Lock()
        self.frames_built = 0

    def subscribe(self, run_id: str) -> Subscriber | None:
        """A new client's queue, or None when the run has as many clients as it may."""
        with self._lock:
            subs = self._subs.setdefault(run_id, [])
            if len(subs) >= self.max_clients_per_run:
                return None
            sub = Subscriber(self.max_queue)
            subs.append(sub)
            return sub

    def unsubscribe(self, run_id: str, sub: Subscriber) -> None:
        with self._lock:
            subs = self._subs.get(run_id, [])
            if sub in subs:
                subs.remove(sub)
            if not subs:
                self._subs.pop(run_id, None)

    def clients(self, run_id: str) -> int:
        with self._lock:
            return len(self._subs.get(run_id, ()))

    def _send(self, run_id: str, item: str) -> None:
        with self._lock:
            subs = list(self._subs.get(run_id, ()))
        for sub in subs:
            sub.put(item)

    def publish(self, run_id: str, rec: Recorder) -> None:
        """After a delivery to ``rec``: frames of the ticks it completed, if anyone watches."""
        cur = self._cursors.setdefault(run_id, _Cursor())
        if not self._subs.get(run_id):  # nobody watches: skip ahead, build nothing
            cur.trace, cur.v2x, cur.tick = len(rec.trace), len(rec.v2x_log), -1
            return
        trace = rec.trace
        if cur.worlds is None:
            cur.worlds = World(rec.config.model)
        world = cur.worlds
        half_len = rec.config.model.vehicle_length_m / 2
        dt = rec.config.model.dt_s
        rows = trace[cur.trace :]
        cur.trace = len(trace)
        v2x = [[m.tick, m.kind, m.sender, list(m.receivers), m.bytes] for m in rec.v2x_log[cur.v2x :]]
        cur.v2x = len(rec.v2x_log)
        first = rec.last_tick if cur.tick < 0 else cur.tick + 1  # a client that joins sees ticks from now
        frames: dict[int, dict[str, Any]] = {
            k: {"tick": k, "t_s": round(k * dt, 6), "vehicles": [], "v2x": []} for k in range(first, rec.last_tick + 1)
        }
        cur.tick = rec.last_tick
        for r in rows:
            frame = frames.get(round(r.t_s / dt))
            if frame is None:
                continue
            path = world.path(r.lane_in, r.movement)
            x, y, h = path.pose_at(r.s_m - half_len)
            veh = rec.vehicles.get(r.vehicle_id)
            delay = r.t_s - veh.arrival_s - r.s_m / path.speed_limit_mps if veh is not None else 0.0
            frame["vehicles"].append(
                [
                    r.vehicle_id,
                    round(x, 3),
                    round(y, 3),
                    round(h, 4),
                    round(r.speed_mps, 2),
                    r.lane_in,
                    r.movement,
                    round(delay, 2),
                    round(r.s_m, 3),
                ]
            )
        if not frames:
            return
        frames[rec.last_tick]["v2x"] = v2x
        for f in frames.values():
            self._send(run_id, f"event: frame\ndata: {json.dumps(f, separators=(',', ':'))}\n\n")
        self.frames_built += len(frames)
        if rec.last_tick - cur.stats_tick >= round(1.0 / dt):
            cur.stats_tick = rec.last_tick
            self._send(run_id, f"event: stats\ndata: {json.dumps(stats_point(rec))}\n\n")

    def finish(self, run_id: str) -> None:
        """The run is over and stored: every client gets ``end``."""
        with self._lock:
            subs = list(self._subs.get(run_id, ()))
        self._cursors.pop(run_id, None)
        for sub in subs:
            sub.ended = True
