"""Random scheduling snapshots, for benchmarks and tests of the planners (``bench/bench_mcts.py``)."""

from __future__ import annotations

import numpy as np

from shared.model.geometry import INBOUND_LANES
from shared.model.params import ModelParams
from shared.strategies.mcts.params import MctsParams
from shared.strategies.mcts.schedule import Problem, Vehicle
from shared.strategies.mcts.subzones import Crossing


def random_problem(
    params: ModelParams,
    n_vehicles: int,
    rng: np.random.Generator,
    arrival_window_s: float | None = None,
    mcts: MctsParams | None = None,
) -> Problem:
    """A random snapshot for benchmarks and tests: ``n_vehicles`` spread over the four lanes,
    movements L : R : S = 3 : 3 : 4, release times uniform over a window that grows with the
    number of vehicles (by default 1.5 s per vehicle: a congested junction), lane order by
    release, every vehicle reaching its line at its speed limit when free."""
    mcts = mcts or MctsParams()
    crossing = Crossing(params, mcts.subzone_grid)
    window = 1.5 * n_vehicles if arrival_window_s is None else arrival_window_s
    lanes = rng.integers(0, 4, size=n_vehicles)
    moves = rng.choice(np.array(["L", "R", "S"]), size=n_vehicles, p=[0.3, 0.3, 0.4])
    releases = rng.uniform(0.0, window, size=n_vehicles)
    queues: list[list[Vehicle]] = [[] for _ in INBOUND_LANES]
    for i in np.argsort(releases, kind="stable"):
        lane, mv = INBOUND_LANES[lanes[i]], str(moves[i])
        queues[lanes[i]].append(crossing.vehicle(int(i), lane, mv, float(releases[i]), params.speed_limit_mps(mv)))
    return Problem(queues, mcts.subzone_grid**2, mcts.subzone_interval_s, mcts.wait_tolerance_s)
