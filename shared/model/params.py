"""The model's parameters (SPEC §§1–5): geometry, kinematics, car following.

Every number the strategies share lives here, with its unit in its name. Values the paper gives
are marked (paper); values ``../shared/SPEC.md`` chose where the paper is silent are marked
[choice] and can be overridden like any other field. Each strategy's own knobs live in its folder
(``shared/strategies/<name>/params.py``); a run's configuration (``shared.config.RunConfig``)
holds both.

Compiled (setup.py's ``COMPILED``): :class:`ModelParams` is then a native class, and the hot paths
(kinematics, the driving rules, the strategies, the vehicle agent) read its fields as C doubles from
its struct, where a Python dataclass's field is a lookup by name (issue 16). A native float field
holds a float: it takes an int or a bool as one (``True`` as 1.0) without a word, so configurations
reach it through ``shared.config.split_flat``, which refuses a bool or a non-number there, naming
the parameter, and makes an int a float in either build.
"""

from __future__ import annotations

from dataclasses import dataclass

from shared.model.bounds import ConfigError, bounded, check_bounds

__all__ = ["ConfigError", "ModelParams"]


@dataclass(frozen=True)
class ModelParams:
    """Geometry, kinematics and the constants every strategy shares (SI units)."""

    # --- time (SPEC §4) ---
    dt_s: float = bounded(0.1, 0.01, 1.0)  # tick length (paper)

    # --- geometry (SPEC §1) ---
    lane_width_m: float = bounded(3.0, 2.0, 5.0)  # (paper)
    junction_half_m: float = bounded(3.0, 1.0, 20.0)  # the junction is |x|, |y| <= this
    control_zone_radius_m: float = bounded(100.0, 10.0, 1000.0)  # (paper)
    spawn_distance_m: float = bounded(200.0, 20.0, 2000.0)  # spawn point, along the road axis (paper)
    exit_distance_m: float = bounded(100.0, 5.0, 2000.0)  # exit point on the outbound lane [choice]
    right_turn_radius_m: float = bounded(1.5, 0.5, 25.0)  # [choice]
    left_turn_radius_m: float = bounded(4.5, 0.5, 25.0)  # [choice]
    vehicle_length_m: float = bounded(3.5, 1.0, 20.0)  # (paper)
    vehicle_width_m: float = bounded(1.8, 0.5, 3.0)  # [choice]
    #: The final tie-break among inbound lanes, first wins: the east–west road (lanes 3 and 7)
    #: before 1 and 5 (paper II.B.2) [choice: the order within each road]. RSS and RWA use it.
    lane_order: tuple[int, ...] = (3, 7, 1, 5)

    # --- kinematics (SPEC §4) ---
    speed_limit_straight_mps: float = bounded(10.0, 0.5, 50.0)  # (paper)
    speed_limit_turn_mps: float = bounded(5.0, 0.5, 50.0)  # (paper) over the whole path [choice]
    accel_max_mps2: float = bounded(2.0, 0.1, 10.0)  # [choice: the paper gives none]
    brake_max_mps2: float = bounded(6.0, 0.5, 15.0)  # a_max,brake = b_max,brake (paper)
    brake_min_mps2: float = bounded(2.0, 0.1, 15.0)  # a_min,brake = b_min,brake, comfortable (paper)
    reaction_time_s: float = bounded(1.0, 0.0, 5.0, low_open=True)  # rho (paper)

    # --- car following (SPEC §5) ---
    standstill_gap_m: float = bounded(1.0, 0.0, 10.0, low_open=True)  # g0 [choice]

    #: A vehicle is "standing" at speeds up to this (m/s) [rowsim].
    stopped_speed_mps: float = bounded(0.05, 0.0, 1.0, low_open=True)
    #: Speeds below this are rounded down to a stop, so that a vehicle creeping onto a stop line
    #: settles instead of inching forward by micrometres for ever (m/s).
    creep_speed_mps: float = bounded(1e-3, 0.0, 0.1, low_open=True)

    def speed_limit_mps(self, movement: str) -> float:
        """Speed limit of a vehicle by its intention (SPEC §4)."""
        return self.speed_limit_straight_mps if movement == "S" else self.speed_limit_turn_mps

    def validate(self) -> ModelParams:
        """Itself, checked: every field in its range (docs/parameters.md), then the geometry's
        consistency; :class:`ConfigError` naming the first bad parameter."""
        check_bounds(self)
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
