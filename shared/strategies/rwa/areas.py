"""Right-of-way areas and virtual vehicle mapping (paper III, eqs. 1–3; SPEC §6.2). Pure functions.

Vehicle A has priority over B on a conflict. B is mapped onto A's path as B'. Around A:

* same intention — the forbidden area behind A's rear has the car-following length of eq. 1;
* different intentions — behind A's rear a forbidden area of length F_rear (eq. 2); ahead of A's
  front a forbidden area F_front (where A could not stop even braking hard) and then a negotiation
  area up to F_front + N (eq. 3: A could yield by braking between comfortable and hard);
  everything else is free.

The mapping [rowsim correction, see docs/model.md]: the SPEC places B' as far from A's conflict
point as B is from its own. With real bodies that is not safe — at a right-angle crossing the
bodies can overlap over a stretch L + W long, and B' kept one standstill gap behind A's rear lets
B's front into A's lane while A's rear is still in B's (tests/unit/test_rwa.py). rowsim maps at
the *conflict zone* derived from the footprints instead: B' is as far from the entry of A's zone
as B is from the entry of its own, and each vehicle counts, in the mapping, with the length of
its zone rather than its body. B' behind A's (zone) rear then means exactly that B reaches its
zone only after A has left its own, whatever the angle.
"""

from __future__ import annotations

from enum import Enum

from shared.model.params import ModelParams


class Area(str, Enum):
    FORBIDDEN_REAR = "forbidden_rear"
    FORBIDDEN_FRONT = "forbidden_front"
    OVERLAP = "overlap"  # B' alongside A: forbidden
    NEGOTIATION = "negotiation"
    FREE_REAR = "free_rear"
    FREE_FRONT = "free_front"

    @property
    def forbidden(self) -> bool:
        return self in (Area.FORBIDDEN_REAR, Area.FORBIDDEN_FRONT, Area.OVERLAP)


def f_same_intention(v_a: float, v_b: float, p: ModelParams) -> float:
    """Eq. 1: [v_B·rho + v_B²/(2·b_max) - v_A²/(2·a_max)]⁺ (m)."""
    return max(0.0, v_b * p.reaction_time_s + v_b**2 / (2 * p.brake_max_mps2) - v_a**2 / (2 * p.brake_max_mps2))


def f_rear(v_a: float, v_b: float, p: ModelParams) -> float:
    """Eq. 2: [v_B²/(2·b_min) - v_A²/(2·a_max)]⁺ (m)."""
    return max(0.0, v_b**2 / (2 * p.brake_min_mps2) - v_a**2 / (2 * p.brake_max_mps2))


def f_front_plus_n(v_a: float, v_b: float, p: ModelParams) -> float:
    """Eq. 3: [v_A·rho + v_A²/(2·a_min) - v_B²/(2·b_max)]⁺, A's front to the free area (m)."""
    return max(0.0, v_a * p.reaction_time_s + v_a**2 / (2 * p.brake_min_mps2) - v_b**2 / (2 * p.brake_max_mps2))


def f_front(v_a: float, v_b: float, p: ModelParams) -> float:
    """[v_A·rho + v_A²/(2·a_max) - v_B²/(2·b_max)]⁺: the front forbidden area [SPEC choice] (m)."""
    return max(0.0, v_a * p.reaction_time_s + v_a**2 / (2 * p.brake_max_mps2) - v_b**2 / (2 * p.brake_max_mps2))


def mapped_front(s_b: float, zone_b: tuple[float, float], zone_a: tuple[float, float]) -> float:
    """Front of B' on A's path: as far from A's zone entry as B is from its own (m)."""
    return zone_a[0] + (s_b - zone_b[0])


def classify(
    s_a: float,
    v_a: float,
    zone_a: tuple[float, float],
    s_b: float,
    v_b: float,
    zone_b: tuple[float, float],
    same_intention: bool,
    p: ModelParams,
) -> tuple[Area, float]:
    """Where B' lies around A, and the gap (m) on which that was decided.

    Lengths in the mapping are zone lengths: A's rear is ``s_a - (zone_a[1] - zone_a[0])`` and
    B''s rear ``front - (zone_b[1] - zone_b[0])``. A standstill gap g0 is added to every forbidden
    length [rowsim], so that no boundary lets bodies touch.
    """
    g0 = p.standstill_gap_m
    b_front = mapped_front(s_b, zone_b, zone_a)
    a_rear = s_a - (zone_a[1] - zone_a[0])
    b_rear = b_front - (zone_b[1] - zone_b[0])
    if b_front <= a_rear:  # behind A
        gap = a_rear - b_front
        need = (f_same_intention(v_a, v_b, p) if same_intention else f_rear(v_a, v_b, p)) + g0
        return (Area.FORBIDDEN_REAR if gap < need else Area.FREE_REAR), gap
    if b_rear >= s_a:  # ahead of A
        gap = b_rear - s_a
        if same_intention:  # then it is A that would have to follow B'
            return (Area.FORBIDDEN_FRONT if gap < f_same_intention(v_b, v_a, p) + g0 else Area.FREE_FRONT), gap
        if gap < f_front(v_a, v_b, p) + g0:
            return Area.FORBIDDEN_FRONT, gap
        if gap < f_front_plus_n(v_a, v_b, p) + g0:
            return Area.NEGOTIATION, gap
        return Area.FREE_FRONT, gap
    return Area.OVERLAP, 0.0


LEVEL = {"S": 0, "L": 1, "R": 2}  # straight > left > right (paper II.B.2)


def priority_key(movement: str, distance_to_conflict_m: float, lane_in: int, lane_order: tuple[int, ...]) -> tuple:
    """Smaller goes first: intention level, then closer to the conflict point, then lanes 3 and 7
    before 1 and 5 (the fixed ``lane_order`` settles the rest)."""
    return (LEVEL[movement], distance_to_conflict_m, lane_order.index(lane_in))
