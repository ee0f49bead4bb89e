"""RWA's areas (paper eqs. 1–3), the virtual vehicle mapping, and the cases of Fig. 4 and Fig. 5,
on pure functions that need no bus."""

import numpy as np
import pytest

from shared.model import kinematics as kin
from shared.model.conflicts import conflict_table
from shared.model.geometry import footprint_corners, rectangles_overlap
from shared.model.perception import Perception
from shared.model.records import VehicleRecord as R
from shared.strategies import Ego
from shared.strategies.base import Message
from shared.strategies.rwa.areas import Area, classify, f_front, f_front_plus_n, f_rear, f_same_intention
from shared.strategies.rwa.bodies import IntentQuery, RowAssign, RowReply, RowRequest
from shared.strategies.rwa.params import RwaParams
from shared.strategies.rwa.strategy import NO_CONFLICT, ROW_REPLY, RwaMemory, RwaStrategy


def test_area_lengths_by_hand(params):
    # eq. 1 with v_A = 5, v_B = 10: 10·1 + 100/12 - 25/12 = 16.25
    assert f_same_intention(5.0, 10.0, params) == pytest.approx(16.25)
    # eq. 2: v_B²/(2·2) - v_A²/(2·6)
    assert f_rear(10.0, 10.0, params) == pytest.approx(25 - 100 / 12)
    assert f_rear(10.0, 5.0, params) == 0.0  # 6.25 - 8.33 < 0
    # eq. 3 with v_A = 10, v_B = 5: 10 + 100/4 - 25/12 = 32.9167; F_front: 10 + 100/12 - 25/12 = 16.25
    assert f_front_plus_n(10.0, 5.0, params) == pytest.approx(10 + 25 - 25 / 12)
    assert f_front(10.0, 5.0, params) == pytest.approx(16.25)
    # so the negotiation area is v_A²/(2·2) - v_A²/(2·6) = 16.67 m long
    assert f_front_plus_n(10.0, 5.0, params) - f_front(10.0, 5.0, params) == pytest.approx(25 - 100 / 12)


# Zones chosen so that the mapping is easy to follow by hand: both zones start at 200, A's is 5 m
# long and B's 3 m, so B' sits exactly where B is, A's (zone) rear is s_A - 5 and B''s is s_B' - 3.
ZA, ZB = (200.0, 205.0), (200.0, 203.0)


@pytest.mark.parametrize(
    "s_b, expected, gap",
    [
        (184.5, Area.FORBIDDEN_REAR, 0.5),  # behind A's rear (185) by 0.5 < F_rear + g0 = 0 + 1
        (180.0, Area.FREE_REAR, 5.0),  # 5 m behind: free
        (188.0, Area.OVERLAP, 0.0),  # alongside A: forbidden
        (203.0, Area.FORBIDDEN_FRONT, 10.0),  # rear 10 m ahead of A's front < F_front + g0 = 17.25
        (213.0, Area.NEGOTIATION, 20.0),  # 17.25 <= 20 < F_front + N + g0 = 33.92
        (233.0, Area.FREE_FRONT, 40.0),
    ],
)
def test_fig5_different_intentions(params, s_b, expected, gap):
    area, g = classify(190.0, 10.0, ZA, s_b, 5.0, ZB, same_intention=False, p=params)
    assert area == expected
    assert g == pytest.approx(gap)


@pytest.mark.parametrize("s_b, expected", [(175.0, Area.FORBIDDEN_REAR), (165.0, Area.FREE_REAR)])
def test_fig4_same_intention(params, s_b, expected):
    # A at 5 m/s, B at 10 m/s behind: eq. 1 asks 16.25 + g0 = 17.25 m behind A's rear (185)
    area, _ = classify(190.0, 5.0, ZA, s_b, 10.0, ZB, same_intention=True, p=params)
    assert area == expected


def test_point_mapping_would_collide_zone_mapping_does_not(params, world):
    """Why rowsim maps at the conflict zone (docs/model.md): N straight against E straight."""
    c = conflict_table(params)[((1, "S"), (3, "S"))]
    pa, pb = world.path(1, "S"), world.path(3, "S")
    L, W = params.vehicle_length_m, params.vehicle_width_m

    def overlap(sa, sb):
        ra = footprint_corners(*pa.body_pose([sa]), L, W)
        rb = footprint_corners(*pb.body_pose([sb]), L, W)
        return bool(rectangles_overlap(ra, rb)[0])

    # point mapping keeps B's distance to its point at most A's distance past its own, less L + g0:
    # as both cross at the same speed, the bodies overlap part way through (worst about 0.4 m deep)
    steps = np.arange(0.0, 2.0, 0.05)
    point = [overlap(c.a_point_s + L + params.standstill_gap_m + d - 0.9, c.b_point_s - 0.9 + d) for d in steps]
    assert any(point)
    # zone mapping: B reaches its zone entry only when A's front leaves A's zone; in lockstep
    # from there on they never touch
    assert not any(overlap(c.a_interval[1] + d, c.b_interval[0] + d) for d in steps)


