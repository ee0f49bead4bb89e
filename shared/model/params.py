"""Model parameters and run configuration.

Every number of the model lives here, with its unit in its name. Values the paper gives are
marked (paper); values ``../shared/SPEC.md`` chose where the paper is silent are marked [choice]
and can be overridden like any other field.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any


class ConfigError(ValueError):
    """A configuration value is out of range or of the wrong kind."""


_NOT_POSITIVE = ("rss_lane_order", "rss_stop_before_entry", "rwa_accept_probability", "mcts_exact_up_to",
                 "mcts_rollout_greedy_prob", "mcts_track_entry_times")
_INTEGERS = ("mcts_subzone_grid", "mcts_iterations", "mcts_max_per_lane", "mcts_exact_up_to")


@dataclass(frozen=True)
class ModelParams:
    """Geometry, kinematics and strategy constants of SPEC §§1–6 (SI units)."""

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

    # --- kinematics (SPEC §4) ---
    speed_limit_straight_mps: float = 10.0  # (paper)
    speed_limit_turn_mps: float = 5.0  # (paper) over the whole path [choice]
    accel_max_mps2: float = 2.0  # [choice: the paper gives none]
    brake_max_mps2: float = 6.0  # a_max,brake = b_max,brake (paper)
    brake_min_mps2: float = 2.0  # a_min,brake = b_min,brake, comfortable (paper)
    reaction_time_s: float = 1.0  # rho (paper)

    # --- car following (SPEC §5) ---
    standstill_gap_m: float = 1.0  # g0 [choice]

    # --- RSS (SPEC §6.1) ---
    #: A vehicle is "standing" at speeds up to this (m/s), and "stopped at the stop line" when it
    #: stands with its front within ``rss_stopped_window_m`` of the line [choice].
    stopped_speed_mps: float = 0.05
    rss_stopped_window_m: float = 0.5
    #: Final tie-break among lane heads, first wins [choice: the east–west road first, as in RWA].
    rss_lane_order: tuple[int, ...] = (3, 7, 1, 5)
    #: If true, even the priority vehicle must come to a stop at its line before it enters (an
    #: all-way-stop reading of "right of way is given, not taken") [rowsim: off, see docs/results.md].
    rss_stop_before_entry: bool = False
    # --- RWA (SPEC §6.2) ---
    rwa_accept_probability: float = 0.5  # owner grants a right-of-way request (paper IV.A)
    rwa_max_streams: int = 2  # streams (vehicles of one inbound lane) in the junction at once [SPEC choice]
    #: Every head standing at its line this long with the junction empty is a deadlock (s) [rowsim].
    rwa_deadlock_wait_s: float = 1.0
    #: A yielding vehicle may wait this far short of its own conflict zone (m) [rowsim].
    rwa_zone_margin_m: float = 0.5

    # --- cooperative driving by MCTS (SPEC §6.3) ---
    mcts_subzone_grid: int = 2  # the junction as a grid of this many cells a side [SPEC choice: 2 x 2]
    mcts_subzone_interval_s: float = 2.0  # Delta: two vehicles enter one cell at least this far apart (paper: "e.g. 2 s")
    #: A vehicle planned to enter this long after it could is planned to start from rest at its line (s) [rowsim].
    mcts_wait_tolerance_s: float = 1.0
    mcts_replan_period_s: float = 1.0  # a planning round every this long [SPEC choice: period]
    mcts_iterations: int = 200  # search budget per plan, in iterations (never wall time) [rowsim, bench/bench_mcts.py]
    mcts_uct_c: float = 1.0  # exploration constant of UCT selection [rowsim]
    #: A rollout takes the candidate that reaches its cells earliest with this probability, else a
    #: seeded random candidate [rowsim reading of SPEC §6.3].
    mcts_rollout_greedy_prob: float = 0.8
    mcts_max_per_lane: int = 10  # planning horizon: the nearest this many uncommitted vehicles per lane [rowsim]
    #: Plans with at most this many vehicles to order are solved exactly (dynamic programming)
    #: instead of searched; 0 keeps the paper's pure tree search [rowsim].
    mcts_exact_up_to: int = 0
    mcts_zone_margin_m: float = 0.5  # a vehicle yielding by the plan may wait this far short of its zone (m) [rowsim]
    #: Vehicles slow down so as not to reach the stop line before their planned entry time (SPEC
    #: §6.3). [rowsim: off — the plan's times, from the subzone model with Delta, are later than the
    #: conflict zones need; holding vehicles to them cost 30-40 % more delay (docs/model.md). With
    #: it off the plan fixes the order and each vehicle goes as early as that order allows.]
    mcts_track_entry_times: bool = False

    #: Speeds below this are rounded down to a stop, so that a vehicle creeping onto a stop line
    #: settles instead of inching forward by micrometres for ever (m/s).
    creep_speed_mps: float = 1e-3

    def speed_limit_mps(self, movement: str) -> float:
        """Speed limit of a vehicle by its intention (SPEC §4)."""
        return self.speed_limit_straight_mps if movement == "S" else self.speed_limit_turn_mps

    def validate(self) -> "ModelParams":
        positive = [
            f.name
            for f in dataclasses.fields(self)
            if f.name not in _NOT_POSITIVE
            and not (getattr(self, f.name) > 0)
        ]
        if positive:
            raise ConfigError(f"model parameters must be > 0: {', '.join(positive)}")
        for name in _INTEGERS:
            if not isinstance(getattr(self, name), int) or isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} must be an integer, got {getattr(self, name)!r}")
        if self.mcts_exact_up_to < 0:
            raise ConfigError(f"mcts_exact_up_to must be >= 0, got {self.mcts_exact_up_to}")
        if not 0.0 <= self.mcts_rollout_greedy_prob <= 1.0:
            raise ConfigError(f"mcts_rollout_greedy_prob must be in [0, 1], got {self.mcts_rollout_greedy_prob}")
        if round(self.mcts_replan_period_s / self.dt_s) < 2:
            raise ConfigError("mcts_replan_period_s must be at least two ticks: a round takes two ticks to deliver")
        if not 0.0 <= self.rwa_accept_probability <= 1.0:
            raise ConfigError(f"rwa_accept_probability must be in [0, 1], got {self.rwa_accept_probability}")
        if sorted(self.rss_lane_order) != [1, 3, 5, 7]:
            raise ConfigError(f"rss_lane_order must be a permutation of 1, 3, 5, 7, got {self.rss_lane_order}")
        if self.brake_min_mps2 > self.brake_max_mps2:
            raise ConfigError("brake_min_mps2 must not exceed brake_max_mps2")
        if self.exit_distance_m <= self.junction_half_m or self.spawn_distance_m <= self.control_zone_radius_m:
            raise ConfigError("exit and spawn points must lie outside the junction and the control zone")
        if abs(self.lane_width_m / 2 - self.right_turn_radius_m) > 1e-9:
            raise ConfigError("right_turn_radius_m must equal half a lane width for the arcs to be tangent")
        if abs(self.junction_half_m + self.lane_width_m / 2 - self.left_turn_radius_m) > 1e-9:
            raise ConfigError("left_turn_radius_m must be junction_half_m + lane_width_m/2 for the arcs to be tangent")
        return self


STRATEGIES = ("rss", "rwa", "mcts")


@dataclass(frozen=True)
class RunConfig:
    """One run: a strategy, a demand, a seed, and how the run is laid out on processes."""

    strategy: str = "rss"
    rate_veh_per_lane_h: float = 200.0  # lambda, Poisson arrivals per inbound lane
    duration_s: float = 1200.0  # demand window (paper: 20 minutes)
    seed: int = 1
    agents: int = 2  # vehicle-agent processes
    #: After the demand window, keep running until every vehicle has exited, but at most this
    #: long (s). A run cut short reports ``avg_delay_all_s`` as a lower bound.
    max_drain_s: float = 1800.0
    model: ModelParams = field(default_factory=ModelParams)

    def validate(self) -> "RunConfig":
        if self.strategy not in STRATEGIES:
            raise ConfigError(f"unknown strategy {self.strategy!r}; choose one of {', '.join(STRATEGIES)}")
        if not (math.isfinite(self.rate_veh_per_lane_h) and 0 <= self.rate_veh_per_lane_h <= 3600):
            raise ConfigError(f"rate must be between 0 and 3600 veh/(lane·h), got {self.rate_veh_per_lane_h}")
        if not (math.isfinite(self.duration_s) and 0 < self.duration_s <= 24 * 3600):
            raise ConfigError(f"duration must be > 0 s and at most a day, got {self.duration_s}")
        if not (isinstance(self.seed, int) and 0 <= self.seed < 2**63):
            raise ConfigError(f"seed must be a non-negative integer, got {self.seed!r}")
        if not (isinstance(self.agents, int) and 1 <= self.agents <= 64):
            raise ConfigError(f"agents must be an integer from 1 to 64, got {self.agents!r}")
        if not (math.isfinite(self.max_drain_s) and self.max_drain_s >= 0):
            raise ConfigError(f"max_drain_s must be >= 0, got {self.max_drain_s}")
        self.model.validate()
        return self

    @property
    def n_demand_ticks(self) -> int:
        return int(round(self.duration_s / self.model.dt_s))

    @property
    def n_max_ticks(self) -> int:
        return int(round((self.duration_s + self.max_drain_s) / self.model.dt_s))

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["model"]["rss_lane_order"] = list(self.model.rss_lane_order)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "RunConfig":
        d = dict(d)
        model = dict(d.pop("model", {}) or {})
        known_model = {f.name for f in dataclasses.fields(ModelParams)}
        unknown = set(model) - known_model
        if unknown:
            raise ConfigError(f"unknown model parameters: {', '.join(sorted(unknown))}")
        if "rss_lane_order" in model:
            model["rss_lane_order"] = tuple(model["rss_lane_order"])
        known = {f.name for f in dataclasses.fields(cls)} - {"model"}
        unknown = set(d) - known
        if unknown:
            raise ConfigError(f"unknown run settings: {', '.join(sorted(unknown))}")
        return cls(model=ModelParams(**model), **d).validate()
