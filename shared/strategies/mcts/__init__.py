"""Cooperative driving: a passing order planned by Monte Carlo tree search (SPEC §6.3)."""

from shared.strategies.mcts.bodies import BODIES
from shared.strategies.mcts.params import MctsParams
from shared.strategies.mcts.strategy import MctsStrategy
from shared.strategies.registry import StrategySpec

SPEC: StrategySpec = StrategySpec(
    name="mcts",
    build=MctsStrategy,
    params=MctsParams,
    summary="a passing order planned by MCTS for every vehicle in range, by an elected vehicle (paper ref. [12]); V2X",
    bodies=BODIES,
)

__all__ = ["SPEC", "MctsParams", "MctsStrategy"]
