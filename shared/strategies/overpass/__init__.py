"""The overpass floor: movements cross on bridges, car following only (a reference, issue 12)."""

from shared.strategies.overpass.strategy import OverpassStrategy
from shared.strategies.registry import NoParams, StrategySpec

SPEC: StrategySpec = StrategySpec(
    name="overpass",
    build=OverpassStrategy,
    params=NoParams,
    summary="reference floor: every movement on a bridge of its own, car following only; no V2X",
    reference=True,
)

__all__ = ["SPEC", "OverpassStrategy"]
