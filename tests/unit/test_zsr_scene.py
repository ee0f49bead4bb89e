"""Golden traces of ZSR (zone-slot reservation) on hand-made scenes, with the message sequence.

Scene (ids in arrival order): 0 straight from S (lane 5) and 1 straight from E (lane 3), both
arriving at 0.05 s; 2 right from N (lane 1) at 0.05 s; 3 straight from S behind 0 at 1.05 s;
4 left from W (lane 7) at 15.05 s. Straight vehicles drive at 10 m/s, turning ones at 5 m/s; the
stop line is 197 m from the spawn point, so a straight vehicle is first within the booking
horizon (60 m) at the start of tick 139 (t = 13.8 s; its front 60.0 m short of the line), and a
turning one 13.7 s later (tick 276).
"""

from __future__ import annotations

import math

import pytest

from rowsim.inprocess import run_inprocess
from shared.config import RunConfig
from shared.model.demand import Arrival
from shared.model.geometry import World
from shared.model.params import ConfigError, ModelParams
from shared.protocol.messages import decode
from shared.strategies.base import Ego
from shared.strategies.reservations import ReservationGrid
from shared.strategies.tiles import TileGrid
from shared.strategies.zsr import ledger as zsr_ledger
from shared.strategies.zsr.ledger import Booking, Fresh, Ledger
from shared.strategies.zsr.params import ZsrParams
from shared.strategies.zsr.strategy import OFF_PROFILE

SCENE = [
    Arrival(0, 5, "S", 0.05),
    Arrival(1, 3, "S", 0.05),
    Arrival(2, 1, "R", 0.05),
    Arrival(3, 5, "S", 1.05),
    Arrival(4, 7, "L", 15.05),
]


def play(arrivals, **params):
    log = []

    def tap(d):
        if "/v2x/" in d.topic:
            m = decode(d.payload)
            log.append((m.tick, m.sender, m.kind, m.receivers, m.body))

    cfg = RunConfig(strategy="zsr", rate_veh_per_lane_h=0, duration_s=60, agents=1).with_params(params)
    rec = run_inprocess(cfg, arrivals=arrivals, tap=tap)
    assert rec.safe
    order = [r.vehicle_id for r in sorted(rec.vehicles.values(), key=lambda r: r.enter_junction_s)]
    return rec, order, sorted(log)


def ledger() -> Ledger:
    model = ModelParams()
    return Ledger(TileGrid(model, ZsrParams(), World(model)))


def test_zsr_ties_order_and_messages():
    rec, order, log = play(SCENE)
    [(t1, _, _, _, rebook)] = [e for e in log if e[1] == 1 and e[0] == 140]
    [(_, _, _, _, book3)] = [e for e in log if e[1] == 3]
    assert log == [
        # tick 139: 0 and 1 are 60 m short of their lines at 10 m/s and book their free arrival,
        # t = 13.8 + 60 / 10 = 19.8 s at the limit, to every other vehicle before its line
        (139, 0, "zsr_book", (1, 2, 3), (139, 60.0, 19.8, 10.0, 5, "S")),
        (139, 1, "zsr_book", (0, 2, 3), (139, 60.0, 19.8, 10.0, 3, "S")),
        # the two straights cross: same tick, same distance, so the smaller id comes first and
        # 1 is dropped; it books again the next tick, its front 1 m nearer, after 0's tiles
        (140, 1, "zsr_book", (0, 2, 3), rebook),
        # 4 appears at 15.05 s (sensed from tick 152): each holder tells it its booking
        (152, 0, "zsr_held", (4,), (19.8, 10.0, 5, "S")),
        (152, 1, "zsr_held", (4,), rebook[2:]),
        # tick 199: 0 is within 0.5 m of its line (queued there, for the platoon rule) and 3, right
        # behind it, books as its platoon follower, before 0 has crossed: 0 is still told
        (199, 3, "zsr_book", (0, 1, 2, 4), book3),
        # the right turn from N meets nobody: its free arrival, 13.7 + 0.1 s after the straights'
        (276, 2, "zsr_book", (4,), (276, 60.0, 39.5, 5.0, 1, "R")),
        (426, 4, "zsr_book", (), (426, 60.0, 54.5, 5.0, 7, "L")),
    ]
    assert order == [0, 1, 3, 2, 4]
    assert t1 == 140 and rebook[:2] == (140, 59.0) and book3[0] == 199
    # every vehicle crosses its line at the very time it booked (the tick update is exact)
    for vid, arrival_s in ((0, 19.8), (1, rebook[2]), (3, book3[2]), (2, 39.5), (4, 54.5)):
        assert rec.vehicles[vid].enter_junction_s == pytest.approx(arrival_s, abs=1e-3)


