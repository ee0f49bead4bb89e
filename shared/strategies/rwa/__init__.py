"""RWA: right-of-way assignment negotiated pair by pair over one-to-one V2V (SPEC §6.2)."""

from shared.strategies.registry import StrategySpec
from shared.strategies.rwa.bodies import BODIES
from shared.strategies.rwa.params import RwaParams
from shared.strategies.rwa.strategy import RwaStrategy

SPEC: StrategySpec = StrategySpec(
    name="rwa",
    build=RwaStrategy,
    params=RwaParams,
    summary="right-of-way assignment negotiated pair by pair (paper II.B.2, III); one-to-one V2V",
    counts={"rwa_deadlock_breaks": "deadlock_break"},
    bodies=BODIES,
)

__all__ = ["SPEC", "RwaParams", "RwaStrategy"]
