"""Longitudinal kinematics (SPEC §4) and the car-following rule (SPEC §5, paper eq. 1).

All functions are pure. A vehicle's state is its front-bumper arc length ``s`` (m) and speed
``v`` (m/s); a tick applies one constant acceleration ``a`` (m/s²) for ``dt`` seconds.
"""

from __future__ import annotations

import math

from shared.model.params import ModelParams


def advance(s: float, v: float, a: float, dt: float, v_lim: float) -> tuple[float, float]:
    """State after one tick at acceleration ``a``: v' = clip(v + a·dt, 0, v_lim).

    Position is the exact integral: the trapezoid while the speed stays inside [0, v_lim], the
    stopping distance v²/(2|a|) when the vehicle stops inside the tick, and acceleration up to
    the limit followed by cruising when it reaches ``v_lim`` inside the tick.
    """
    v_new = v + a * dt
    if v_new <= 0.0:
        if a >= 0.0 or v <= 0.0:
            return s, 0.0
        return s + v * v / (2.0 * -a), 0.0
    if v_new > v_lim:
        if a <= 0.0:  # already above the limit (never in a valid state): clamp
            return s + (v + v_lim) / 2.0 * dt, v_lim
        t_reach = max(0.0, (v_lim - v) / a)
        return s + (v + v_lim) / 2.0 * t_reach + v_lim * (dt - t_reach), v_lim
    return s + (v + v_new) / 2.0 * dt, v_new


def braking_advance(s: float, v: float, brake: float, dt: float) -> tuple[float, float]:
    """State after one tick of braking at ``brake`` (> 0) m/s², stopping inside the tick if due."""
    return advance(s, v, -brake, dt, math.inf)


def following_distance(v_follower: float, v_leader: float, p: ModelParams) -> float:
    """F_AB of paper eq. 1 plus the standstill gap g0: the gap a follower must keep (m)."""
    f = (
        v_follower * p.reaction_time_s
        + v_follower**2 / (2.0 * p.brake_max_mps2)
        - v_leader**2 / (2.0 * p.brake_max_mps2)
    )
    return max(0.0, f) + p.standstill_gap_m


def _positive_root(a2: float, a1: float, a0: float) -> float:
    """Largest root of a2·x² + a1·x + a0 = 0 (a2 >= 0, a1 > 0); -inf when there is none."""
    if a2 == 0.0:
        return -a0 / a1
    disc = a1 * a1 - 4.0 * a2 * a0
    if disc < 0.0:
        return -math.inf
    return (-a1 + math.sqrt(disc)) / (2.0 * a2)


def max_accel_for_bound(
    s: float, v: float, bound: float, quad: float, lin: float, const: float, dt: float, brake_max: float
) -> float:
    """Largest acceleration whose next state (s', v') satisfies

        s' + max(0, quad·v'² + lin·v' - const) <= bound.

    This one form covers both constraints of the model: stopping before a point with braking b
    (``quad = 1/(2b)``, ``lin = const = 0``) and keeping the car-following gap to a leader whose
    worst-case next state is known (``quad = 1/(2·b_max)``, ``lin = rho``, ``const = v_A'²/(2·a_max)``,
    ``bound = s_A' - length - g0``). The left side grows with the acceleration, so the answer is
    found in closed form; it is ``-brake_max`` when no acceleration satisfies the bound.
    """
    half_dt = 0.5 * dt
    # keep the vehicle moving at the end of the tick: both terms of the max must hold
    v_linear = (bound - s) / half_dt - v
    a1, a0 = lin + half_dt, s + v * half_dt - const - bound  # _positive_root(quad, a1, a0), inline
    if quad == 0.0:
        v_quad = -a0 / a1
    else:
        disc = a1 * a1 - 4.0 * quad * a0
        v_quad = -math.inf if disc < 0.0 else (-a1 + math.sqrt(disc)) / (2.0 * quad)
    v_next = v_quad if v_quad < v_linear else v_linear  # min(v_linear, v_quad)
    if v_next >= 0.0:
        return (v_next - v) / dt
    # it must stop inside the tick, within the distance left
    room = bound - s
    if v <= 0.0:
        return 0.0
    if room <= 0.0:
        return -brake_max
    return -min(brake_max, max(v / dt, v * v / (2.0 * room)))


def accel_to_follow(s: float, v: float, s_leader_front: float, v_leader: float, p: ModelParams) -> float:
    """Largest acceleration keeping the eq. 1 gap at the next tick even if the leader brakes hard.

    ``s_leader_front`` is the leader's front bumper expressed in the follower's arc length.
    """
    b_max, dt = p.brake_max_mps2, p.dt_s
    # the leader's braking_advance(s_leader_front, v_leader, b_max, dt), inline: advance at -b_max
    v_a = v_leader + -b_max * dt
    if v_a <= 0.0:
        stopped = -b_max >= 0.0 or v_leader <= 0.0  # advance's own test (a >= 0 or v <= 0)
        s_a = s_leader_front if stopped else s_leader_front + v_leader * v_leader / (2.0 * b_max)
        v_a = 0.0
    else:
        s_a = s_leader_front + (v_leader + v_a) / 2.0 * dt
    return max_accel_for_bound(  # positional: bound, quad, lin, const, dt, brake_max
        s,
        v,
        s_a - p.vehicle_length_m - p.standstill_gap_m,
        1.0 / (2.0 * b_max),
        p.reaction_time_s,
        v_a * v_a / (2.0 * b_max),
        dt,
        b_max,
    )