def test_zsr_rebooking_is_the_earliest_free_slot():
    """1's second booking is what the book says: free against 0's, while an arrival 50 ms earlier
    at the same speed is not; 3's is free against both bookings it heard."""
    _, _, log = play(SCENE)
    book = {(e[1], e[0]): e[4] for e in log if e[2] == "zsr_book"}
    led = ledger()
    b0 = led.booking(0, 5, "S", 19.8, 10.0)
    b1 = led.booking(1, 3, "S", book[(1, 140)][2], book[(1, 140)][3])
    b3 = led.booking(3, 5, "S", book[(3, 199)][2], book[(3, 199)][3])
    assert b0 and b1 and b3
    assert led.conflict(b0, led.booking(1, 3, "S", 19.8, 10.0))  # the tie: both at 19.8 s meet
    assert not led.conflict(b0, b1)
    assert b1.arrival_s > 19.8 and b1.arrival_speed_mps < 10.0  # it slows, and crosses later
    earlier = led.booking(1, 3, "S", b1.arrival_s - 0.05, b1.arrival_speed_mps)
    assert earlier and led.conflict(b0, earlier)
    # 3 follows 0 on lane 5 (same-lane rule), free against both bookings it heard; 0 and 3 at
    # the same time would not be (one lane: the follower must keep g0 and eq. 1 behind)
    assert led.free(led.grid((b0, b1)), b3, 19.9)
    assert led.conflict(b0, b3._replace(arrival_s=19.8))


def test_ledger_survivors_follow_the_total_order():
    """A same-tick batch: each booking survives unless one before it in (tick, distance, id)
    order meets it — even one that was itself dropped."""
    led = ledger()
    a = Fresh(10, 30.0, led.booking(7, 5, "S", 20.0, 10.0))  # nearest the line: first
    b = Fresh(10, 40.0, led.booking(3, 3, "S", 20.0, 10.0))  # crosses a: dropped
    c = Fresh(10, 50.0, led.booking(5, 1, "S", 20.0, 10.0))  # meets b only (parallel to a)
    assert led.conflict(a.booking, b.booking) and led.conflict(b.booking, c.booking)
    assert not led.conflict(a.booking, c.booking)
    assert led.survivors([c, b, a]) == (a,)  # c is dropped by b although b is dropped by a
    assert led.survivors([c, a]) == (a, c)


def test_zsr_memory_and_bookings_survive_a_checkpoint():
    from shared.protocol.statecodec import pack_states, unpack_states
    from shared.strategies.zsr.strategy import HELD, ZsrMemory

    b = Booking(3, 5, "S", 12.5, 4.5, 14.0)
    mem = ZsrMemory(7, HELD, b, 100, 12.0, 101, 150.0, 9.5, (b._replace(vehicle_id=4),), frozenset({1, 2}), 0)
    assert unpack_states(pack_states([mem])) == [mem]


def test_zsr_refuses_a_lossy_channel():
    cfg = RunConfig(strategy="zsr", duration_s=10)
    cfg.validate()
    for flat in ({"v2x_loss": 0.1}, {"v2x_latency_ticks": 1}, {"v2x_range_m": 100.0}):
        with pytest.raises(ConfigError, match="zsr needs the ideal V2X channel"):
            cfg.with_params(flat).validate()
    # other strategies are not affected
    RunConfig(strategy="aim", duration_s=10).with_params({"v2x_loss": 0.1}).validate()


def test_zsr_params_are_checked():
    with pytest.raises(ConfigError, match="zsr_listen_ticks"):
        ZsrParams(listen_ticks=2).validate(ModelParams())
    with pytest.raises(ConfigError, match="zsr_tile_m"):
        ZsrParams(tile_m=0.7).validate(ModelParams())
    assert math.isfinite(ZsrParams().max_wait_s)


def platoon_scene(platoon_max: int):
    """Hand-made: vehicle 0 stands at lane 5's line holding a booking (from rest, at 30.0 s);
    vehicle 1 stands right behind it (L + g0 + 0.5 m back), has listened long enough, and knows
    0's booking. What does 1 decide at tick 200 (t = 19.9 s)?"""
    import numpy as np

    from shared.model.perception import Perception
    from shared.model.records import VehicleRecord
    from shared.strategies.zsr.strategy import ZsrMemory, ZsrStrategy

    model = ModelParams()
    world = World(model)
    strategy = ZsrStrategy(world, ZsrParams(platoon_max=platoon_max))
    path = world.path(5, "S")
    s1 = path.s_entry - model.vehicle_length_m - model.standstill_gap_m - 0.5
    view = Perception(
        [VehicleRecord(0, 5, "S", path.s_entry, 0.0, 0.0, 10.0), VehicleRecord(1, 5, "S", s1, 0.0, 0.0, 10.0)], world
    )
    lead = strategy.ledger.booking(0, 5, "S", 30.0, 0.0)
    assert lead is not None
    mem = ZsrMemory(first_tick=100, known=(lead,), next_book_tick=100)
    ego = Ego(1, path, s1, 0.0, 19.9, 200)
    return strategy, lead, strategy.decide(ego, view, [], mem, np.random.default_rng(0)), s1


