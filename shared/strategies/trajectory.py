"""The trajectory a reservation is made for: from the stop line, accelerate to the limit, cruise.

A vehicle that reserves (T, v) crosses its stop line at time T (s) with speed v (m/s), then
accelerates at ``a`` (m/s², the model's a_max) until it reaches its movement's speed limit, and
cruises at the limit — what rowsim's vehicles do when nothing holds them (SPEC §4), and AIM4's
"accelerating" proposal. ``d`` is the distance of the front bumper past the stop line (m). The
profile is exact (no time stepping); all methods are pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Profile:
    arrival_s: float  # T: the front bumper crosses the stop line (s)
    arrival_speed_mps: float  # v at the line (m/s), 0 <= v <= v_lim
    v_lim_mps: float  # the movement's speed limit (m/s)
    accel_mps2: float  # acceleration until the limit (m/s²), > 0

    @property
    def t_reach_s(self) -> float:
        """Time after T at which the speed limit is reached (s)."""
        return max(0.0, (self.v_lim_mps - self.arrival_speed_mps) / self.accel_mps2)

    @property
    def d_reach_m(self) -> float:
        """Distance past the line at which the speed limit is reached (m)."""
        v, lim = self.arrival_speed_mps, self.v_lim_mps
        return max(0.0, (lim * lim - v * v) / (2.0 * self.accel_mps2))

    def time_at(self, d_m: float) -> float:
        """Absolute time at which the front is ``d_m`` past the line (s); T for d <= 0.

        Before the line the reservation does not say where the vehicle is (car following governs
        it), so every distance short of the line maps to T: see ``tiles.py``.
        """
        if d_m <= 0.0:
            return self.arrival_s
        v, a = self.arrival_speed_mps, self.accel_mps2
        if d_m <= self.d_reach_m:
            return self.arrival_s + (math.sqrt(v * v + 2.0 * a * d_m) - v) / a
        return self.arrival_s + self.t_reach_s + (d_m - self.d_reach_m) / self.v_lim_mps

    def distance_at(self, t_s: float) -> float:
        """Front distance past the line at absolute time ``t_s`` >= T (m); 0 before T."""
        tau = t_s - self.arrival_s
        if tau <= 0.0:
            return 0.0
        v, a, tr = self.arrival_speed_mps, self.accel_mps2, self.t_reach_s
        if tau <= tr:
            return v * tau + 0.5 * a * tau * tau
        return self.d_reach_m + self.v_lim_mps * (tau - tr)

    def speed_at(self, t_s: float) -> float:
        """Speed at absolute time ``t_s`` (m/s); the arrival speed before T."""
        tau = max(0.0, t_s - self.arrival_s)
        return min(self.v_lim_mps, self.arrival_speed_mps + self.accel_mps2 * tau)

    def accel_profile(self, until_s: float) -> tuple[tuple[float, float], ...]:
        """(acceleration m/s², duration s) pieces from T to ``until_s``: what the vehicle must drive."""
        span = max(0.0, until_s - self.arrival_s)
        acc = min(span, self.t_reach_s)
        pieces = []
        if acc > 0.0:
            pieces.append((self.accel_mps2, acc))
        if span - acc > 0.0:
            pieces.append((0.0, span - acc))
        return tuple(pieces)
