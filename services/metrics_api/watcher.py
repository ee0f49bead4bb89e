"""Watches every run on the bus and keeps the store up to date.

The inbound side stays thin: each delivery is routed by run id to that run's
:class:`~shared.results.recording.Recorder` — the same code that produces ``summary.json`` for
``rowsim run`` — which counts what crossed the wire. Each recorder keeps its run's trace and V2X
messages, so that the stored run can be replayed, and feeds the page's live streams
(:class:`~services.metrics_api.live.LiveHub`) as ticks complete.

What the bus can make this service hold is bounded (:class:`WatcherLimits`), whoever publishes:

* a run exists only once announced — by a ``RunInfo``; the traffic of a run id before its
  announcement waits in an :class:`~services.metrics_api.early.EarlyBuffer`, bounded in messages
  and bytes across every run id together, oldest dropped first, drops counted;
* a run is (run id, origin): the origin is the token its clock drew and sent in its ``RunInfo``
  (``bus-<token>``). An announcement of a run id that is already live or stored from another origin
  is a run of its own, stored beside the first, which it never overwrites nor keeps from being
  stored; the run id's traffic reaches every live origin of it (the messages after ``RunInfo`` do
  not name their origin: the bus's access control is what keeps others from publishing them);
* at most ``max_origins_per_run`` origins of one run id and ``max_live_runs`` runs in all are
  followed at once; beyond, an announcement is refused (counted) unless a run silent for
  ``idle_evict_s`` makes room (its last save stays in the store, as running).
"""

from __future__ import annotations

import json
import logging
import re
import threading
import time
from collections import defaultdict
from dataclasses import asdict, dataclass

from shared.bus import Bus, Delivery, Liveliness, Sample
from shared.config import RunConfig
from shared.protocol import topics
from shared.protocol.messages import RunInfo, decode_or_log
from shared.results.recording import Recorder

from .early import MAX_EARLY_BYTES, MAX_EARLY_MESSAGES, EarlyBuffer
from .ingest import detailed_metrics, save_result
from .live import LiveHub
from .store import Store

log = logging.getLogger("rowsim.metrics_api")

#: a RunInfo's origin token: what the clock draws (hex), or "" from a clock older than origins
ORIGIN_TOKEN = re.compile(r"[A-Za-z0-9_-]{0,32}")


@dataclass(frozen=True)
class WatcherLimits:
    """The most the watcher holds, whatever arrives on the bus."""

    max_early_messages: int = MAX_EARLY_MESSAGES  # held before their run's announcement, all run ids
    max_early_bytes: int = MAX_EARLY_BYTES  # the same, in bytes of payload and key
    max_origins_per_run: int = 4  # live origins of one run id
    max_live_runs: int = 64  # live runs (recorders) in all
    idle_evict_s: float = 60.0  # a live run silent this long (wall clock) may make room for another


def origin_of(info: RunInfo) -> str:
    """The stored origin of a run announced on the bus (``bus`` for a clock that sent no token)."""
    return f"bus-{info.origin}" if info.origin else "bus"