def test_zsr_platoon_follower_books_right_behind_its_queued_leader():
    strategy, lead, decision, s1 = platoon_scene(platoon_max=4)
    model = strategy.model
    [msg] = decision.messages
    assert msg.receivers == (0,) and msg.kind == "zsr_book"
    body = msg.body
    assert (body.tick, body.lane_in, body.movement) == (200, 5, "S")
    # its plan: approach a stop L + g0 + margin behind 0's front (it creeps the 0.2 m it stands
    # back beyond that), then a_max from rest at its go tick over the 4.8 m to the line
    mem = decision.memory
    gap = model.vehicle_length_m + model.standstill_gap_m + strategy.params.platoon_margin_m
    path = strategy.world.path(5, "S")
    assert mem.phase == "booked" and mem.stop_at_m == pytest.approx(path.s_entry - gap)
    assert (mem.go_s_m, mem.go_speed_mps) == (pytest.approx(mem.stop_at_m, abs=1e-6), 0.0)
    d = path.s_entry - mem.go_s_m
    assert body.arrival_s == pytest.approx((mem.go_tick - 1) * model.dt_s + math.sqrt(2 * d / model.accel_max_mps2))
    # it cannot go before 0 does: its stopping point must stay L + g0 + margin behind 0's all the
    # way through the junction (0 standing until 30.0 s, then on its booked profile) ...
    ego = Ego(1, path, s1, 0.0, 19.9, 200)
    go = (mem.go_s_m, mem.go_speed_mps)
    assert strategy._clear_behind(ego, mem.go_tick, *go, lead, path.s_entry)
    assert not strategy._clear_behind(ego, round(lead.arrival_s / model.dt_s), *go, lead, path.s_entry)
    # ... and its go tick is the first the book allows: going a tick earlier breaks AIM's same-lane
    # rule (eq. 1 when its rear leaves the junction behind 0)
    led = strategy.ledger
    earlier = led.booking(1, 5, "S", body.arrival_s - model.dt_s, body.arrival_speed_mps)
    assert led.conflict(lead, earlier) and strategy._clear_behind(ego, mem.go_tick - 1, *go, lead, path.s_entry)
    # nothing of the crossing lanes in the book: the slot is free as soon as it is clear
    assert body.arrival_s - lead.arrival_s < 3.0


def test_zsr_platoon_bound_of_one_means_heads_only():
    _, _, decision, _ = platoon_scene(platoon_max=1)
    assert decision.messages == () and decision.memory.phase == "idle"


def test_zsr_booking_at_the_line_is_one_every_receiver_takes():
    """A front within 1 nm past its line still counts as before it (``driving.before_line``): its
    booking must say distance 0, not −3e-14, or every receiver would drop it (the body's range)
    while the booker holds it — two vehicles could then hold one slot."""
    import numpy as np

    from shared.model.perception import Perception
    from shared.model.records import VehicleRecord
    from shared.strategies.zsr.bodies import BODIES
    from shared.strategies.zsr.strategy import ZsrMemory, ZsrStrategy

    model = ModelParams()
    world = World(model)
    strategy = ZsrStrategy(world, ZsrParams())
    path = world.path(5, "S")
    s0 = path.s_entry + 2.842170943040401e-14  # as a run produced it: 197 + 1 ulp-ish, still "before"
    view = Perception(
        [VehicleRecord(0, 5, "S", s0, 0.0, 0.0, 10.0), VehicleRecord(1, 3, "S", 100.0, 10.0, 0.0, None)], world
    )
    decision = strategy.decide(Ego(0, path, s0, 0.0, 19.9, 200), view, [], ZsrMemory(), np.random.default_rng(0))
    [msg] = decision.messages
    assert msg.body.distance_m == 0.0
    assert BODIES["zsr_book"].from_wire(msg.body.to_wire()) == msg.body


#: Extracted from ``rowsim run --strategy zsr --rate 700 --seed 4 --duration 1200`` (the sweep cell
#: whose checker found 839 (1S) and 840 (3L) overlapping at 1120.8 s): the 13 vehicles of its
#: demand arriving in 1060 … 1080 s that still reproduce it, renumbered from 0 (828 → 0 … 840 → 12)
#: and shifted by −1060 s (a whole number of ticks); dropping any one of them makes the collision go.
FOLLOWER_SCENE = [
    Arrival(i, lane, mv, t)
    for i, (lane, mv, t) in enumerate(
        [
            (3, "L", 2.014743),
            (1, "R", 3.981251),
            (1, "S", 7.375201),
            (1, "R", 8.532524),
            (5, "L", 8.687592),
            (3, "L", 9.123179),
            (3, "L", 10.100612),
            (7, "R", 10.724719),
            (1, "R", 11.412125),
            (5, "S", 11.61807),
            (1, "L", 12.290241),
            (1, "S", 18.034648),
            (3, "L", 19.255713),
        ]
    )
]


