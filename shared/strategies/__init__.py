"""Right-of-way strategies: one folder each, listed once in :data:`REGISTRY`."""

from __future__ import annotations

from typing import Any

from shared.model.geometry import World
from shared.strategies import aim, mcts, overpass, rss, rwa, sumo, zsr
from shared.strategies.base import Decision, Ego, Outgoing, Strategy
from shared.strategies.registry import Registry, StrategySpec

#: every strategy rowsim knows, in the order of tables and figures
REGISTRY = Registry(rss.SPEC, rwa.SPEC, mcts.SPEC, aim.SPEC, zsr.SPEC, overpass.SPEC, *sumo.SPECS)


def make_strategy(name: str, world: World, params: Any = None) -> Strategy:
    """Strategy ``name`` for ``world``, with its own ``params`` (default: the spec's defaults)."""
    try:
        spec = REGISTRY[name]
    except KeyError as exc:
        raise ValueError(exc.args[0]) from None
    return spec.build(world, spec.params() if params is None else params)


__all__ = ["Decision", "Ego", "Outgoing", "Strategy", "REGISTRY", "StrategySpec", "make_strategy"]
