"""Cooperative driving's own parameters (SPEC §6.3); flat names ``mcts_<field>`` in ``--param``
and configurations."""

from __future__ import annotations

from dataclasses import dataclass, field

from shared.model.bounds import bounded, check_bounds
from shared.model.params import ConfigError, ModelParams
from shared.strategies.base import FollowsChannelDelay

#: the planners ``mcts_planner`` names
PLANNERS = ("tree", "beam")


@dataclass(frozen=True)
class MctsParams(FollowsChannelDelay):
    subzone_grid: int = bounded(2, 1, 10)  # the junction as a grid of this many cells a side [SPEC choice: 2 x 2]
    #: Delta: two vehicles enter one cell at least this far apart (paper: "e.g. 2 s")
    subzone_interval_s: float = bounded(2.0, 0.0, 30.0, low_open=True)
    #: A vehicle planned to enter this long after it could is planned to start from rest at its line (s) [rowsim].
    wait_tolerance_s: float = bounded(1.0, 0.0, 30.0, low_open=True)
    #: a planning round every this long [SPEC choice: period]
    replan_period_s: float = bounded(1.0, 0.0, 60.0, low_open=True)
    #: search budget per plan, in iterations (never wall time) [rowsim, bench/bench_mcts.py]
    iterations: int = bounded(200, 1, 100_000)
    #: How a plan is searched [rowsim; issue 16]: ``"tree"`` — the paper's Monte Carlo tree search
    #: (budget ``mcts_iterations``); ``"beam"`` — beam search over the exact programme's states
    #: (:mod:`shared.strategies.mcts.beam`, budget ``mcts_beam_width``; deterministic, no random stream).
    planner: str = field(default="tree", metadata={"choices": PLANNERS})
    #: The beam planner's budget: partial orders kept per vehicle placed; CPU time per plan grows
    #: in proportion (docs/benchmarks.md, bench/bench_mcts.py) [rowsim; issue 16].
    beam_width: int = bounded(48, 1, 10_000)
    uct_c: float = bounded(1.0, 0.0, 100.0, low_open=True)  # exploration constant of UCT selection [rowsim]
    #: A rollout takes the candidate that reaches its cells earliest with this probability, else a
    #: seeded random candidate [rowsim reading of SPEC §6.3].
    rollout_greedy_prob: float = bounded(0.8, 0.0, 1.0)
    #: planning horizon: the nearest this many uncommitted vehicles per lane [rowsim]
    max_per_lane: int = bounded(10, 1, 50)
    #: Plans with at most this many vehicles to order are solved exactly (dynamic programming)
    #: instead of searched; 0 keeps the paper's pure tree search [rowsim].
    exact_up_to: int = bounded(0, 0, 200)
    #: a vehicle yielding by the plan may wait this far short of its zone (m) [rowsim]
    zone_margin_m: float = bounded(0.5, 0.0, 20.0, low_open=True)
    #: Vehicles slow down so as not to reach the stop line before their planned entry time (SPEC
    #: §6.3). [rowsim: off — the plan's times, from the subzone model with Delta, are later than the
    #: conflict zones need; holding vehicles to them cost 30-40 % more delay (docs/model.md). With
    #: it off the plan fixes the order and each vehicle goes as early as that order allows.]
    track_entry_times: bool = False
    #: The channel's worst delay the rounds allow for (ticks) [rowsim; issue 14]: the planner waits
    #: this long for a round's late states before it plans, and a plan is due this much later
    #: again (the committed look-ahead grows by both). 0: the ideal channel's timing.
    #: -1 (the default): the run's channel's largest delay, ``v2x_latency_ticks + v2x_jitter_ticks``
    #: (0 over the ideal channel, so results there are unchanged) [rowsim; issue 14].
    channel_delay_ticks: int = bounded(-1, -1, 200)

    def validate(self, model: ModelParams) -> MctsParams:
        """Itself, checked (``model``: the parameters it is used with); :class:`ConfigError` if out of range."""
        check_bounds(self, "mcts_")
        if self.planner not in PLANNERS:
            raise ConfigError(f"mcts_planner must be one of {', '.join(PLANNERS)}, got {self.planner!r}")
        if round(self.replan_period_s / model.dt_s) < 2:
            raise ConfigError("mcts_replan_period_s must be at least two ticks: a round takes two ticks to deliver")
        if not self.channel_delay_ticks < round(self.replan_period_s / model.dt_s) - 1:
            raise ConfigError(
                f"mcts_channel_delay_ticks ({self.channel_delay_ticks}; -1: the channel's largest delay) must leave "
                "a tick before the next round: raise mcts_replan_period_s or lower the channel's delay"
            )
        return self