class Watcher:
    def __init__(self, bus: Bus, store: Store, save_every_s: float = 1.0, limits: WatcherLimits | None = None):
        self.bus = bus
        self.store = store
        self.save_every_s = save_every_s
        self.limits = limits or WatcherLimits()
        self.early = EarlyBuffer(self.limits.max_early_messages, self.limits.max_early_bytes)
        #: run id → origin → its recorder, the first announced first
        self.live: dict[str, dict[str, Recorder]] = {}
        self._saved: dict[tuple[str, str], float] = {}
        self._heard: dict[tuple[str, str], float] = {}  # last delivery to a live run, monotonic s
        self._counts: dict[str, int] = defaultdict(int)
        self._refused: dict[str, int] = defaultdict(int)  # announcements not followed, by reason
        self._lock = threading.Lock()
        self.connected = False
        self.stopped = threading.Event()
        self.hub = LiveHub()

    def start(self) -> None:
        self.bus.subscribe(topics.ROOT)  # every run
        self.connected = True

    # --- the bus side ---------------------------------------------------------------------------
    def handle(self, d: Delivery) -> None:
        key = topics.parse(d.topic)
        if isinstance(d, Liveliness) or key is None:
            return
        run_id, channel = key.run_id, key.channel
        with self._lock:
            self._counts[channel] += 1
            if channel == topics.INFO:
                self._announce(run_id, d)
                return
            live = self.live.get(run_id)
            if not live:
                self.early.add(run_id, d)
                return
            for origin, rec in list(live.items()):  # the run id's traffic names no origin
                self._feed(run_id, origin, rec, d)

    def _announce(self, run_id: str, d: Sample) -> None:
        msg = decode_or_log(d.payload, d.topic, log)
        if not isinstance(msg, RunInfo) or not ORIGIN_TOKEN.fullmatch(msg.origin):
            self._counts["malformed"] += 1
            return
        origin = origin_of(msg)
        rec = self.live.get(run_id, {}).get(origin)
        if rec is None:
            reason = self._refusal(run_id, origin)
            if reason is not None:
                self._refused[reason] += 1
                log.warning("run %s of origin %s not followed: %s", run_id, origin, reason)
                return
            rec = self._begin(run_id, msg)
            if rec is None:
                return
            first = not self.live.get(run_id)
            self.live.setdefault(run_id, {})[origin] = rec
            for e in self.early.take(run_id) if first else ():
                self._feed(run_id, origin, rec, e)
        self._feed(run_id, origin, rec, d)

    def _refusal(self, run_id: str, origin: str) -> str | None:
        """Why a new announcement is not followed, or None."""
        if self.store.finished(run_id, origin):
            return "already_stored"
        if len(self.live.get(run_id, {})) >= self.limits.max_origins_per_run:
            return "origins_per_run"
        if sum(map(len, self.live.values())) >= self.limits.max_live_runs and not self._evict_idle():
            return "live_runs"
        return None

    def _evict_idle(self) -> bool:
        """Stop following the run silent the longest, if silent for ``idle_evict_s``; True if one was."""
        if not self._heard:
            return False
        key, heard = min(self._heard.items(), key=lambda kv: kv[1])
        if time.monotonic() - heard < self.limits.idle_evict_s:
            return False
        log.warning("run %s of origin %s silent for %.0f s: no longer followed", *key, time.monotonic() - heard)
        self._refused["evicted_idle"] += 1
        self._drop(*key)
        return True

    def _begin(self, run_id: str, msg: RunInfo) -> Recorder | None:
        try:
            config = RunConfig.from_dict(json.loads(msg.config_json))
        except (ValueError, TypeError) as exc:
            log.warning("run %s announced a configuration that is not valid: %s", run_id, exc)
            self._counts["malformed"] += 1
            return None
        log.info("watching run %s (%s, λ = %g)", run_id, config.strategy, config.rate_veh_per_lane_h)
        return Recorder(config, run_id, keep_trace=True, keep_v2x=True)

    def _feed(self, run_id: str, origin: str, rec: Recorder, d: Sample) -> None:
        """One delivery to one live run; its trouble never reaches the other origins of the run id."""
        self._heard[(run_id, origin)] = time.monotonic()
        try:
            before = rec.last_tick
            rec.handle(d)
            if rec.last_tick != before and next(iter(self.live.get(run_id, {})), None) == origin:
                self.hub.publish(run_id, rec)  # the live view follows the first origin announced
            self._maybe_save(run_id, origin, rec)
        except Exception:
            log.exception("failed to handle a message on %s for the run of origin %s", d.topic, origin)
            self._counts["errors"] += 1

    def _maybe_save(self, run_id: str, origin: str, rec: Recorder) -> None:
        key = (run_id, origin)
        now = time.monotonic()
        if rec.done:
            if rec.settled or now - self._saved.get(key, now) > 5.0:
                save_result(self.store, rec.result(), source="watched", transport="zenoh", origin=origin)
                self._drop(run_id, origin)
            return
        if now - self._saved.get(key, 0.0) >= self.save_every_s:
            self._saved[key] = now
            save_result(self.store, rec.result(), source="watched", transport="zenoh", origin=origin)

    def _drop(self, run_id: str, origin: str) -> None:
        """Stop following a run (finished, or evicted); its live view ends if it was the one shown."""
        live = self.live.get(run_id, {})
        shown = bool(live) and next(iter(live)) == origin
        live.pop(origin, None)
        if not live:
            self.live.pop(run_id, None)
        self._saved.pop((run_id, origin), None)
        self._heard.pop((run_id, origin), None)
        if shown:
            self.hub.finish(run_id)

    def serve(self) -> None:
        """Receive until :attr:`stopped` is set (run it in a thread beside the web server)."""
        while not self.stopped.is_set():
            try:
                d = self.bus.receive(timeout_s=0.2)
            except ConnectionError as exc:  # RouterLost: a restarted router is not the same bus
                log.error("no longer watching the bus (readiness now fails; restart the service): %s", exc)
                self.connected = False
                return
            if d is not None:
                try:
                    self.handle(d)
                except Exception:  # never let one run's trouble stop the service
                    log.exception("failed to handle a message on %s", d.topic)
                    self._counts["errors"] += 1

    # --- what the API asks --------------------------------------------------------------------
    def live_figures(self, run_id: str, origin: str | None = None) -> dict | None:
        """The figures of the live run (``run_id``, ``origin``; by default the first origin announced)."""
        with self._lock:
            live = self.live.get(run_id, {})
            rec = live.get(origin) if origin is not None else next(iter(live.values()), None)
            if rec is None:
                return None
            return {"run_id": run_id, "status": "running", **detailed_metrics(rec.result())}

    def watching(self, run_id: str) -> bool:
        """The run is being played now, on the bus."""
        with self._lock:
            return bool(self.live.get(run_id))

    def counters(self) -> dict[str, int]:
        with self._lock:
            return dict(self._counts)

    def guards(self) -> dict[str, int]:
        """What the limits hold back: the early buffer (held, dropped), live runs, refused announcements."""
        with self._lock:
            early = {f"early_{k}": v for k, v in asdict(self.early.stats()).items()}
            refused = {f"refused_{k}": v for k, v in sorted(self._refused.items())}
            return early | {"live_runs": sum(map(len, self.live.values()))} | refused
