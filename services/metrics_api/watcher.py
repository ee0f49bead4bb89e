"""Watches every run on the bus and keeps the store up to date.

The inbound side stays thin: each delivery is routed by run id to that run's
:class:`~shared.results.recording.Recorder` — the same code that produces ``summary.json`` for
``rowsim run`` — which counts what crossed the wire. A run becomes known from its ``RunInfo``;
until then (at most ``max_early`` messages) its traffic is held back, and then replayed. Each
recorder keeps its run's trace and V2X messages, so that the stored run can be replayed, and
feeds the page's live streams (:class:`~services.metrics_api.live.LiveHub`) as ticks complete.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import defaultdict

from shared.bus import Bus, Delivery, Liveliness, Sample
from shared.config import RunConfig
from shared.protocol import topics
from shared.protocol.messages import RunInfo, decode_or_log
from shared.results.recording import Recorder

from .ingest import detailed_metrics, save_result
from .live import LiveHub
from .store import Store

log = logging.getLogger("rowsim.metrics_api")


class Watcher:
    def __init__(self, bus: Bus, store: Store, save_every_s: float = 1.0, max_early: int = 10000):
        self.bus = bus
        self.store = store
        self.save_every_s = save_every_s
        self.max_early = max_early
        self.recorders: dict[str, Recorder] = {}
        self._early: dict[str, list[Sample]] = defaultdict(list)
        self._saved: dict[str, float] = {}
        self._counts: dict[str, int] = defaultdict(int)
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
            rec = self.recorders.get(run_id)
            if rec is None:
                if channel != topics.INFO:
                    early = self._early[run_id]
                    if len(early) < self.max_early:
                        early.append(d)
                    return
                rec = self._begin(run_id, d)
                if rec is None:
                    return
                for e in self._early.pop(run_id, []):
                    rec.handle(e)
            before = rec.last_tick
            rec.handle(d)
            if rec.last_tick != before:
                self.hub.publish(run_id, rec)
            self._maybe_save(run_id, rec)

    def _begin(self, run_id: str, d: Sample) -> Recorder | None:
        msg = decode_or_log(d.payload, d.topic, log)
        if not isinstance(msg, RunInfo):
            self._counts["malformed"] += 1
            return None
        try:
            config = RunConfig.from_dict(json.loads(msg.config_json))
        except (ValueError, TypeError) as exc:
            log.warning("run %s announced a configuration that is not valid: %s", run_id, exc)
            self._counts["malformed"] += 1
            return None
        rec = Recorder(config, run_id, keep_trace=True, keep_v2x=True)
        self.recorders[run_id] = rec
        log.info("watching run %s (%s, λ = %g)", run_id, config.strategy, config.rate_veh_per_lane_h)
        return rec

    def _maybe_save(self, run_id: str, rec: Recorder) -> None:
        now = time.monotonic()
        if rec.done:
            if rec.settled or now - self._saved.get(run_id, now) > 5.0:
                save_result(self.store, rec.result(), source="watched", transport="zenoh")
                del self.recorders[run_id]
                self._saved.pop(run_id, None)
                self.hub.finish(run_id)
            return
        if now - self._saved.get(run_id, 0.0) >= self.save_every_s:
            self._saved[run_id] = now
            save_result(self.store, rec.result(), source="watched", transport="zenoh")

    def serve(self) -> None:
        """Receive until :attr:`stopped` is set (run it in a thread beside the web server)."""
        while not self.stopped.is_set():
            d = self.bus.receive(timeout_s=0.2)
            if d is not None:
                try:
                    self.handle(d)
                except Exception:  # never let one run's trouble stop the service
                    log.exception("failed to handle a message on %s", d.topic)
                    self._counts["errors"] += 1

    # --- what the API asks --------------------------------------------------------------------
    def live_figures(self, run_id: str) -> dict | None:
        with self._lock:
            rec = self.recorders.get(run_id)
            if rec is None:
                return None
            return {"run_id": run_id, "status": "running", **detailed_metrics(rec.result())}

    def watching(self, run_id: str) -> bool:
        """The run is being played now, on the bus."""
        with self._lock:
            return run_id in self.recorders

    def counters(self) -> dict[str, int]:
        with self._lock:
            return dict(self._counts)
