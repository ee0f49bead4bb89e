"""ZSR, zone-slot reservation: AIM's space-time tile bookings kept by every vehicle itself over
V2V, with no manager and no roadside unit (rowsim's own strategy, issue 13).

``params`` (``ZsrParams``), ``bodies`` (the broadcasts), ``ledger`` (the replicated book: AIM's
checks over the bookings a vehicle has heard, and the total order of same-tick bookings) and
``strategy`` (``ZsrStrategy``: book the earliest free slot, drive it, tell newcomers).
"""

from shared.strategies.registry import StrategySpec
from shared.strategies.zsr.bodies import BODIES
from shared.strategies.zsr.params import ZsrParams
from shared.strategies.zsr.strategy import OFF_PROFILE, ZsrStrategy

SPEC: StrategySpec = StrategySpec(
    name="zsr",
    build=ZsrStrategy,
    params=ZsrParams,
    summary="each lane head books the earliest free slot of AIM's space-time tiles in a book every "
    "vehicle keeps from what it hears, same-tick ties by a total order; V2V broadcast, no manager",
    counts={"zsr_off_profile_ticks": OFF_PROFILE},
    bodies=BODIES,
)

__all__ = ["SPEC", "ZsrParams", "ZsrStrategy"]
