"""What the speed benchmarks compute from their samples (pure), and how they take one sample.

* :func:`spread` — median, min, max and count of repeated timings (s);
* :func:`ratio` — one median over another (None when the other is not positive);
* :func:`fit_line` — the least-squares line y = slope·x + intercept;
* :func:`per_vehicle_us` — the cost of one vehicle in one tick (µs) from ms per tick;
* :func:`vehicle_seconds` — the time vehicles spent on the road (s), summed: the work a run
  simulates, whatever simulates it;
* :func:`us_per_vehicle_step` — wall time over that work: µs per vehicle per step of ``dt`` s;
* :func:`growth` — per-vehicle cost of one row over another's: how far a cost grows faster
  than linearly with the vehicles (1: exactly linear, below 1: a fixed cost per tick spread
  over more vehicles);
* :func:`measure` — wall and CPU time (s) of one call, the CPU of its child processes included.
"""

from __future__ import annotations

import resource
import statistics
import time
from collections.abc import Callable, Sequence
from typing import TypeVar

T = TypeVar("T")


def spread(samples: Sequence[float]) -> dict:
    """``{"median", "min", "max", "n"}`` of repeated timings (their unit; rounded to 1 ms for s)."""
    if not samples:
        raise ValueError("no samples")
    return {
        "median": round(statistics.median(samples), 3),
        "min": round(min(samples), 3),
        "max": round(max(samples), 3),
        "n": len(samples),
    }


def ratio(numerator: float | None, denominator: float | None) -> float | None:
    """``numerator / denominator`` to 2 decimals; None if either is missing or the denominator ≤ 0."""
    if numerator is None or denominator is None or denominator <= 0:
        return None
    return round(numerator / denominator, 2)


def fit_line(xs: Sequence[float], ys: Sequence[float]) -> tuple[float, float]:
    """Least-squares ``(slope, intercept)`` of ys against xs; at least two distinct xs."""
    if len(xs) != len(ys):
        raise ValueError(f"{len(xs)} xs against {len(ys)} ys")
    if len(set(xs)) < 2:
        raise ValueError("a line needs at least two distinct x values")
    mx, my = statistics.fmean(xs), statistics.fmean(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    sxy = sum((x - mx) * (y - my) for x, y in zip(xs, ys))
    slope = sxy / sxx
    return slope, my - slope * mx


def per_vehicle_us(ms_per_tick: float, vehicles_per_tick: float) -> float | None:
    """µs per vehicle-tick: a tick's cost (ms) over the vehicles on the road in it (None if none)."""
    return ms_per_tick * 1000.0 / vehicles_per_tick if vehicles_per_tick > 0 else None


def vehicle_seconds(spans: Sequence[tuple[float | None, float | None]], end_s: float) -> float:
    """Σ (exit − insertion) over ``spans`` of (insertion s, exit s): a vehicle still on the road
    counts until ``end_s``, one never inserted (None) not at all. Two simulators that play the same
    demand simulate this much vehicle-time each; a strategy that holds vehicles longer simulates more."""
    total = 0.0
    for insert_s, exit_s in spans:
        if insert_s is not None:
            total += (end_s if exit_s is None else exit_s) - insert_s
    return total


def us_per_vehicle_step(wall_s: float | None, vehicle_s: float, dt_s: float = 0.1) -> float | None:
    """µs of wall time per vehicle per step of ``dt_s`` s: ``wall_s`` over ``vehicle_s / dt_s``
    vehicle-steps (None when there is no wall time or no vehicle-time)."""
    if wall_s is None or vehicle_s <= 0:
        return None
    return round(wall_s * 1e6 * dt_s / vehicle_s, 3)


def growth(top_us: float | None, middle_us: float | None) -> float | None:
    """The per-vehicle cost at the top of a range over the one in its middle (≤ ~1.2: linear)."""
    return ratio(top_us, middle_us)


def cpu_s() -> float:
    """User + system CPU (s) of this process and of its children that have been waited for."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def measure(call: Callable[[], T]) -> tuple[T, float, float]:
    """``(what call returned, wall s, CPU s)``; the CPU counts child processes once they have
    exited and been waited for (a Zenoh run's router, clock and agents; SUMO's binaries)."""
    c0, t0 = cpu_s(), time.perf_counter()
    value = call()
    return value, time.perf_counter() - t0, cpu_s() - c0
