"""Right-of-way strategies, picked by name from :data:`REGISTRY`."""

from __future__ import annotations

from typing import Callable

from shared.model.geometry import World
from shared.strategies.base import Decision, Ego, Outgoing, Strategy
from shared.strategies.mcts.strategy import MctsStrategy
from shared.strategies.rss.strategy import RssStrategy
from shared.strategies.rwa.strategy import RwaStrategy

REGISTRY: dict[str, Callable[[World], Strategy]] = {
    "rss": RssStrategy,
    "rwa": RwaStrategy,
    "mcts": MctsStrategy,
}


def make_strategy(name: str, world: World) -> Strategy:
    try:
        return REGISTRY[name](world)
    except KeyError:
        raise ValueError(f"unknown strategy {name!r}; known: {', '.join(sorted(REGISTRY))}") from None


__all__ = ["Decision", "Ego", "Outgoing", "Strategy", "REGISTRY", "make_strategy"]
