"""The safety checker catches what it must, from states alone (SPEC §8)."""

import numpy as np
import pytest

from rowsim.inprocess import run_inprocess
from shared import strategies
from shared.config import RunConfig
from shared.model.geometry import World, body_corners, corners_overlap
from shared.model.params import ModelParams
from shared.model.records import VehicleRecord as R
from shared.results.safety import (
    ALL_PAIRS_BELOW,
    LANE_CLEARANCE_M,
    TOL,
    SafetyChecker,
    close_pairs,
    lanes_keep_bodies_apart,
)
from shared.strategies import Decision
from shared.strategies.registry import NoParams, StrategySpec


def test_clean_states_pass(world):
    c = SafetyChecker(world)
    c.check(0.1, [R(1, 5, "S", 100.0, 10.0, 0.0, None), R(2, 3, "S", 100.0, 10.0, 0.0, None)])
    c.check(0.2, [R(1, 5, "S", 101.0, 10.0, 0.0, None), R(2, 3, "S", 101.0, 10.0, 0.0, None)])
    assert c.safe and c.ticks_checked == 2


def test_collision_in_the_junction(world):
    c = SafetyChecker(world)
    # N straight with its front at y = 0.5 (body -2.4 <= x <= -0.6, 0.5 <= y <= 4) and E straight
    # with its front at x = -2.5 (body -2.5 <= x <= 1, 0.6 <= y <= 2.4): the bodies overlap
    c.check(1.0, [R(1, 1, "S", 199.5, 5.0, 0.0, None), R(2, 3, "S", 202.5, 5.0, 0.0, None)])
    assert not c.safe and c.counts["collision"] == 1
    assert c.violations[0].vehicles == (1, 2)


def test_rear_end_and_short_gap(world):
    c = SafetyChecker(world)
    c.check(1.0, [R(1, 5, "S", 50.0, 0.0, 0.0, None), R(2, 5, "S", 53.0, 0.0, 0.0, None)])
    assert c.counts["collision"] == 1  # 3 m apart, front to front: 0.5 m overlap
    c2 = SafetyChecker(world)
    c2.check(1.0, [R(1, 5, "S", 50.0, 0.0, 0.0, None), R(2, 5, "S", 54.0, 0.0, 0.0, None)])
    assert c2.counts == {"gap": 1}  # 0.5 m apart: no overlap, but below g0 = 1 m
    c3 = SafetyChecker(world)
    c3.check(1.0, [R(1, 5, "S", 250.0, 10.0, 0.0, None), R(2, 3, "L", 250.0 + 4.4, 5.0, 0.0, None)])
    assert c3.safe  # different outbound lanes (lane 2 and lane 6): no gap relation


def test_speed_acceleration_and_motion_bounds(world):
    c = SafetyChecker(world)
    c.check(0.1, [R(1, 5, "L", 10.0, 5.5, 0.0, None)])  # turning limit is 5 m/s
    assert c.counts["speed"] == 1
    c = SafetyChecker(world)
    c.check(0.1, [R(1, 5, "S", 10.0, 10.0, 0.0, None)])
    c.check(0.2, [R(1, 5, "S", 10.9, 9.0, -10.0, None)])  # -10 m/s² braking
    assert c.counts["accel"] == 1
    c = SafetyChecker(world)
    c.check(0.1, [R(1, 5, "S", 10.0, 5.0, 0.0, None)])
    c.check(0.2, [R(1, 5, "S", 12.0, 5.0, 0.0, None)])  # 2 m in 0.1 s at 5 m/s: a teleport
    c.check(0.3, [R(1, 5, "S", 11.0, 5.0, 0.0, None)])  # backwards
    assert c.counts["motion"] == 2


