import math

import numpy as np
import pytest

from shared.model import kinematics as kin
from shared.model.params import ModelParams

P = ModelParams()


def test_advance_trapezoid_and_exact_stop():
    assert kin.advance(0.0, 10.0, -2.0, 0.1, 10.0) == pytest.approx((0.99, 9.8))
    # 0.3 m/s braking at 6 m/s² stops after 0.05 s, having covered v²/(2·6) = 0.0075 m
    assert kin.advance(5.0, 0.3, -6.0, 0.1, 10.0) == pytest.approx((5.0075, 0.0))
    # reaching the limit inside the tick: 0.025 s accelerating, then cruising
    s, v = kin.advance(0.0, 9.95, 2.0, 0.1, 10.0)
    assert v == 10.0 and s == pytest.approx((9.95 + 10) / 2 * 0.025 + 10 * 0.075)
    assert kin.advance(1.0, 0.0, -6.0, 0.1, 10.0) == (1.0, 0.0)  # never reverses


def test_following_distance_eq1_by_hand():
    # v_B·rho + v_B²/(2·6) - v_A²/(2·6) + g0 = 10 + 100/12 - 25/12 + 1
    assert kin.following_distance(10.0, 5.0, P) == pytest.approx(10 + 75 / 12 + 1)
    assert kin.following_distance(2.0, 10.0, P) == pytest.approx(1.0)  # bracket clipped at 0


def test_insertion_speed():
    assert kin.insertion_speed(1000.0, 10.0, 10.0, P) == 10.0
    assert kin.insertion_speed(0.9, 10.0, 10.0, P) is None
    # leader standing: gap = v + v²/12 + 1 gives v = 6 at gap 6 + 3 + 1 = 10
    assert kin.insertion_speed(10.0, 0.0, 10.0, P) == pytest.approx(6.0)
    assert kin.insertion_speed(1.0, 0.0, 10.0, P) == pytest.approx(0.0)


def _follow_scenario(rng, ticks=300):
    """A leader driving a random acceleration profile, a follower using the car-following rule."""
    v_lim = 10.0
    v_l = rng.uniform(0, v_lim)
    v_f = rng.uniform(0, v_lim)
    gap0 = kin.following_distance(v_f, v_l, P) + rng.uniform(0, 20)
    s_l = 50.0 + P.vehicle_length_m + gap0
    s_f = 50.0
    worst = math.inf
    for _ in range(ticks):
        a_l = rng.choice([-6.0, -2.0, 0.0, 2.0, float(rng.uniform(-6, 2))])
        a_f = kin.apply_limits(kin.accel_to_follow(s_f, v_f, s_l, v_l, P), v_f, v_lim, P)
        s_l, v_l = kin.advance(s_l, v_l, a_l, P.dt_s, v_lim)
        s_f, v_f = kin.advance(s_f, v_f, a_f, P.dt_s, v_lim)
        gap = s_l - P.vehicle_length_m - s_f
        worst = min(worst, gap - kin.following_distance(v_f, v_l, P))
    return worst


def test_car_following_invariant_holds_whatever_the_leader_does():
    rng = np.random.default_rng(20261214)
    worst = min(_follow_scenario(rng) for _ in range(300))
    # the gap never drops below F_AB + g0 (numerical noise aside), so never below g0
    assert worst >= -1e-9


def test_follower_closes_up_behind_a_stopped_leader():
    s_f, v_f, s_l = 0.0, 10.0, 100.0
    for _ in range(400):
        a = kin.apply_limits(kin.accel_to_follow(s_f, v_f, s_l, 0.0, P), v_f, 10.0, P)
        assert a >= -P.brake_max_mps2
        s_f, v_f = kin.advance(s_f, v_f, a, P.dt_s, 10.0)
    assert v_f == pytest.approx(0.0, abs=1e-3)
    assert s_l - P.vehicle_length_m - s_f == pytest.approx(P.standstill_gap_m, abs=0.05)


def test_stop_before_a_line_comfortably_from_afar():
    s, v, line = 0.0, 10.0, 80.0
    decels = []
    for _ in range(300):
        a = kin.apply_limits(kin.accel_to_stop_before(s, v, line, P.brake_min_mps2, P), v, 10.0, P)
        decels.append(a)
        s, v = kin.advance(s, v, a, P.dt_s, 10.0)
        assert kin.can_stop_before(s, v, line, P.brake_min_mps2, tol=1e-6)
    assert s <= line + 1e-9 and line - s < 0.05 and v < 0.05
    assert min(decels) >= -P.brake_min_mps2 - 0.5  # only the last centimetres may need a little more


def _max_accel_for_bound_by_calls(s, v, bound, quad, lin, const, dt, brake_max):
    """max_accel_for_bound as written with its helper calls (kin._positive_root, min)."""
    half_dt = 0.5 * dt
    v_linear = (bound - s) / half_dt - v
    v_next = min(v_linear, kin._positive_root(quad, lin + half_dt, s + v * half_dt - const - bound))
    if v_next >= 0.0:
        return (v_next - v) / dt
    room = bound - s
    if v <= 0.0:
        return 0.0
    if room <= 0.0:
        return -brake_max
    return -min(brake_max, max(v / dt, v * v / (2.0 * room)))


def test_inlined_kinematics_give_the_helper_calls_floats_bit_for_bit():
    """max_accel_for_bound and accel_to_follow inline their helpers; the floats must be those of
    the calls (kin.braking_advance for the leader), over states that brake, stop and cruise."""
    p = ModelParams()
    rng = np.random.default_rng(7)
    for _ in range(20000):
        s, v = float(rng.uniform(0, 300)), float(rng.choice([0.0, rng.uniform(0, 0.5), rng.uniform(0, 20)]))
        s_l, v_l = s + float(rng.uniform(-1, 40)), float(rng.choice([0.0, rng.uniform(0, 0.5), rng.uniform(0, 20)]))
        s_a, v_a = kin.braking_advance(s_l, v_l, p.brake_max_mps2, p.dt_s)
        want = _max_accel_for_bound_by_calls(
            s, v, s_a - p.vehicle_length_m - p.standstill_gap_m, 1.0 / (2.0 * p.brake_max_mps2),
            p.reaction_time_s, v_a * v_a / (2.0 * p.brake_max_mps2), p.dt_s, p.brake_max_mps2,
        )  # fmt: skip
        assert kin.accel_to_follow(s, v, s_l, v_l, p) == want
        bound, quad = s + float(rng.uniform(-2, 60)), float(rng.choice([0.0, rng.uniform(0.01, 0.5)]))
        args = (s, v, bound, quad, float(rng.choice([0.0, 1.0])), float(rng.uniform(0, 5)), p.dt_s, p.brake_max_mps2)
        assert kin.max_accel_for_bound(*args) == _max_accel_for_bound_by_calls(*args)
