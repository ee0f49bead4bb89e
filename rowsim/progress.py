"""Progress of a run on stderr: simulated time, vehicles on the road and done, rate."""

from __future__ import annotations

import sys
import time

from shared.recording import Recorder


class Progress:
    def __init__(self, rec: Recorder, enabled: bool = True, every_s: float = 2.0, stream=sys.stderr):
        self.rec = rec
        self.enabled = enabled
        self.every_s = every_s
        self.stream = stream
        self.t0 = time.monotonic()
        self._last = self.t0

    def update(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if not force and now - self._last < self.every_s:
            return
        self._last = now
        rec, cfg = self.rec, self.rec.config
        exited = sum(1 for r in rec.vehicles.values() if r.exit_s is not None)
        wall = now - self.t0
        speed = rec.t_s / wall if wall > 0 else 0.0
        if rec.t_s < cfg.duration_s:
            left = f"~{(cfg.duration_s - rec.t_s) / speed:4.0f} s left" if speed > 0 else ""
            phase = "demand"
        else:  # how long the drain takes is not known in advance
            left = f"draining, at most {cfg.duration_s + cfg.max_drain_s - rec.t_s:5.0f} simulated s more"
            phase = "drain"
        self.stream.write(
            f"\r  t = {rec.t_s:7.1f} s ({phase})  on road {rec.on_road:4d}  arrived {len(rec.vehicles):5d}"
            f"  exited {exited:5d}  {speed:6.0f}× real time  {left}   "
        )
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.update(force=True)
            self.stream.write("\n")
