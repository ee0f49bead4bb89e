"""Progress of a run on stderr: simulated time, vehicles on the road and done, rate."""

from __future__ import annotations

import sys
import time

from shared.results.recording import Recorder
from shared.results.result import RunProgress


class Progress:
    """The progress line of one run, from its recorder's :meth:`~Recorder.progress`."""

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
        p: RunProgress = self.rec.progress()
        cfg = self.rec.config
        wall = now - self.t0
        speed = p.t_s / wall if wall > 0 else 0.0
        if p.t_s < cfg.duration_s:
            left = f"~{(cfg.duration_s - p.t_s) / speed:4.0f} s left" if speed > 0 else ""
            phase = "demand"
        else:  # how long the drain takes is not known in advance
            left = f"draining, at most {cfg.duration_s + cfg.max_drain_s - p.t_s:5.0f} simulated s more"
            phase = "drain"
        self.stream.write(
            f"\r  t = {p.t_s:7.1f} s ({phase})  on road {p.on_road:4d}  arrived {p.arrived:5d}"
            f"  exited {p.exited:5d}  {speed:6.0f}× real time  {left}   "
        )
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.update(force=True)
            self.stream.write("\n")


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


class SweepProgress:
    """One line per finished cell of a sweep: its figures, the time elapsed and an estimate of the
    time left (cells still to run × the wall time per cell so far, which already counts the
    workers running side by side; the busiest cells run first, so the estimate errs long)."""

    def __init__(self, total: int, skipped: int, workers: int, stream=sys.stderr):
        self.total = total
        self.skipped = skipped
        self.ran = 0
        self.stream = stream
        self.t0 = time.monotonic()
        todo = total - skipped
        self._line(
            f"sweep: {total} runs, {skipped} already done, {todo} to run"
            + (f" on {workers} worker process{'es' if workers != 1 else ''}" if todo else "")
        )

    def _line(self, text: str) -> None:
        self.stream.write(text + "\n")
        self.stream.flush()

    def note(self, text: str) -> None:
        self._line(f"  {text}")

    def _where(self) -> tuple[str, str]:
        """Count one more finished cell; its place in the sweep, and the times."""
        self.ran += 1
        elapsed = time.monotonic() - self.t0
        left = self.total - self.skipped - self.ran
        eta = f"~{_clock(elapsed / self.ran * left)} left" if left else "done"
        return f"[{self.skipped + self.ran:{len(str(self.total))}d}/{self.total}]", f"elapsed {_clock(elapsed)}, {eta}"

    def finished(self, label: str, summary: dict) -> None:
        where, when = self._where()
        delay, ratio = summary["avg_delay_exited_s"], summary["throughput_ratio"]
        self._line(
            f"  {where} {label}: {summary['wall_s']:.1f} s; delay {'—' if delay is None else f'{delay:.1f}'} s, "
            f"throughput {'—' if ratio is None else f'{ratio:.0%}'} of ideal, "
            f"{summary['v2x_messages_per_vehicle']:.1f} V2X msgs/veh, "
            f"{'safe' if summary['safe']['safe'] else 'UNSAFE'}   {when}"
        )

    def failed(self, label: str, error: str) -> None:
        where, when = self._where()
        self._line(f"  {where} {label}: FAILED: {error}   {when}")
