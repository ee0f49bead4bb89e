"""ZSR's collision guard (AIM's), and the merge rule that keeps it from binding on a held booking.

The guard (:func:`guard_accel`): the largest acceleration that keeps a vehicle able to stop g0
behind wherever its leader could stop (both at b_max, the leader a tick ahead). Its leader is the
one :meth:`~shared.model.perception.Perception.leader` gives: for a vehicle of another inbound
lane on the same outbound lane, as soon as that one's front is on the outbound lane, measured
along the ego's path (its remaining arc, then the outbound lane) — while the ego's front may still
be on its arc or even short of its stop line.

AIM's merge rule (``ReservationGrid._merge``) keeps g0 between the two only from the moment the
follower's front reaches the outbound lane, and the guard asks for more (the b_max stopping points,
a tick of lag) and sooner. So two bookings the rule allows could bind the follower's guard while it
is committed: at λ = 700, seed 4, 27 vehicles were braked below their profile, up to −50 m/s²,
~0.5–0.8 m behind a straight-through vehicle just onto their outbound lane. :class:`ZsrGrid` adds
to the merge rule the guard itself, evaluated on the two booked profiles at every tick from the
leader's front reaching the outbound lane until the follower's rear has left the junction (the
follower before its line taken as far forward as a vehicle that arrives at (T, v) under a_max can
be); the guard then binds a held vehicle only when another one leaves its own profile. Units: m, s.
"""

from __future__ import annotations

import math

from shared.model import kinematics as kin
from shared.model.params import ModelParams
from shared.strategies.reservations import Reason, Request, Reservation, ReservationGrid
from shared.strategies.trajectory import Profile

#: the merge check asks the guard to allow the planned acceleration with this much to spare (m),
#: for the tick update's lag behind the exact profile (a_max·Δt²/8 = 2.5 mm)
GUARD_MARGIN_M = 0.01
_TOL = 1e-9  # acceleration tolerance of "the guard binds" (m/s²)


def guard_accel(s_m: float, speed_mps: float, lead_s_m: float, lead_speed_mps: float, p: ModelParams) -> float:
    """Largest acceleration (m/s²) keeping a stop g0 behind wherever the leader (front at
    ``lead_s_m`` on the ego's path, m) could stop: AIM's collision guard."""
    s_a, v_a = kin.braking_advance(lead_s_m, lead_speed_mps, p.brake_max_mps2, p.dt_s)
    bound = s_a - p.vehicle_length_m - p.standstill_gap_m
    quad = 1.0 / (2.0 * p.brake_max_mps2)
    return kin.max_accel_for_bound(s_m, speed_mps, bound, quad, 0.0, v_a * v_a * quad, p.dt_s, p.brake_max_mps2)


def _state(prof: Profile, t: float) -> tuple[float, float] | None:
    """Front past the line (m) and speed (m/s) at ``t`` on ``prof``; before the line, the most
    forward state of a vehicle that reaches (T, v) accelerating at most a_max (None before it
    could have started)."""
    tau = t - prof.arrival_s
    if tau >= 0.0:
        return prof.distance_at(t), prof.speed_at(t)
    v = prof.arrival_speed_mps + prof.accel_mps2 * tau
    if v < 0.0:
        return None
    return prof.arrival_speed_mps * tau + 0.5 * prof.accel_mps2 * tau * tau, v


class ZsrGrid(ReservationGrid):
    """AIM's reservation grid with the merge rule extended by the guard (module docstring)."""

    def _merge(self, other: Reservation, req: Request, prof: Profile) -> Reason | None:
        reason = super()._merge(other, req, prof)
        if reason is not None:
            return reason
        world = self.grid.world
        mine = (req.lane_in, req.movement, prof)
        theirs = (other.lane_in, other.movement, other.profile)
        j = {key: world.path(key[0], key[1]).junction_length for key in (mine[:2], theirs[:2])}
        theirs_first = other.profile.time_at(j[theirs[:2]]) <= prof.time_at(j[mine[:2]])
        lead, follow = (theirs, mine) if theirs_first else (mine, theirs)
        return None if self._guard_free(lead, follow, j) else Reason.HANDOVER_GAP

    def _guard_free(self, lead: tuple, follow: tuple, j: dict) -> bool:
        """Whether the follower's guard allows its planned acceleration at every tick from the
        leader's front reaching the outbound lane until the follower's rear has left the junction."""
        p = self.model
        (lane_a, mv_a, pa), (lane_b, mv_b, pb) = lead, follow
        off_a, off_b = j[(lane_a, mv_a)], j[(lane_b, mv_b)]
        t_on = pa.time_at(off_a)  # the leader's front reaches the outbound lane
        t_out = self._rear_out_s(lane_b, mv_b, pb)
        k = math.ceil(t_on / p.dt_s - 1e-9)
        while k * p.dt_s <= t_out:
            t = k * p.dt_s
            k += 1
            state = _state(pb, t)
            if state is None:
                continue
            d_b, v_b = state
            lead_d = pa.distance_at(t) - off_a + off_b  # the leader's front on the follower's path
            if lead_d <= d_b:
                continue
            planned = min(p.accel_max_mps2, (pb.v_lim_mps - v_b) / p.dt_s)
            if guard_accel(d_b + GUARD_MARGIN_M, v_b, lead_d, pa.speed_at(t), p) < planned - _TOL:
                return False
        return True
