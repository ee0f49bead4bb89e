"""Demand (SPEC §3): Poisson arrivals per inbound lane, movements drawn L : R : S = 3 : 3 : 4.

Random streams are children of the run seed keyed by a stable identity, so that the demand of a
lane never depends on any other lane, on process layout, or on message order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shared.model.geometry import INBOUND_LANES

# Stream keys: the first element of a SeedSequence spawn_key names what the stream is for.
STREAM_ARRIVALS = 1
STREAM_MOVEMENTS = 2
STREAM_VEHICLE = 3

MOVEMENT_WEIGHTS = {"L": 3, "R": 3, "S": 4}  # (paper IV.A)


def stream(seed: int, *key: int) -> np.random.Generator:
    """The random generator of the run ``seed`` for the identity ``key`` (e.g. lane, vehicle id)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(entropy=seed, spawn_key=key)))


@dataclass(frozen=True)
class Arrival:
    """A vehicle arriving at the point queue of its inbound lane."""

    vehicle_id: int
    lane_in: int
    movement: str
    arrival_s: float


def lane_arrivals(seed: int, lane: int, rate_veh_per_h: float, duration_s: float) -> list[tuple[float, str]]:
    """Arrival times (s) in [0, duration) and movements of one lane's Poisson stream."""
    times: list[float] = []
    if rate_veh_per_h > 0:
        rng = stream(seed, STREAM_ARRIVALS, lane)
        mean_gap = 3600.0 / rate_veh_per_h
        t = 0.0
        while True:
            t += float(rng.exponential(mean_gap))
            if t >= duration_s:
                break
            times.append(t)
    names = list(MOVEMENT_WEIGHTS)
    weights = np.array([MOVEMENT_WEIGHTS[m] for m in names], dtype=float)
    picks = stream(seed, STREAM_MOVEMENTS, lane).choice(len(names), size=len(times), p=weights / weights.sum())
    return [(t, names[int(i)]) for t, i in zip(times, picks)]


def generate(seed: int, rate_veh_per_lane_h: float, duration_s: float) -> list[Arrival]:
    """All arrivals of a run, numbered 0, 1, … in order of (arrival time, lane)."""
    rows = [
        (t, lane, mv) for lane in INBOUND_LANES for t, mv in lane_arrivals(seed, lane, rate_veh_per_lane_h, duration_s)
    ]
    rows.sort(key=lambda r: (r[0], r[1]))
    return [Arrival(i, lane, mv, t) for i, (t, lane, mv) in enumerate(rows)]