def test_zsr_platoon_follower_gives_up_when_its_leader_does(monkeypatch):
    """Regression (issue 13 sweep, λ = 700, seed 4). Lane 1 queues 3 (R), 8 (R), 10 (L), 11 (S).
    Without the rule, 11 booked at tick 526 as 10's platoon follower, its plan checked clear
    behind 10's booking (line at 56.16 s); 10 then cancelled (tick 538, its guard bound behind 8,
    which had cancelled behind 3) and booked anew for 58.67 s. 11 kept its plan: 10's new booking
    was free of 11's in the book (AIM's same-lane rule looks only inside the junction), but 11's
    approach was not clear behind it any more, and its guard bound once it was committed — it
    crossed at 59.98 s at 6.6 m/s instead of its booked 59.96 s at 7.7 m/s, into the tiles 12 (3L)
    had booked right after its own, and the checker found them overlapping from 60.8 s.
    With it, a follower cancels the tick it hears its leader's cancel or new booking (here 8 at
    tick 499, the tick after 3's cancel of 498), every vehicle crosses its line at the very time
    it booked, and the scene is safe (``play`` asserts it).
    The chain starts with 3's guard binding behind a vehicle of another lane on its outbound lane,
    which the guard-aware merge rule (``ZsrGrid``) no longer books: the scene then has no cancel
    at all. So it is played under AIM's merge rule alone (``ReservationGrid``), as it was
    extracted: the follower rule must hold whatever makes a leader cancel."""
    monkeypatch.setattr(zsr_ledger, "ZsrGrid", ReservationGrid)
    rec, _, log = play(FOLLOWER_SCENE)
    cancels = [(tick, sender) for tick, sender, kind, _, _ in log if kind == "zsr_cancel"]
    assert (498, 3) in cancels and (499, 8) in cancels
    last: dict[int, float] = {}
    for _, sender, kind, _, body in log:
        if kind == "zsr_book":
            last[sender] = body[2]  # (tick, distance, T, v, lane, movement)
        elif kind == "zsr_cancel":
            last.pop(sender)
    assert sorted(last) == list(range(13))  # every vehicle crossed on a booking it kept
    for vid, arrival_s in last.items():
        assert rec.vehicles[vid].enter_junction_s == pytest.approx(arrival_s, abs=1e-3)


#: Extracted from ``rowsim run --strategy zsr --rate 700 --seed 4 --duration 1200``: the 9 vehicles
#: of its demand arriving in 30 … 47 s (34, 35, 38, 39, 40, 41, 43, 45, 46, renumbered 0 … 8) that
#: still make 40 (here 4, 1L) brake off its booked profile, shifted by −30 s (a whole number of ticks).
MERGE_SCENE = [
    Arrival(i, lane, mv, t)
    for i, (lane, mv, t) in enumerate(
        [
            (5, "L", 7.219038),
            (1, "L", 9.268958),
            (1, "L", 10.342569),
            (3, "R", 10.927973),
            (1, "L", 11.991119),
            (5, "S", 13.244684),
            (7, "L", 13.920489),
            (1, "L", 15.970716),
            (7, "S", 16.616538),
        ]
    )
]


@pytest.mark.parametrize("guarded", [True, False])
def test_zsr_merge_rule_keeps_the_guard_free(monkeypatch, guarded):
    """Regression (λ = 700, seed 4: 38 off-profile ticks on 27 vehicles). 8 (7S) and 4 (1L) both
    go to outbound lane 1; AIM's merge rule kept g0 between them only from the moment 4's front
    reached the outbound lane, while 4's guard sees 8 as soon as 8's front is on it, along 4's path
    (its arc still ~4 m long): at 59.3 s, committed and 0.745 m behind 8's rear by that measure, its
    guard braked it at −21 m/s² inside the junction, behind its own tiles. With the guard in the
    merge rule (``ZsrGrid``) no held vehicle is braked below its profile (``zsr_off_profile_ticks``
    = 0); with AIM's rule alone (``ReservationGrid``, patched in) the same scene shows it."""
    if not guarded:
        monkeypatch.setattr(zsr_ledger, "ZsrGrid", ReservationGrid)
    rec, _, _ = play(MERGE_SCENE)
    off = rec.notes.get(OFF_PROFILE, 0)
    assert off == 0 if guarded else off > 0
