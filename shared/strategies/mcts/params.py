"""Cooperative driving's own parameters (SPEC §6.3); flat names ``mcts_<field>`` in ``--param``
and configurations."""

from __future__ import annotations

from dataclasses import dataclass

from shared.model.params import ConfigError, ModelParams

_INTEGERS = ("subzone_grid", "iterations", "max_per_lane", "exact_up_to", "channel_delay_ticks")
_POSITIVE = (
    "subzone_grid",
    "subzone_interval_s",
    "wait_tolerance_s",
    "replan_period_s",
    "iterations",
    "uct_c",
    "max_per_lane",
    "zone_margin_m",
)


@dataclass(frozen=True)
class MctsParams:
    subzone_grid: int = 2  # the junction as a grid of this many cells a side [SPEC choice: 2 x 2]
    subzone_interval_s: float = 2.0  # Delta: two vehicles enter one cell at least this far apart (paper: "e.g. 2 s")
    #: A vehicle planned to enter this long after it could is planned to start from rest at its line (s) [rowsim].
    wait_tolerance_s: float = 1.0
    replan_period_s: float = 1.0  # a planning round every this long [SPEC choice: period]
    iterations: int = 200  # search budget per plan, in iterations (never wall time) [rowsim, bench/bench_mcts.py]
    uct_c: float = 1.0  # exploration constant of UCT selection [rowsim]
    #: A rollout takes the candidate that reaches its cells earliest with this probability, else a
    #: seeded random candidate [rowsim reading of SPEC §6.3].
    rollout_greedy_prob: float = 0.8
    max_per_lane: int = 10  # planning horizon: the nearest this many uncommitted vehicles per lane [rowsim]
    #: Plans with at most this many vehicles to order are solved exactly (dynamic programming)
    #: instead of searched; 0 keeps the paper's pure tree search [rowsim].
    exact_up_to: int = 0
    zone_margin_m: float = 0.5  # a vehicle yielding by the plan may wait this far short of its zone (m) [rowsim]
    #: Vehicles slow down so as not to reach the stop line before their planned entry time (SPEC
    #: §6.3). [rowsim: off — the plan's times, from the subzone model with Delta, are later than the
    #: conflict zones need; holding vehicles to them cost 30-40 % more delay (docs/model.md). With
    #: it off the plan fixes the order and each vehicle goes as early as that order allows.]
    track_entry_times: bool = False
    #: The channel's worst delay the rounds allow for (ticks) [rowsim; issue 14]: the planner waits
    #: this long for a round's late states before it plans, and a plan is due this much later
    #: again (the committed look-ahead grows by both). 0: the ideal channel's timing.
    channel_delay_ticks: int = 0

    def validate(self, model: ModelParams) -> MctsParams:
        """Itself, checked (``model``: the parameters it is used with); :class:`ConfigError` if out of range."""
        for name in _INTEGERS:
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool):
                raise ConfigError(f"mcts_{name} must be an integer, got {value!r}")
        bad = [f"mcts_{n}" for n in _POSITIVE if not getattr(self, n) > 0]
        if bad:
            raise ConfigError(f"model parameters must be > 0: {', '.join(bad)}")
        if self.exact_up_to < 0:
            raise ConfigError(f"mcts_exact_up_to must be >= 0, got {self.exact_up_to}")
        if not 0.0 <= self.rollout_greedy_prob <= 1.0:
            raise ConfigError(f"mcts_rollout_greedy_prob must be in [0, 1], got {self.rollout_greedy_prob}")
        if round(self.replan_period_s / model.dt_s) < 2:
            raise ConfigError("mcts_replan_period_s must be at least two ticks: a round takes two ticks to deliver")
        if not 0 <= self.channel_delay_ticks < round(self.replan_period_s / model.dt_s) - 1:
            raise ConfigError("mcts_channel_delay_ticks must be >= 0 and leave a tick before the next round")
        return self
