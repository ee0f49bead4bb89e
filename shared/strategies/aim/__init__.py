"""AIM: first-come-first-served reservations of space-time tiles (Dresner & Stone, JAIR 31, 2008).

The pure core — ``params`` (``AimParams``), ``trajectory`` (the reserved profile), ``tiles`` (the
tiling and each movement's tile table), ``manager`` (``ReservationGrid``: requests, decisions,
release, expiry) — and on it the two sides of the V2I protocol (``bodies``): the vehicle's
(``strategy.AimStrategy``) and the intersection manager's (``intersection.AimManager``), which the
service ``services/intersection_manager`` hosts in a process of its own (``SPEC.manager``).
"""

from shared.strategies.aim.bodies import BODIES
from shared.strategies.aim.intersection import AimManager
from shared.strategies.aim.params import AimParams
from shared.strategies.aim.strategy import AimStrategy
from shared.strategies.registry import StrategySpec

SPEC: StrategySpec = StrategySpec(
    name="aim",
    build=AimStrategy,
    params=AimParams,
    summary="reservations of space-time tiles from an intersection manager, first come first served "
    "(Dresner & Stone 2008); V2I",
    bodies=BODIES,
    manager=AimManager,
)

__all__ = ["SPEC", "AimManager", "AimParams", "AimStrategy"]