@pytest.fixture(scope="module")
def rwa(world):
    return RwaStrategy(world, RwaParams())


def test_pair_outcomes(rwa, params):
    """Fig. 5 on a real crossing: A goes straight from W (lane 7), B turns left from S (lane 5)."""
    c = rwa.conflict(7, "S", 5, "L")
    a_lo, a_hi = c.a_interval
    b_lo, b_hi = c.b_interval
    s_a, v_a, v_b = 100.0, 10.0, 5.0  # far enough out that neither is committed to its zone
    a = (7, "S", s_a, v_a)

    def b_at(image_front):  # put B so that its image's front is at image_front on A's path
        return (5, "L", b_lo + (image_front - a_lo), v_b)

    len_a, len_b = a_hi - a_lo, b_hi - b_lo
    rear = s_a - len_a
    cases = {
        "forbidden_rear": (b_at(rear - 0.5), 1),  # A first: B yields
        "free_rear": (b_at(rear - 30), 1),  # A first, nothing binds yet
        "forbidden_front": (b_at(s_a + len_b + 5), 1),  # ahead but A could not stop: B yields
        "negotiation": (b_at(s_a + len_b + 25), 1),  # A first until B's request is answered
        "free_front": (b_at(s_a + len_b + 45), 2),  # B is far ahead (F_front + N + g0 = 33.9): B first
    }
    for how, (b, first) in cases.items():
        # decided by B (vehicle 2) or by A (vehicle 1): the same verdict
        assert rwa.decide_pair(1, a, 2, b) == (first, how), how
        assert rwa.decide_pair(2, b, 1, a) == (first, how), how
    # a vehicle that can no longer stop before its zone goes first whatever its priority
    late_b = (5, "L", b_lo - 1.0, 5.0)
    assert rwa.decide_pair(1, a, 2, late_b) == (2, "committed")
    # no conflict, nothing to decide: a right turn from N and a straight from S
    assert rwa.decide_pair(1, (1, "R", 150.0, 5.0), 2, (5, "S", 150.0, 10.0)) == (NO_CONFLICT, "none")


def test_the_other_is_judged_as_it_will_be_when_it_hears(rwa, params):
    """Rule 1 judges the other vehicle of a pair a tick later at a_max, when the verdict reaches it.

    A (lane 7 straight, higher priority) decides with B (lane 5 left) standing 0.05 m short of
    the distance it needs to stop before its zone: on the frame B could stop, so by priority B
    would yield; but B hears a tick later, having driven it at up to a_max (+0.2 m/s, ~0.5 m),
    and could then stop only inside its zone (the collision of rwa λ = 700 seed 2 with platoons,
    t = 1181 s). So B goes first, as committed. Decided by B itself (acting in the same tick on its
    own state), B can still stop and yields by priority."""
    c = rwa.conflict(7, "S", 5, "L")
    b_lo = c.b_interval[0]
    v_b = 4.0
    s_b = b_lo - v_b * v_b / (2 * params.brake_max_mps2) - 0.05  # can stop, 0.05 m to spare
    a, b = (7, "S", c.a_interval[0] - 15.0, 10.0), (5, "L", s_b, v_b)  # B in A's forbidden area
    assert not rwa.committed_to_zone(s_b, v_b, b_lo)
    assert rwa.committed_when_told(s_b, v_b, "L", b_lo)
    assert rwa.decide_pair(1, a, 2, b) == (2, "committed")
    assert rwa.decide_pair(2, b, 1, a) == (1, "forbidden_front")  # B decides: it acts at once
    # far enough back, the lag changes nothing: A first by priority either way
    back = (5, "L", s_b - 5.0, v_b)
    assert rwa.decide_pair(1, a, 2, back) == rwa.decide_pair(2, back, 1, a) == (1, "forbidden_front")


