"""The pure core of AIM (issue 12): tiles from the footprints, FCFS reservations, the lane rules.

Golden values are worked out by hand in the tests' docstrings from the geometry of docs/model.md:
junction |x|, |y| <= 3 m, 1 m tiles (6 × 6, row 0 north, column 0 west), body 3.5 × 1.8 m inflated
by 0.25 m to 4.0 × 2.3 m, straight limit 10 m/s, a_max 2 m/s².
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from shared.model.conflicts import conflict_table
from shared.model.geometry import INBOUND_LANES, MOVEMENTS, footprint_corners, rectangles_overlap
from shared.model.kinematics import earliest_arrival_s
from shared.model.params import ConfigError, ModelParams
from shared.strategies.aim.params import AimParams
from shared.strategies.reservations import Reason, Request, ReservationGrid, min_gap
from shared.strategies.tiles import TileGrid
from shared.strategies.trajectory import Profile

P = ModelParams()
NO_TIME_BUFFERS = dict(internal_time_buffer_s=0.0, edge_time_buffer_s=0.0)
SAMPLE = AimParams().sample_m  # tile intervals are rounded outward by one sample: 1 cm, 1 ms at 10 m/s


@pytest.fixture(scope="module")
def tiles(world) -> TileGrid:
    return TileGrid(P, AimParams(), world)


@pytest.fixture
def make(world):
    """A fresh manager over the shared World (building one takes a second, its tiles 25 ms)."""

    def build(**aim) -> ReservationGrid:
        return ReservationGrid(P, AimParams(**aim), world=world)

    return build


def req(vid, lane, mv, arrival, speed, now=0.0) -> Request:
    return Request(vid, lane, mv, arrival, speed, now)


def tile_at(x: float, y: float) -> int:
    """Index of the 1 m tile containing (x, y)."""
    return int(3 - y) * 6 + int(x + 3)


# --- the tiling -------------------------------------------------------------------------------
def test_the_junction_is_six_by_six_tiles_with_an_outer_ring_of_edge_tiles(tiles):
    assert tiles.n == 6 and len(tiles.tiles) == 36
    assert sum(t.edge for t in tiles.tiles) == 20  # 36 - the 4 × 4 inside
    nw = tiles.tiles[0]
    assert (nw.x_min, nw.x_max, nw.y_min, nw.y_max, nw.edge) == (-3.0, -2.0, 2.0, 3.0, True)
    assert not tiles.tiles[tile_at(0.5, 0.5)].edge and tiles.tiles[tile_at(2.5, 0.5)].edge


def test_tile_counts_follow_from_the_footprints(world):
    """What the footprints give (the same for every lane, the grid being symmetric):

    * straight: 18 tiles, a corridor three columns wide over all six rows. Not two: the body,
      1.8 m wide on a centreline 1.5 m off the axis, spans x in [0.6, 2.4] — already over three
      1 m columns without the buffer; inflated, [0.35, 2.65].
    * right turn: 13 tiles (9 without the buffer): its inflated rear corner swings out to
      x = 3 − √(2.65² + 2²) = −0.32 m, across the axis into the opposite half.
    * left turn: 27 tiles (25 without the buffer), three quarters of the junction.
    """
    counts = {"S": 18, "R": 13, "L": 27}
    bare = TileGrid(P, AimParams(static_buffer_m=0.0), world)
    inflated = TileGrid(P, AimParams(), world)
    for lane in INBOUND_LANES:
        for mv in MOVEMENTS:
            assert len(inflated.uses(lane, mv)) == counts[mv]
            assert len(bare.uses(lane, mv)) == {"S": 18, "R": 9, "L": 25}[mv]
    assert {u.tile for u in inflated.uses(5, "S")} == {r * 6 + c for r in range(6) for c in (3, 4, 5)}
    # the right turn from the south reaches the column x in [-1, 0] with its buffer only
    assert tile_at(-0.5, -2.5) in {u.tile for u in inflated.uses(5, "R")}
    assert all(tiles_x >= 0.0 for tiles_x in (bare.tiles[u.tile].x_min for u in bare.uses(5, "R")))


def test_straight_tile_intervals_by_hand(tiles):
    """Lane 7 straight (eastbound, y = −1.5): the inflated front is at x = −3 + d + 0.25 and the
    inflated rear at x = −3 + d − 3.75 for a front d past the line, so the tile column starting at
    x0 is used for d in (x0 + 2.75, x0 + 7.75); the rows are y in [−3, 0] (inflated body y in
    [−2.65, −0.35]). Edge tiles get 0.25 s, internal ones 0.1 s."""
    uses = {u.tile: u for u in tiles.uses(7, "S")}
    assert set(uses) == {r * 6 + c for r in (3, 4, 5) for c in range(6)}
    for r in (3, 4, 5):
        for c in range(6):
            u = uses[r * 6 + c]
            x0 = -3.0 + c
            assert u.d_in_m == pytest.approx(x0 + 2.75, abs=SAMPLE + 1e-9)
            assert u.d_out_m == pytest.approx(x0 + 7.75, abs=SAMPLE + 1e-9)
            assert u.time_buffer_s == (0.25 if r == 5 or c in (0, 5) else 0.1)
    # and in time, at the limit from the line at T = 1: the tile of x in [0, 1] x y in [-1, 0]
    occ = {t.tile: t for t in tiles.occupancy(7, "S", 1.0, 10.0)}[tile_at(0.5, -0.5)]
    assert occ.t_in == pytest.approx(1.0 + 2.75 / 10 - 0.1, abs=1e-3)
    assert occ.t_out == pytest.approx(1.0 + 7.75 / 10 + 0.1, abs=1e-3)
    # the first column is touched 0.25 m before the line: booked from T (less its buffer) on
    first = {t.tile: t for t in tiles.occupancy(7, "S", 1.0, 10.0)}[tile_at(-2.5, -1.5)]
    assert first.t_in == pytest.approx(1.0 - 0.25)


def test_profile_matches_the_model_kinematics():
    prof = Profile(arrival_s=4.0, arrival_speed_mps=3.0, v_lim_mps=10.0, accel_mps2=2.0)
    for d in (0.0, 1.0, 5.0, 20.75, 30.0, 80.0):
        t = prof.time_at(d)
        assert t == pytest.approx(4.0 + earliest_arrival_s(d, 3.0, 10.0, 2.0))
        assert prof.distance_at(t) == pytest.approx(d)
    assert prof.speed_at(4.0 + 3.5) == pytest.approx(10.0) and prof.speed_at(5.0) == pytest.approx(5.0)
    assert prof.accel_profile(12.0) == ((2.0, 3.5), (0.0, 4.5))


# --- first come, first served ----------------------------------------------------------------
def test_crossing_straights_at_the_same_time_first_served_wins(make):
    grid = make()
    first, second = grid.serve([req(2, 3, "S", 2.0, 10.0), req(1, 5, "S", 2.0, 10.0)])
    assert first.request.vehicle_id == 1 and first.confirmed
    assert first.reservation.accel_profile == ((0.0, pytest.approx(first.reservation.clear_s - 2.0)),)
    assert not second.confirmed and second.reason is Reason.TILE_CONFLICT and second.blocking_vehicle == 1


def test_crossing_straights_three_seconds_apart_are_both_confirmed(make):
    grid = make()
    assert grid.request(1, 5, "S", 2.0, 10.0, now_s=0.0) is not None
    assert grid.request(2, 3, "S", 5.0, 10.0, now_s=0.0) is not None
    grid = make()  # and the other way round
    assert grid.request(1, 3, "S", 2.0, 10.0, now_s=0.0) is not None
    assert grid.request(2, 5, "S", 5.0, 10.0, now_s=0.0) is not None


def test_right_turn_and_opposite_straight(make):
    """Lane 5 right and lane 1 straight at the same time. Their real bodies never touch (the
    footprint conflict table has no such pair; the turner's rear corner stays at x >= +0.03 m,
    the straight's side at x = −0.6 m). But with AIM4's 0.25 m static buffer the turner's
    inflated rear corner swings to x = −0.32 m, into the tiles of x in [−1, 0] that the opposite
    straight uses (its inflated side at x = −0.35 m), while it is there: at 1 m granularity the
    tiles see a conflict the bodies do not have, and the second is rejected. Without the static
    buffer the turner stays in x >= 0 and both are confirmed."""
    assert ((5, "R"), (1, "S")) not in conflict_table(P)
    grid = make()
    assert grid.request(1, 5, "R", 2.0, 5.0, now_s=0.0) is not None
    assert grid.request(2, 1, "S", 2.0, 10.0, now_s=0.0) is None
    grid = make(static_buffer_m=0.0)
    assert grid.request(1, 5, "R", 2.0, 5.0, now_s=0.0) is not None
    assert grid.request(2, 1, "S", 2.0, 10.0, now_s=0.0) is not None


def test_a_released_reservation_frees_its_tiles(make):
    grid = make()
    assert grid.request(1, 5, "S", 2.0, 10.0, now_s=0.0) is not None
    assert grid.request(2, 3, "S", 2.0, 10.0, now_s=0.0) is None
    assert grid.release(1) and not grid.release(1)
    assert all(not grid.booked(t.index) for t in grid.grid.tiles)
    assert grid.request(2, 3, "S", 2.0, 10.0, now_s=0.5) is not None  # after its retry interval


def test_serving_is_independent_of_delivery_order(make):
    batch = [
        req(vid, lane, mv, 3.0 + 0.4 * (vid % 3), min(speed, P.speed_limit_mps(mv)), now=round(0.1 * (vid // 4), 1))
        for vid, (lane, mv, speed) in enumerate(
            [(ln, m, s) for ln in INBOUND_LANES for m, s in (("S", 10.0), ("L", 4.0), ("R", 5.0))], start=1
        )
    ]
    reference = [(d.request.vehicle_id, d.reason) for d in make().serve(batch)]
    assert [v for v, _ in reference] == sorted(v for v, _ in reference)  # by (tick, id): ticks rise with id here
    assert {r for _, r in reference} >= {Reason.CONFIRMED, Reason.TILE_CONFLICT}
    rng = random.Random(12)
    for _ in range(5):
        shuffled = batch[:]
        rng.shuffle(shuffled)
        grid = make()
        assert [(d.request.vehicle_id, d.reason) for d in grid.serve(shuffled)] == reference
    # a later tick is served after an earlier one whatever the ids
    late, early = req(1, 5, "S", 3.0, 10.0, now=0.2), req(9, 3, "S", 3.0, 10.0, now=0.1)
    assert [d.request.vehicle_id for d in make().serve([late, early])] == [9, 1]


def test_time_buffers_are_honoured(make):
    """Two straights at 10 m/s, lane 7 (eastbound, y = −1.5) and lane 5 (northbound, x = +1.5),
    the second ΔT after the first. Shared tiles: columns x0 in {0, 1, 2} × rows y0 in {−3, −2, −1}.
    Lane 7 holds the tile (x0, y0) for d in (x0 + 2.75, x0 + 7.75), lane 5 for d in
    (y0 + 2.75, y0 + 7.75), d = 10 m/s × (t − T), the part short of the line booked from T.

    * lane 7 first: the binding tile is the south-east corner (x0 = 2, y0 = −3, an edge tile):
      lane 7's inflated rear leaves it at 0.975 s, lane 5 is on it from its T; so
      ΔT > 0.975 + 2 × 0.25 = 1.475 s (0.975 s without time buffers);
    * lane 5 first: lane 5 leaves the tile (0, −1) at d = 6.75, lane 7 enters it at d = 2.75, 0.4 s
      apart; with buffers the edge tiles (2, −1) and (0, −3) give 0.2 + 0.5 = 0.7 s, the internal
      one 0.4 + 0.2 = 0.6 s, so ΔT > 0.7 s (0.4 s without time buffers).

    Tested 10 ms on either side (the tables are exact to 1 ms at 10 m/s)."""
    cases = [((7, 5), 1.475, {}), ((5, 7), 0.7, {}), ((7, 5), 0.975, NO_TIME_BUFFERS), ((5, 7), 0.4, NO_TIME_BUFFERS)]
    for (a, b), threshold, aim in cases:
        for delta, ok in ((threshold - 0.01, False), (threshold + 0.01, True)):
            grid = make(**aim)
            assert grid.request(1, a, "S", 2.0, 10.0, now_s=0.0) is not None
            decision = grid.submit(req(2, b, "S", 2.0 + delta, 10.0))
            assert decision.confirmed is ok, (a, b, delta)
            if not ok:
                assert decision.reason is Reason.TILE_CONFLICT


@pytest.mark.parametrize(
    "request_, reason",
    [
        (req(1, 5, "S", 2.0, 10.5), Reason.SPEED_ABOVE_LIMIT),
        (req(1, 5, "L", 2.0, 6.0), Reason.SPEED_ABOVE_LIMIT),  # turning: 5 m/s
        (req(1, 5, "S", 2.0, -0.1), Reason.NEGATIVE_SPEED),
        (req(1, 5, "S", math.nan, 5.0), Reason.NOT_FINITE),
        (req(1, 5, "S", 2.0, math.inf), Reason.NOT_FINITE),
        (req(1, 5, "S", 2.0, 5.0, now=math.nan), Reason.NOT_FINITE),
        (req(1, 5, "S", 0.9, 5.0, now=1.0), Reason.ARRIVAL_IN_PAST),
        (req(1, 2, "S", 2.0, 5.0), Reason.UNKNOWN_PATH),  # an outbound lane
        (req(1, 5, "U", 2.0, 5.0), Reason.UNKNOWN_PATH),
    ],
)
def test_senseless_requests_are_rejected_with_a_reason(make, request_, reason):
    grid = make()
    decision = grid.submit(request_)
    assert decision.reason is reason and decision.reservation is None
    assert grid.reservations() == ()


def test_limits_themselves_are_accepted(make):
    grid = make()
    assert grid.submit(req(1, 5, "S", 1.0, 10.0, now=1.0)).confirmed  # at the limit, arriving now
    assert grid.submit(req(2, 5, "R", 30.0, 0.0, now=1.0)).confirmed  # from rest


def test_a_rejected_vehicle_waits_the_retry_interval(make):
    grid = make()
    grid.request(1, 5, "S", 2.0, 10.0, now_s=0.0)
    assert grid.submit(req(2, 3, "S", 2.0, 10.0, now=0.0)).reason is Reason.TILE_CONFLICT
    assert grid.submit(req(2, 3, "S", 5.0, 10.0, now=0.3)).reason is Reason.RETRY_TOO_SOON
    assert grid.submit(req(2, 3, "S", 5.0, 10.0, now=0.5)).confirmed  # 0.5 s after its rejection


def test_a_new_request_of_a_holder_is_a_change(make):
    grid = make()
    old = grid.request(1, 5, "S", 2.0, 10.0, now_s=0.0)
    assert grid.request(2, 3, "S", 4.0, 10.0, now_s=0.0) is not None
    # a change that collides with vehicle 2 is rejected and the old reservation stands
    assert grid.submit(req(1, 5, "S", 4.0, 10.0, now=0.1)).blocking_vehicle == 2
    assert grid.reservation(1) == old
    # a change that fits replaces it (not blocked by its own old booking)
    new = grid.request(1, 5, "S", 2.1, 10.0, now_s=0.6)
    assert new is not None and grid.reservation(1) == new
    assert sum(1 for t in grid.grid.tiles for b in grid.booked(t.index) if b[2] == 1) == len(new.tiles) == 18


def test_expire_drops_only_what_is_past(make):
    grid = make()
    r = grid.request(1, 5, "S", 2.0, 10.0, now_s=0.0)
    first_out = min(t.t_out for t in r.tiles)
    assert grid.expire(first_out - 1e-6) == 0
    # the first intervals to end: the second row's two internal tiles (0.575 s + 0.1 s after T),
    # before the entry row's edge tiles (0.475 s + 0.25 s)
    assert grid.expire(first_out + 1e-6) == 2 and first_out == pytest.approx(2.0 + 0.575 + 0.1)
    assert grid.reservation(1) is not None
    grid.expire(max(t.t_out for t in r.tiles) + 1e-6)
    assert grid.reservation(1) is None and all(not grid.booked(t.index) for t in grid.grid.tiles)


# --- vehicles that follow one another ----------------------------------------------------------
def test_same_lane_follower_tiles_keep_g0_with_buffers_the_rule_without(make):
    """Lane 5 straight, a leader crossing the line from rest at T = 0 and a follower at 10 m/s.

    With AIM4's buffers the tiles keep them apart by far more than g0: the follower may cross
    from 3.15 s, when its body never comes closer than 3.8 m (a scan over movements and speeds
    found 3.68 m at worst); what binds after that is eq. 1 when the follower leaves the junction
    (``handover_gap``), confirmed from 3.975 s. Without buffers the tiles let it cross at 2.6 s
    and drive into the leader after its front has left the tiled square (gap −0.5 m): the
    explicit rule rejects that as ``lane_gap``."""
    grid = make()
    lead = grid.request(1, 5, "S", 0.0, 0.0, now_s=0.0)
    assert grid.check(req(2, 5, "S", 3.10, 10.0)).reason is Reason.TILE_CONFLICT
    assert grid.check(req(2, 5, "S", 3.15, 10.0)).reason is Reason.HANDOVER_GAP
    follower = grid.grid.profile("S", 3.15, 10.0)
    rear_out = follower.time_at(grid.grid.rear_out_m[(5, "S")])
    assert min_gap(lead.profile, 0.0, follower, 0.0, P.vehicle_length_m, 3.15, rear_out) > 3.5
    assert not grid.check(req(2, 5, "S", 3.95, 10.0)).confirmed and grid.check(req(2, 5, "S", 4.0, 10.0)).confirmed

    bare = make(static_buffer_m=0.0, **NO_TIME_BUFFERS)
    lead = bare.request(1, 5, "S", 0.0, 0.0, now_s=0.0)
    decision = bare.check(req(2, 5, "S", 2.6, 10.0))
    assert decision.reason is Reason.LANE_GAP and decision.blocking_vehicle == 1
    follower = bare.grid.profile("S", 2.6, 10.0)
    rear_out = follower.time_at(bare.grid.rear_out_m[(5, "S")])
    assert min_gap(lead.profile, 0.0, follower, 0.0, P.vehicle_length_m, 2.6, rear_out) < 0.0


def test_with_aim4_buffers_the_tiles_alone_keep_same_lane_bodies_apart(make, world):
    """Lane 5: for every pair of movements and arrival speeds 0 or the limit, the follower's
    earliest arrival (0.02 s steps) that the tiles let through keeps it more than 3.5 m behind
    its leader for as long as the same-lane rule looks (``manager`` docstring: 3.68 m at worst
    in a finer scan) — the g0 rule never binds there."""
    worst = math.inf
    for ma in MOVEMENTS:
        for mb in MOVEMENTS:
            for va in (0.0, P.speed_limit_mps(ma)):
                for vb in (0.0, P.speed_limit_mps(mb)):
                    grid = make()
                    lead = grid.request(1, 5, ma, 0.0, va, now_s=0.0).profile
                    t = next(
                        k * 0.02
                        for k in range(300)
                        if grid.check(req(2, 5, mb, k * 0.02, vb)).reason is not Reason.TILE_CONFLICT
                    )
                    follower = grid.grid.profile(mb, t, vb)
                    end = follower.time_at(grid.grid.rear_out_m[(5, mb)])
                    div = world.divergence(5, ma, mb)
                    if math.isfinite(div):
                        end = min(end, lead.time_at(div - world.path(5, ma).s_entry))
                    if end >= t:
                        worst = min(worst, min_gap(lead, 0.0, follower, 0.0, P.vehicle_length_m, t, end))
    assert 3.5 < worst < math.inf


def test_same_lane_arrivals_in_either_order_and_at_the_same_time(make):
    grid = make()
    assert grid.request(2, 5, "S", 6.0, 10.0, now_s=0.0) is not None  # the one behind asked first
    assert grid.submit(req(1, 5, "S", 6.0, 10.0)).reason in (Reason.TILE_CONFLICT, Reason.LANE_GAP)
    assert grid.submit(req(3, 5, "S", 4.0, 10.0)).confirmed  # ahead of it by 2 s: 20 m, eq. 1 needs 11 m


def test_a_merge_hands_over_to_car_following(make, world):
    """Lane 7 right (5 m/s) and lane 1 straight (10 m/s) both end on lane 6 (to the south). The
    straight one, behind, must be at least eq. 1's distance behind the turner when its rear leaves
    the junction: 10·1 + 10²/12 − 5²/12 + 1 = 17.25 m, far more than the tiles ask for."""
    assert world.path(7, "R").lane_out == world.path(1, "S").lane_out == 6
    grid = make()
    assert grid.request(1, 7, "R", 2.0, 5.0, now_s=0.0) is not None
    reasons = {}
    for k in range(60):
        t = 2.0 + 0.1 * k
        reasons.setdefault(grid.check(req(2, 1, "S", t, 10.0)).reason, t)
    assert reasons[Reason.TILE_CONFLICT] < reasons[Reason.HANDOVER_GAP] < reasons[Reason.CONFIRMED]
    t_ok = reasons[Reason.CONFIRMED]
    turner, straight = grid.reservation(1).profile, grid.grid.profile("S", t_ok, 10.0)
    j_r, j_s = world.path(7, "R").junction_length, world.path(1, "S").junction_length
    out = straight.time_at(grid.grid.rear_out_m[(1, "S")])
    gap = (turner.distance_at(out) - j_r) - P.vehicle_length_m - (straight.distance_at(out) - j_s)
    assert gap >= 17.25 - 1e-6


# --- safety: confirmed crossings never bring real bodies together -------------------------------
def bodies(world, lane, mv, prof: Profile, t: np.ndarray) -> np.ndarray:
    path = world.path(lane, mv)
    d = np.array([prof.distance_at(x) if x >= prof.arrival_s else -1e3 for x in t])
    x, y, h = path.body_pose(path.s_entry + d)
    return footprint_corners(x, y, h, P.vehicle_length_m, P.vehicle_width_m)


def test_confirmed_crossings_of_different_lanes_never_overlap(make, world):
    """200 random pairs of requests from different lanes: whenever both are confirmed, the real
    bodies, moved along their reserved profiles every 5 ms, never overlap (before its arrival a
    vehicle is parked far back on its lane)."""
    rng = random.Random(7)
    moves = [(lane, mv) for lane in INBOUND_LANES for mv in MOVEMENTS]
    both = 0
    for _ in range(200):
        (la, ma), (lb, mb) = rng.sample(moves, 2)
        if la == lb:
            continue
        grid = make()
        ra = grid.request(1, la, ma, 1.0, rng.uniform(0, P.speed_limit_mps(ma)), now_s=0.0)
        rb = grid.request(2, lb, mb, 1.0 + rng.uniform(0.0, 2.5), rng.uniform(0, P.speed_limit_mps(mb)), now_s=0.0)
        if ra is None or rb is None:
            continue
        both += 1
        t = np.arange(min(ra.arrival_s, rb.arrival_s), max(ra.clear_s, rb.clear_s), 0.005)
        hit = rectangles_overlap(bodies(world, la, ma, ra.profile, t), bodies(world, lb, mb, rb.profile, t))
        assert not hit.any(), ((la, ma), (lb, mb), ra.arrival_s, rb.arrival_s)
    assert both > 50


# --- parameters -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "bad",
    [
        dict(tile_m=0.0),
        dict(tile_m=0.7),  # 6 m is not a whole number of 0.7 m tiles
        dict(static_buffer_m=-0.1),
        dict(edge_time_buffer_s=-1.0),
        dict(retry_interval_s=0.0),
        dict(retry_interval_s=0.05),  # less than a tick
        dict(request_horizon_m=500.0),  # longer than the inbound lane
        dict(sample_m=0.5),
        dict(internal_time_buffer_s=math.nan),
        dict(tile_m=True),
    ],
)
def test_out_of_range_parameters_are_refused(bad):
    with pytest.raises(ConfigError):
        AimParams(**bad).validate(P)


def test_defaults_are_aim4s():
    aim = AimParams().validate(P)
    assert (aim.tile_m, aim.static_buffer_m) == (1.0, 0.25)
    assert (aim.internal_time_buffer_s, aim.edge_time_buffer_s) == (0.1, 0.25)
    assert aim.grid_size(P) == 6 and AimParams(tile_m=0.5).validate(P).grid_size(P) == 12
