"""The driving steps every strategy shares, in one place (the same float expressions everywhere).

- Where a vehicle is against its stop line: :func:`before_line` / :func:`past_line` (a front
  within 1 nm past the line still counts as before it).
- Car following (paper eq. 1) behind the leader the sensors see: :func:`follow_accel`.
- Able to stop: :func:`cannot_stop_before` (not even braking at b_max) and :func:`stop_line_accel`
  (the largest acceleration that keeps a stop at the line possible, comfortably where that suffices).
- Driving behind a vehicle that goes first through a conflict zone (virtual vehicle mapping):
  :func:`keep_behind`, shared by every strategy that orders conflicting pairs (RWA pair by pair,
  MCTS by a plan). The second vehicle keeps its image of the first's rear, mapped from the first's
  conflict zone onto its own, ahead of it — by eq. 1 car following when both have the same
  intention, else by eq. 2 (braking comfortably where that suffices; :func:`image_accel`) — or
  waits at the edge of its own zone (:func:`zone_wait_accel`, the same for every first vehicle
  through one zone), whichever allows more; a vehicle not yet in the junction waits at its stop
  line, never inside.
"""

from __future__ import annotations

from typing import Final

from shared.model import kinematics as kin
from shared.model.conflicts import Conflict
from shared.model.geometry import Path, World
from shared.model.params import ModelParams
from shared.model.perception import Perception, Sensed
from shared.strategies.step import Ego

#: a front this close past its stop line (m) still counts as before it
LINE_TOL_M: Final = 1e-9


def past_line(path: Path, s_m: float) -> bool:
    """Whether a front at ``s_m`` on ``path`` has crossed its stop line."""
    return s_m > path.s_entry + LINE_TOL_M


def before_line(ego: Ego) -> bool:
    """Whether this vehicle's front has not yet crossed its stop line."""
    return ego.s_m <= ego.path.s_entry + LINE_TOL_M


def follow_accel(ego: Ego, view: Perception, p: ModelParams) -> float:
    """Largest acceleration (at most a_max) that keeps eq. 1 behind the leader the sensors see."""
    accel = p.accel_max_mps2
    leader = view.leader_on(ego.path, ego.s_m)
    if leader is not None:
        accel = min(accel, kin.accel_to_follow(ego.s_m, ego.speed_mps, leader[0], leader[1], p))
    return accel


def cannot_stop_before(s_m: float, speed_mps: float, s_stop: float, p: ModelParams) -> bool:
    """A front at ``s_m`` at ``speed_mps`` can no longer stop before ``s_stop``, even at b_max."""
    return not kin.can_stop_before(s_m, speed_mps, s_stop, p.brake_max_mps2)


def stop_line_accel(ego: Ego, world: World) -> float:
    """Largest acceleration that keeps the vehicle able to stop at its stop line.

    Comfortable braking (b_min) where that suffices; otherwise the gentlest braking of at least
    b_min that keeps a hard stop (b_max) possible.
    """
    return kin.accel_to_stop_comfortably(ego.s_m, ego.speed_mps, ego.path.s_entry, 0.0, world.params)


def keep_behind(
    ego: Ego, first: Sensed, c: Conflict, same_intention: bool, margin_m: float, p: ModelParams
) -> float | None:
    """Largest acceleration (m/s²) keeping ``ego`` behind ``first`` through conflict ``c``
    (``c.a`` is ego's movement), or None once ``first`` has left its conflict zone: the larger of
    :func:`image_accel` and :func:`zone_wait_accel`."""
    follow = image_accel(ego, first, c, same_intention, p)
    if follow is None:
        return None
    return max(follow, zone_wait_accel(ego, c.a_interval[0], margin_m, p))


def image_accel(ego: Ego, first: Sensed, c: Conflict, same_intention: bool, p: ModelParams) -> float | None:
    """Largest acceleration (m/s²) keeping ``ego`` behind the image of ``first``'s rear mapped
    through conflict ``c`` onto its own path, or None once ``first`` has left its conflict zone."""
    return image_accel_in(ego, first, c.a_interval[0], c.b_interval[1], same_intention, p)


def image_accel_in(
    ego: Ego, first: Sensed, my_lo: float, its_hi: float, same_intention: bool, p: ModelParams
) -> float | None:
    """:func:`image_accel` of a conflict given by where its zone starts on ``ego``'s path
    (``my_lo``, m) and ends on ``first``'s (``its_hi``, m): for callers that keep them as floats."""
    if first.s_m >= its_hi:  # it has left the conflict zone
        return None
    s_f, v_f = kin.braking_advance(first.s_m, first.speed_mps, p.brake_max_mps2, p.dt_s)
    rear_in_mine = s_f - its_hi + my_lo  # the first's (zone) rear, mapped onto my path
    if same_intention:  # eq. 1 car following behind the image
        return kin.max_accel_for_bound(
            ego.s_m,
            ego.speed_mps,
            rear_in_mine - p.standstill_gap_m,
            1 / (2 * p.brake_max_mps2),
            p.reaction_time_s,
            v_f * v_f / (2 * p.brake_max_mps2),
            p.dt_s,
            p.brake_max_mps2,
        )
    # eq. 2: keep behind the first's rear by F_rear
    return kin.accel_to_stop_comfortably(
        ego.s_m, ego.speed_mps, rear_in_mine - p.standstill_gap_m, v_f * v_f / (2 * p.brake_max_mps2), p
    )


def zone_wait_accel(ego: Ego, zone_start_m: float, margin_m: float, p: ModelParams) -> float:
    """Largest acceleration (m/s²) keeping ``ego`` able to wait ``margin_m`` short of its conflict
    zone, which starts at ``zone_start_m`` on its path — at its stop line if it has not crossed it
    and the zone starts past it: a vehicle not yet in the junction waits at its line."""
    wait_at = zone_start_m - margin_m
    if before_line(ego):
        wait_at = min(wait_at, ego.path.s_entry)
    return kin.accel_to_stop_comfortably(ego.s_m, ego.speed_mps, wait_at, 0.0, p)