def test_an_overdue_assignment_keeps_the_vehicle_able_to_stop_before_its_zone(rwa, world, params):
    """B (2, lane 5 left) answers A's (1, lane 7 straight) intent query at tick 100, 1 m short of
    its stop line at 4 m/s: too close to stop at the line, able to stop before its zone with A
    (at 197.6 m). The assignment is due at tick 102 (A decides at 101, judging B as it will be
    at 102: :meth:`RwaStrategy.committed_when_told`). Lost, it is overdue from 102 on: B brakes
    so that it can still stop before the zone, through the retransmission of its reply at 104,
    until the assignment comes — and then the verdict A drew still holds."""
    zone = rwa.conflict(5, "L", 7, "S").a_interval[0]
    s_b, v_b = 196.0, 4.0
    assert s_b + v_b * v_b / (2 * params.brake_max_mps2) > world.path(5, "L").s_entry  # past stopping at its line
    view = Perception([R(1, 7, "S", 180.0, 10.0, 0.0, None), R(2, 5, "L", s_b, v_b, 0.0, None)], world)

    def at(tick, inbox, memory):
        ego = Ego(2, world.path(5, "L"), s_b, v_b, tick * params.dt_s, tick)
        return rwa.decide(ego, view, inbox, memory, np.random.default_rng(0))

    d = at(100, [Message(1, 0, IntentQuery("S"))], None)
    assert [(m.kind, m.receivers) for m in d.messages] == [("intent_reply", (1,))]
    free = d.accel_mps2
    assert free > 0.0  # nothing binds yet: it drives on
    d = at(101, [], d.memory)
    assert d.accel_mps2 == free and not d.memory.overdue  # the assignment is not due yet
    for tick in (102, 103, 104, 105):
        d = at(tick, [], d.memory)
        assert d.memory.overdue == {1}, tick
        s, v = kin.tick_update(s_b, v_b, d.accel_mps2, 5.0, params)
        assert d.accel_mps2 < 0.0 and kin.can_stop_before(s, v, zone, params.brake_max_mps2), tick
        if tick == 104:  # reply_timeout_s (4 ticks) after the first: the reply again
            assert [(m.body.kind, m.retransmission) for m in d.messages] == [("intent_reply", True)]
    d = at(106, [Message(1, 0, RowAssign(1, "forbidden_front"))], d.memory)
    assert not d.memory.overdue and d.memory.relations[1].first == 1  # B yields, as it still can


class FixedDraw:
    def __init__(self, value):
        self.value = value

    def random(self):
        return self.value


def test_negotiation_request_granted_or_refused(rwa, world):
    """A (owner, lane 7 straight, 17 m from its line) receives B's request and draws from its own
    stream: below 0.5 it grants (B goes first and A keeps the gap to B'), else it refuses."""
    a = R(1, 7, "S", 180.0, 10.0, 0.0, None)
    b = R(2, 5, "L", 170.0, 5.0, 0.0, None)
    view = Perception([a, b], world)
    ego = Ego(1, world.path(7, "S"), 180.0, 10.0, 20.0, 200)
    inbox = [Message(2, 0, RowRequest())]
    outcome = {}
    for draw in (0.3, 0.7):
        d = rwa.decide(ego, view, inbox, RwaMemory(intents={2: "L"}), FixedDraw(draw))
        granted = draw < 0.5
        assert [(m.kind, m.receivers, m.body) for m in d.messages] == [(ROW_REPLY, (2,), RowReply(granted))]
        assert d.messages[0].body.to_wire() == (granted,)
        rel = d.memory.relations[2]
        assert rel.first == (2 if granted else 1) and rel.area == ("granted" if granted else "refused")
        outcome[granted] = d.accel_mps2
    assert outcome[False] == pytest.approx(2.0)  # refused: A keeps the right of way and drives on
    # granted: A must now be able to wait for B, 17 m out at 10 m/s: it brakes, at least comfortably
    assert -6.0 <= outcome[True] <= -2.0


def test_quiet_acceleration_is_the_full_rules_of_a_vehicle_holding_nothing(world):
    """``_quiet_accel`` (the path of a vehicle holding no pair) gives, to the bit, what ``_accel``
    gives for the same vehicle with an empty working state and nothing settled, head or not: on
    random scenes of queues, vehicles at their lines, committed ones and ones inside the junction."""
    import random
    import struct

    from shared.strategies.rwa.strategy import _NONE, _accel, _quiet_accel, _Work

    rng = random.Random(7)
    k = RwaStrategy(world, RwaParams()).figures
    line = world.path(1, "S").s_entry
    lanes = [1, 3, 5, 7]
    held = 0
    for _ in range(300):
        records, vid = [], 0
        for lane in lanes:
            s = line + rng.uniform(-3.0, 12.0)
            for _ in range(rng.randrange(0, 4)):
                vid += 1
                speed = rng.choice([0.0, rng.uniform(0.0, 14.0)])
                records.append(R(vid, lane, rng.choice("SLR"), s, speed, 0.0, 1.0 if speed == 0.0 else None))
                s -= rng.uniform(5.5, 40.0)
        view = Perception(records, world)
        for r in records:
            ego = Ego(r.vehicle_id, world.path(r.lane_in, r.movement), r.s_m, r.speed_mps, 10.0, 100)
            quiet = _quiet_accel(k, ego, view)
            for is_head in (True, False):
                full = _accel(_Work(k, ego, view, {}, {}, set()), is_head, False, _NONE)
                assert struct.pack("<d", quiet) == struct.pack("<d", full)
            held += quiet < k.accel_max
    assert held > 100  # the scenes do make vehicles brake or hold at their lines
