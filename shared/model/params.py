"""The model's parameters (SPEC §§1–5): geometry, kinematics, car following.

Every number the strategies share lives here, with its unit in its name. Values the paper gives
are marked (paper); values ``../shared/SPEC.md`` chose where the paper is silent are marked
[choice] and can be overridden like any other field. Each strategy's own knobs live in its folder
(``shared/strategies/<name>/params.py``); a run's configuration (``shared.config.RunConfig``)
holds both.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass


class ConfigError(ValueError):
    """A configuration value is out of range or of the wrong kind."""


_NOT_POSITIVE = ("lane_order",)


@dataclass(frozen=True)
class ModelParams:
    """Geometry, kinematics and the constants every strategy shares (SI units)."""

    # --- time (SPEC §4) ---
    dt_s: float = 0.1  # tick length (paper)

    # --- geometry (SPEC §1) ---
    lane_width_m: float = 3.0  # (paper)
    junction_half_m: float = 3.0  # the junction is |x|, |y| <= this
    control_zone_radius_m: float = 100.0  # (paper)
    spawn_distance_m: float = 200.0  # spawn point, along the road axis (paper)
    exit_distance_m: float = 100.0  # exit point on the outbound lane [choice]
    right_turn_radius_m: float = 1.5  # [choice]
    left_turn_radius_m: float = 4.5  # [choice]
    vehicle_length_m: float = 3.5  # (paper)
    vehicle_width_m: float = 1.8  # [choice]
    #: The final tie-break among inbound lanes, first wins: the east–west road (lanes 3 and 7)
    #: before 1 and 5 (paper II.B.2) [choice: the order within each road]. RSS and RWA use it.
    lane_order: tuple[int, ...] = (3, 7, 1, 5)

    # --- kinematics (SPEC §4) ---
    speed_limit_straight_mps: float = 10.0  # (paper)
    speed_limit_turn_mps: float = 5.0  # (paper) over the whole path [choice]
    accel_max_mps2: float = 2.0  # [choice: the paper gives none]
    brake_max_mps2: float = 6.0  # a_max,brake = b_max,brake (paper)
    brake_min_mps2: float = 2.0  # a_min,brake = b_min,brake, comfortable (paper)
    reaction_time_s: float = 1.0  # rho (paper)

    # --- car following (SPEC §5) ---
    standstill_gap_m: float = 1.0  # g0 [choice]

    #: A vehicle is "standing" at speeds up to this (m/s) [rowsim].
    stopped_speed_mps: float = 0.05
    #: Speeds below this are rounded down to a stop, so that a vehicle creeping onto a stop line
    #: settles instead of inching forward by micrometres for ever (m/s).
    creep_speed_mps: float = 1e-3

    def speed_limit_mps(self, movement: str) -> float:
        """Speed limit of a vehicle by its intention (SPEC §4)."""
        return self.speed_limit_straight_mps if movement == "S" else self.speed_limit_turn_mps

    def validate(self) -> ModelParams:
        positive = [
            f.name for f in dataclasses.fields(self) if f.name not in _NOT_POSITIVE and not (getattr(self, f.name) > 0)
        ]
        if positive:
            raise ConfigError(f"model parameters must be > 0: {', '.join(positive)}")
        if sorted(self.lane_order) != [1, 3, 5, 7]:
            raise ConfigError(f"lane_order must be a permutation of 1, 3, 5, 7, got {self.lane_order}")
        if self.brake_min_mps2 > self.brake_max_mps2:
            raise ConfigError("brake_min_mps2 must not exceed brake_max_mps2")
        if self.exit_distance_m <= self.junction_half_m or self.spawn_distance_m <= self.control_zone_radius_m:
            raise ConfigError("exit and spawn points must lie outside the junction and the control zone")
        if abs(self.lane_width_m / 2 - self.right_turn_radius_m) > 1e-9:
            raise ConfigError("right_turn_radius_m must equal half a lane width for the arcs to be tangent")
        if abs(self.junction_half_m + self.lane_width_m / 2 - self.left_turn_radius_m) > 1e-9:
            raise ConfigError("left_turn_radius_m must be junction_half_m + lane_width_m/2 for the arcs to be tangent")
        return self