def accel_to_stop_before(s: float, v: float, s_stop: float, brake: float, p: ModelParams) -> float:
    """Largest acceleration after which the vehicle can still stop with ``brake`` before ``s_stop``."""
    return max_accel_for_bound(
        s, v, bound=s_stop, quad=1.0 / (2.0 * brake), lin=0.0, const=0.0, dt=p.dt_s, brake_max=p.brake_max_mps2
    )


def accel_to_stop_comfortably(s: float, v: float, bound: float, const: float, p: ModelParams) -> float:
    """Largest acceleration that keeps a stop before ``bound`` possible (``const``: distance the
    obstacle will still cover, as in :func:`max_accel_for_bound`): braking comfortably (b_min)
    where that suffices, else at least comfortably and no harder than a stop at b_max needs."""
    comfy = max_accel_for_bound(s, v, bound, 1.0 / (2.0 * p.brake_min_mps2), 0.0, const, p.dt_s, p.brake_max_mps2)
    if comfy >= -p.brake_min_mps2:
        return comfy
    hard = max_accel_for_bound(s, v, bound, 1.0 / (2.0 * p.brake_max_mps2), 0.0, const, p.dt_s, p.brake_max_mps2)
    return min(-p.brake_min_mps2, hard)


def can_stop_before(s: float, v: float, s_stop: float, brake: float, tol: float = 1e-9) -> bool:
    """Whether braking at ``brake`` stops the front bumper at or before ``s_stop``."""
    return s + v * v / (2.0 * brake) <= s_stop + tol


def insertion_speed(gap_m: float, v_leader_next: float, v_lim: float, p: ModelParams) -> float | None:
    """Highest speed <= ``v_lim`` at which a vehicle may appear ``gap_m`` behind its leader's rear.

    ``v_leader_next`` is the leader's worst-case speed at the same instant. None when even a
    standing vehicle would be too close (the point queue then holds it, SPEC §3).
    """
    if gap_m < p.standstill_gap_m:
        return None
    # gap >= rho·v + v²/(2b) - vA²/(2b) + g0, or the bracket is negative
    room = gap_m - p.standstill_gap_m + v_leader_next**2 / (2.0 * p.brake_max_mps2)
    v = _positive_root(1.0 / (2.0 * p.brake_max_mps2), p.reaction_time_s, -room)
    return max(0.0, min(v_lim, v))


def apply_limits(a: float, v: float, v_lim: float, p: ModelParams) -> float:
    """Clip an acceleration to [-b_max, a_max] and to what the speed limit allows."""
    a = min(min(a, p.accel_max_mps2), (v_lim - v) / p.dt_s)  # min(x, y, z): compiled, two-argument min is native
    return max(a, -p.brake_max_mps2)


def tick_update(s: float, v: float, a: float, v_lim: float, p: ModelParams) -> tuple[float, float]:
    """A vehicle's state (m, m/s) after one tick of asking for acceleration ``a`` (m/s²): the model's
    own tick update, as the agent applies it — clipped by :func:`apply_limits`, a speed that would
    end the tick below ``creep_speed_mps`` settled to a stop, then :func:`advance`. A strategy that
    predicts its own state (AIM's proposals) calls this, so that prediction and reality agree bit
    for bit."""
    dt = p.dt_s
    a = apply_limits(a, v, v_lim, p)
    if 0.0 < v + a * dt < p.creep_speed_mps and a < 0.0 and v <= p.brake_max_mps2 * dt:
        a = -v / dt  # settle instead of creeping: stops sooner, so every bound still holds
    return advance(s, v, a, dt, v_lim)


def earliest_arrival_s(distance_m: float, v: float, v_lim: float, a_max: float) -> float:
    """Time to cover ``distance_m`` from speed ``v`` accelerating at ``a_max`` up to ``v_lim`` (s)."""
    if distance_m <= 0.0:
        return 0.0
    if v >= v_lim:
        return distance_m / v_lim
    d_acc = (v_lim * v_lim - v * v) / (2.0 * a_max)  # distance to reach the limit
    if distance_m <= d_acc:
        return (math.sqrt(v * v + 2.0 * a_max * distance_m) - v) / a_max
    return (v_lim - v) / a_max + (distance_m - d_acc) / v_lim


def accel_to_arrive_not_before(
    s: float, v: float, s_line: float, t_s: float, t_entry_s: float, v_lim: float, p: ModelParams
) -> float:
    """Acceleration (m/s²) that brings the front to ``s_line`` no earlier than ``t_entry_s``.

    The constant acceleration that arrives exactly then, if the vehicle keeps moving; else a
    comfortable stop at the line, to wait. Never harder than b_min: this tracks a plan, it does
    not keep anyone safe. ``inf`` when no constraint applies (too late already, or past the line).
    """
    d, tau = s_line - s, t_entry_s - t_s
    if tau <= 0.0 or d <= 0.0 or earliest_arrival_s(d, v, v_lim, p.accel_max_mps2) >= tau:
        return math.inf
    a = 2.0 * (d - v * tau) / (tau * tau)
    if v + a * tau < 0.0:  # it would have to stop short and wait
        a = accel_to_stop_comfortably(s, v, s_line, 0.0, p)
    return max(a, -p.brake_min_mps2)