def test_each_vehicle_is_compared_with_its_own_record_whatever_the_order(world):
    """Ticks listed in id order (the walk along the tick before), shuffled, with a vehicle listed
    twice (its last record counts) or with vehicles gone and new: the same violations as checking
    each vehicle against its record of the tick before, by id."""
    rng = np.random.default_rng(3)

    def tick(k):  # vehicles k .. k + 5 at 10 m/s, on lane 5, 10 m apart; 3 brakes too hard at tick 2
        rows = []
        for vid in range(k, k + 6):
            v = 9.0 if (vid == 3 and k == 2) else 10.0
            rows.append(R(vid, 5, "S", 300.0 - 10.0 * vid + k * 1.0, v, 0.0, None))
        return rows

    def by_id_rule(ticks):
        counts, prev = {}, {}
        for rows in ticks:
            for r in rows:
                b = prev.get(r.vehicle_id)
                if b is not None and not (-6 - 1e-6 <= (r.speed_mps - b.speed_mps) / 0.1 <= 2.0 + 1e-6):
                    counts["accel"] = counts.get("accel", 0) + 1
            prev = {r.vehicle_id: r for r in rows}
        return counts

    seen = {}
    for variant in range(8):
        ticks = [tick(k) for k in range(1, 5)]
        if variant % 2:
            for rows in ticks:
                rng.shuffle(rows)
        if variant >= 4:  # vehicle 3 listed twice at tick 2, its second record the one that braked
            ticks[1].append(ticks[1][[r.vehicle_id for r in ticks[1]].index(3)])
            ticks[1][[r.vehicle_id for r in ticks[1]].index(3)] = R(3, 5, "S", 272.0, 10.0, 0.0, None)
        c = SafetyChecker(world)
        for k, rows in enumerate(ticks, start=1):
            c.check(0.1 * k, rows)
        assert c.counts["accel"] == by_id_rule(ticks)["accel"] == 2, variant  # into tick 2, and out of it
        # in order or not, the same verdict (a vehicle listed twice also overlaps itself)
        assert seen.setdefault(variant >= 4, dict(c.counts)) == dict(c.counts), variant


class Reckless:
    """A strategy that ignores everyone: full throttle, no car following, no right of way."""

    name = "reckless"

    def __init__(self, world, params):
        pass

    def decide(self, ego, view, inbox, memory, rng=None):
        return Decision(accel_mps2=2.0)


def test_planted_collision_in_a_full_run_is_caught(monkeypatch):
    monkeypatch.setitem(
        strategies.REGISTRY, "reckless", StrategySpec("reckless", Reckless, NoParams, "ignores everyone")
    )
    cfg = RunConfig(strategy="reckless", rate_veh_per_lane_h=600, duration_s=120, seed=3, agents=1, max_drain_s=60)
    rec = run_inprocess(cfg)
    verdict = rec.safety
    assert not verdict["safe"]
    assert verdict["violations"].get("collision", 0) > 0
    # the same demand under RSS is clean
    rss = run_inprocess(
        RunConfig(strategy="rss", rate_veh_per_lane_h=600, duration_s=120, seed=3, agents=1, max_drain_s=60)
    )
    assert rss.safe


def _close_pairs_by_matrix(xs, ys, reach):
    """The rule close_pairs replaces: the distance matrix's pairs below reach², row-major, i < j."""
    x, y = np.array(xs), np.array(ys)
    d2 = (x[:, None] - x[None, :]) ** 2 + (y[:, None] - y[None, :]) ** 2
    i, j = np.nonzero(d2 < reach * reach)
    upper = i < j
    return list(zip(i[upper].tolist(), j[upper].tolist()))


def test_close_pairs_are_the_distance_matrix_pairs():
    """On random scenes — a lane of queued cars at one x, queues on the four arms and cars in the
    junction, exact duplicates, points exactly the reach apart — both the all-pairs test (few
    points) and the sweeps (many) find the matrix's pairs, in its order."""
    rng = np.random.default_rng(7)
    reach = float(np.hypot(3.5, 1.8))
    sizes = set()
    for trial in range(600):
        n = int(rng.integers(0, 70))
        sizes.add(n < ALL_PAIRS_BELOW)
        xs = rng.uniform(-30, 30, n).tolist()
        ys = rng.uniform(-30, 30, n).tolist()
        if trial % 3 == 0 and n:  # a lane: one x, a queue of cars a little less to a little more than the reach apart
            xs = [1.5] * n
            ys = np.cumsum(rng.uniform(reach - 0.5, reach + 1.0, n)).tolist()
        if trial % 4 == 1 and n:  # queues on the four arms, and a few in the junction: both sweeps and between
            arm = rng.integers(0, 5, n)
            along = rng.choice([-1.0, 1.0], n) * np.cumsum(rng.uniform(reach - 1.0, reach + 1.0, n)) % 80.0
            lane = rng.choice([-1.75, 1.75], n)
            xs = np.where(arm == 0, lane, np.where(arm == 1, along, rng.uniform(-8, 8, n))).tolist()
            ys = np.where(arm == 0, along, np.where(arm == 1, lane, rng.uniform(-8, 8, n))).tolist()
            if n > 3:  # on the diagonal |x| = |y|, where the arms meet
                xs[3], ys[3] = ys[2], ys[2]
        if trial % 5 == 0 and n > 2:  # a duplicate, and a point exactly the reach away in x
            xs[1], ys[1] = xs[0], ys[0]
            xs[2], ys[2] = xs[0] + reach, ys[0]
        assert close_pairs(xs, ys, reach) == _close_pairs_by_matrix(xs, ys, reach)
    assert sizes == {True, False}  # both ways were tried


