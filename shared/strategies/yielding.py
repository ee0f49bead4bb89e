"""Driving behind a vehicle that goes first through a conflict zone (virtual vehicle mapping).

Shared by every strategy that orders conflicting pairs (RWA pair by pair, MCTS by a plan): the
second vehicle keeps its image of the first's rear, mapped from the first's conflict zone onto its
own, ahead of it — by eq. 1 car following when both have the same intention, else by eq. 2
(braking comfortably where that suffices) — or waits at the edge of its own zone, whichever
allows more; a vehicle not yet in the junction waits at its stop line, never inside.
"""

from __future__ import annotations

from shared.model import kinematics as kin
from shared.model.conflicts import Conflict
from shared.model.params import ModelParams
from shared.model.records import VehicleRecord
from shared.strategies.base import Ego


def keep_behind(
    ego: Ego, first: VehicleRecord, c: Conflict, same_intention: bool, margin_m: float, p: ModelParams
) -> float | None:
    """Largest acceleration (m/s²) keeping ``ego`` behind ``first`` through conflict ``c``
    (``c.a`` is ego's movement), or None once ``first`` has left its conflict zone."""
    my_lo, its_hi = c.a_interval[0], c.b_interval[1]
    if first.s_m >= its_hi:  # it has left the conflict zone
        return None
    s_f, v_f = kin.braking_advance(first.s_m, first.speed_mps, p.brake_max_mps2, p.dt_s)
    rear_in_mine = s_f - its_hi + my_lo  # the first's (zone) rear, mapped onto my path
    if same_intention:  # eq. 1 car following behind the image
        follow = kin.max_accel_for_bound(
            ego.s_m,
            ego.speed_mps,
            rear_in_mine - p.standstill_gap_m,
            1 / (2 * p.brake_max_mps2),
            p.reaction_time_s,
            v_f * v_f / (2 * p.brake_max_mps2),
            p.dt_s,
            p.brake_max_mps2,
        )
    else:  # eq. 2: keep behind the first's rear by F_rear
        follow = kin.accel_to_stop_comfortably(
            ego.s_m, ego.speed_mps, rear_in_mine - p.standstill_gap_m, v_f * v_f / (2 * p.brake_max_mps2), p
        )
    wait_at = my_lo - margin_m
    if ego.s_m <= ego.path.s_entry + 1e-9:
        wait_at = min(wait_at, ego.path.s_entry)
    wait_at_zone = kin.accel_to_stop_comfortably(ego.s_m, ego.speed_mps, wait_at, 0.0, p)
    return max(follow, wait_at_zone)