def _bodies_wholly_on_lanes(world, rng, per_path=6):
    """(lane, path, front, corners) of bodies wholly on the inbound and on the outbound lane of
    every path: at random positions and at both ends of each straight the checker counts as the
    lane's."""
    p = world.params
    L, W = p.vehicle_length_m, p.vehicle_width_m
    out = []
    for path in world.paths.values():
        inbound = [path.s_entry, L, *rng.uniform(L, path.s_entry, per_path)]
        outbound = [path.s_exit + L, path.length, *rng.uniform(path.s_exit + L, path.length, per_path)]
        for lane, fronts in ((path.lane_in, inbound), (path.lane_out, outbound)):
            for s in fronts:
                x, y, h = path.pose_at(float(s) - L / 2)
                out.append((lane, path, float(s), body_corners(x, y, h, L, W)))
    return out


def _params(lane_m, width_m):
    """A valid geometry with the junction as wide as the two lanes (SPEC §1), its arcs tangent."""
    return ModelParams(
        lane_width_m=lane_m,
        junction_half_m=lane_m,
        left_turn_radius_m=1.5 * lane_m,
        right_turn_radius_m=lane_m / 2,
        vehicle_width_m=width_m,
    ).validate()


@pytest.mark.parametrize("lane_m, width_m", [(3.0, 1.8), (4.0, 2.5), (2.5, 0.5), (2.0, 1.9)])
def test_bodies_on_different_lanes_are_apart_where_the_checker_counts_on_it(lane_m, width_m):
    """Where lanes_keep_bodies_apart holds, the footprints of any two bodies wholly on different
    lanes, from the paths' own poses, are at least the clearance apart (so the overlap test of
    such a pair, which the checker leaves out, could only say no)."""
    params = _params(lane_m, width_m) if (lane_m, width_m) != (3.0, 1.8) else ModelParams()
    assert lanes_keep_bodies_apart(params.lane_width_m, params.vehicle_width_m, params.junction_half_m)
    bodies = _bodies_wholly_on_lanes(World(params), np.random.default_rng(5))
    for k, (lane_a, _, _, a) in enumerate(bodies):
        for lane_b, _, _, b in bodies[k + 1 :]:
            if lane_a != lane_b:
                assert not corners_overlap(a, b, margin=-LANE_CLEARANCE_M / 2), (lane_a, lane_b)


def test_where_lanes_let_bodies_touch_every_pair_is_tested():
    """Vehicles wider than a lane: bodies on the two lanes of one arm overlap, and the rule says
    so (as it does for a junction not as wide as the two lanes)."""
    params = _params(2.0, 2.5)
    assert not lanes_keep_bodies_apart(params.lane_width_m, params.vehicle_width_m, params.junction_half_m)
    assert not lanes_keep_bodies_apart(3.0, 1.8, 4.0)
    world = World(params)
    bodies = _bodies_wholly_on_lanes(world, np.random.default_rng(5))
    touching = [
        (pa, sa, pb, sb)
        for k, (lane_a, pa, sa, a) in enumerate(bodies)
        for lane_b, pb, sb, b in bodies[k + 1 :]
        if lane_a != lane_b and corners_overlap(a, b, margin=TOL)
    ]
    assert touching
    checker = SafetyChecker(world)
    assert not checker._lanes_apart  # so it tests them, and flags them
    for pa, sa, pb, sb in touching[:20]:
        records = [R(1, pa.lane_in, pa.movement, sa, 0.0, 0.0, None), R(2, pb.lane_in, pb.movement, sb, 0.0, 0.0, None)]
        before = checker.counts.get("collision", 0)
        checker.check(1.0, records)
        assert checker.counts["collision"] == before + 1


@pytest.mark.parametrize("cross_lane_expected", [False, True])
def test_the_pairs_left_out_change_no_verdict(world, cross_lane_expected):
    """On random scenes of vehicles queued, in the junction and leaving, overlapping or not, the
    checker that tests only the pairs that can touch flags exactly what testing every close pair
    flags, in the same order."""
    rng = np.random.default_rng(11)
    paths = list(world.paths.values())
    flagged = 0
    for _ in range(300):
        records = []
        for vid in range(int(rng.integers(2, 45))):
            path = paths[int(rng.integers(len(paths)))]
            s = float(rng.uniform(path.s_entry - 25.0, path.s_exit + 25.0))
            records.append(R(vid, path.lane_in, path.movement, s, 0.0, 0.0, None))
        some, every = (SafetyChecker(world, cross_lane_expected=cross_lane_expected) for _ in range(2))
        every._lanes_apart = False
        assert some._lanes_apart
        some.check(1.0, records)
        every.check(1.0, records)
        assert some.verdict() == every.verdict()
        flagged += some.counts.get("collision", 0) + some.cross_lane.get("collision", 0)
    assert flagged > 100  # scenes with overlaps were among them
