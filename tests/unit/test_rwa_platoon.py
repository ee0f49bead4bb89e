"""RWA platoons (issue 13) on a hand-made scene: a golden trace with the message sequence, and the
rules one by one.

Scene: 0 and 1 straight from S (lane 5), arriving at 0.05 s and 1.05 s; 2 straight from W (lane
7) arriving at 1.55 s. At 10 m/s, 1 runs 10 m behind 0 (6.5 m rear to front, well within the
platoon gap g0 + 1 m + 1.5 s × 10 m/s = 17 m) and 2 is 15 m behind 0 on its own road. 0 reaches
the control zone (97 m before its line) first, at t = 10.2 s; 2 at 11.7 s.
"""

import numpy as np
import pytest

from rowsim.inprocess import run_inprocess
from shared.config import RunConfig, split_flat
from shared.model.conflicts import conflict_table
from shared.model.demand import Arrival
from shared.model.params import ModelParams
from shared.protocol.bodies import decode_body
from shared.protocol.fields import MessageError
from shared.protocol.messages import decode
from shared.strategies.rwa.areas import Area, classify
from shared.strategies.rwa.bodies import BODIES, PlatoonQuery
from shared.strategies.rwa.platoon import members_of
from shared.strategies.rwa.strategy import RwaStrategy

SCENE = [Arrival(0, 5, "S", 0.05), Arrival(1, 5, "S", 1.05), Arrival(2, 7, "S", 1.55)]
MODEL = ModelParams()


def play(platoon_max, lose=lambda vid, tick, m: False):
    """The scene; ``lose(vehicle, tick, message)`` takes messages out of inboxes. Returns the
    passing order, the V2X log (tick, sender, kind, receivers, body), the delays and the pairs
    decided (decider, other, tails, verdict, the classification inputs)."""
    log, pairs = [], []
    decide, decide_pair = RwaStrategy.decide, RwaStrategy.decide_pair

    def lossy(self, ego, view, inbox, memory, rng):
        return decide(self, ego, view, [m for m in inbox if not lose(ego.vehicle_id, ego.tick, m)], memory, rng)

    def recorded(self, me, my, other, its, tails=(0.0, 0.0)):
        got = decide_pair(self, me, my, other, its, tails)
        pairs.append((me, other, tails, got, my, its))
        return got

    def tap(d):
        if "/v2x/" in d.topic:
            m = decode(d.payload)
            log.append((m.tick, m.sender, m.kind, m.receivers, m.body))

    _, params, _ = split_flat({"rwa_platoon_max": platoon_max})
    cfg = RunConfig(strategy="rwa", rate_veh_per_lane_h=0, duration_s=60, agents=1, strategy_params=params)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(RwaStrategy, "decide", lossy)
        mp.setattr(RwaStrategy, "decide_pair", recorded)
        rec = run_inprocess(cfg, arrivals=SCENE, tap=tap)
    assert rec.safe
    order = [r.vehicle_id for r in sorted(rec.vehicles.values(), key=lambda r: r.enter_junction_s)]
    return order, sorted(log), {v: r.delay_s for v, r in rec.vehicles.items()}, pairs


@pytest.fixture(scope="module")
def without():
    return play(1)


@pytest.fixture(scope="module")
def with_platoons():
    return play(2)


def test_without_platoons_the_follower_negotiates_again(without):
    order, log, _, _ = without
    assert order == [0, 1, 2]
    assert log == [
        # 0 and 2 are lane heads in the zone; 0 (smaller id) asks
        (117, 0, "intent_query", (2,), ("S",)),
        (118, 2, "intent_reply", (0,), ("S",)),
        # 2's image is behind 0's zone rear by more than eq. 2 needs: free, nothing binds yet
        (119, 0, "row_assign", (2,), (0, "free_rear")),
        # 0 crosses its line at 20.0 s: 1 is lane 5's head and negotiates with 2 on its own
        (200, 1, "intent_query", (2,), ("S",)),
        (201, 2, "intent_reply", (1,), ("S",)),
        (202, 1, "row_assign", (2,), (1, "overlap")),
        (205, 0, "release", (2,), ()),
        (224, 1, "release", (2,), ()),
    ]


def test_with_platoons_the_head_negotiates_once_for_both(with_platoons, without):
    order, log, delays, pairs = with_platoons
    assert order == [0, 1, 2]
    assert log == [
        # 0 is lane 5's head in the zone: it invites its close follower, which has its intention
        (102, 0, "platoon_invite", (1,), ("S",)),
        (103, 1, "platoon_join", (0,), ("S",)),
        # the platoon {0, 1} is formed at 10.4 s; 2 enters the zone: 0 asks, naming its member
        (117, 0, "platoon_query", (2,), ("S", (1,))),
        (118, 2, "intent_reply", (0,), ("S",)),
        # classified with the platoon's extent, 2's image lies alongside it: 2 yields to 0 ...
        (119, 0, "row_assign", (2,), (0, "overlap")),
        # ... and so to its member, and tells it (with its intention): 1 never negotiates
        (120, 2, "platoon_assign", (1,), ("S", 1, "platoon")),
        (205, 0, "release", (2,), ()),
        # no release from 1: 2 sees it leave its zone
    ]
    # 7 messages instead of 8; 1 is settled before it is lane head, so it does not slow down at
    # its line for a negotiation, and 2, yielding to both at once, gets through sooner too
    _, _, off, _ = without
    assert delays[1] < off[1] - 0.05 and delays[2] < off[2] - 0.05
    # why "overlap": the very pair 0 decided, classified again without the platoon's extent, is
    # free behind 0 (as without platoons): 1's place behind 0 is what puts 2's image alongside
    (me, other, tails, verdict, my, its) = next(p for p in pairs if p[:2] == (0, 2))
    # the extent is 0's front to 1's front in that frame (1 has fallen back to eq. 1's gap by then)
    assert verdict == (0, "overlap") and 10.0 < tails[0] < 17.0 + 3.5 and tails[1] == 0.0
    c = conflict_table(MODEL)[((5, "S"), (7, "S"))]
    za, zb = c.a_interval, c.b_interval
    assert classify(my[2], my[3], za, its[2], its[3], zb, True, MODEL)[0] == Area.FREE_REAR
    longer = (za[0], za[1] + tails[0])  # 0's zone reaching back to 1's
    assert classify(my[2], my[3], longer, its[2], its[3], zb, True, MODEL)[0] == Area.OVERLAP


def test_lost_platoon_assign_the_member_asks_and_gets_it_again(with_platoons):
    """2's platoon_assign to 1 (tick 120) is lost: when 1 is lane head (tick 200) it does not
    know 2, and (smaller id) asks it; 2 answers with the order it holds, not a new negotiation."""
    order, log, _, _ = play(2, lambda v, t, m: v == 1 and m.kind == "platoon_assign" and t == 121)
    assert (120, 2, "platoon_assign", (1,), ("S", 1, "platoon")) in with_platoons[1]
    assert order == [0, 1, 2]
    assert (200, 1, "intent_query", (2,), ("S",)) in log
    assert (201, 2, "platoon_assign", (1,), ("S", 1, "platoon")) in log
    assert not [e for e in log if e[2] == "row_assign" and e[1] == 1]  # the pair was not decided anew


def test_lost_join_only_makes_the_platoon_shorter():
    """1's join is lost: 0 forms a platoon of one, and 1 negotiates as it would without platoons."""
    order, log, _, _ = play(2, lambda v, t, m: v == 0 and m.kind == "platoon_join")
    assert order == [0, 1, 2]
    assert (117, 0, "intent_query", (2,), ("S",)) in log
    assert (202, 1, "row_assign", (2,), (1, "overlap")) in log


def test_members_are_the_run_with_the_heads_intention():
    assert members_of("S", (4, 6, 9), ((6, "S"), (4, "S"))) == (4, 6)
    assert members_of("S", (4, 6, 9), ((6, "S"), (9, "S"))) == ()  # 4 did not join: the run ends
    assert members_of("L", (4,), ()) == ()


def test_member_lists_are_checked():
    assert decode_body("platoon_query", ("S", (3, 4)), BODIES) == PlatoonQuery("S", (3, 4))
    for bad in [(3, 3), tuple(range(16)), (-1,), ("3",)]:
        with pytest.raises(MessageError):
            decode_body("platoon_query", ("S", bad), BODIES)


def _standing_scene(override_pending: bool, member_movement: str = "S"):
    """W (id 9, lane 7 straight) stands at its line; it broke a deadlock over 4 (lane 5 straight,
    standing at its line), and yields, by a platoon order, to 6, standing right behind 4 in
    lane 5 (a member of a platoon whose head has left). Returns W's decision."""
    from shared.model.geometry import World
    from shared.model.perception import Perception
    from shared.model.records import VehicleRecord
    from shared.strategies.base import Ego
    from shared.strategies.rwa.params import RwaParams
    from shared.strategies.rwa.strategy import Relation, RwaMemory

    world = World(MODEL)
    line7, line5 = world.path(7, "S").s_entry, world.path(5, "S").s_entry
    behind = line5 - MODEL.vehicle_length_m - MODEL.standstill_gap_m
    records = [
        VehicleRecord(9, 7, "S", line7, 0.0, 0.0, 10.0),
        VehicleRecord(4, 5, "S", line5, 0.0, 0.0, 10.0),
        VehicleRecord(6, 5, member_movement, behind, 0.0, 0.0, 10.0),
    ]
    view = Perception(records, world)
    strategy = RwaStrategy(world, RwaParams(platoon_max=4).validate(MODEL))
    relations = {4: Relation(9, "deadlock", since=100), 6: Relation(6, "platoon", since=90)}
    mem = RwaMemory(
        intents={4: "S", 6: member_movement},
        relations=relations,
        overrides={4: (119, False)} if override_pending else {},
    )
    ego = Ego(9, world.path(7, "S"), line7, 0.0, 11.9, 120)
    return strategy.decide(ego, view, [], mem, np.random.default_rng(0))  # no request: no draw


def test_first_over_a_member_makes_first_over_the_members_behind_it():
    """W goes first over 4 (its break can no longer be refused): 6 follows 4 on 4's path, so it
    reaches the zone after 4, which waits for W — W goes first over 6 too, with no message, and
    moves off its line. (Without this rule the three stood for good: a run at λ = 600 with
    platoons of 8 stalled so.)"""
    d = _standing_scene(override_pending=False)
    assert d.memory.relations[6].first == 9 and d.memory.relations[6].area == "platoon_override"
    assert d.accel_mps2 > 0 and d.messages == ()


def test_not_while_the_break_can_still_be_refused_nor_over_another_path():
    """While 4 may still refuse the break (two ticks), or if 6 turns (another path: it may reach
    its zone before 4 reaches its own), W keeps yielding to 6 and holds at its line."""
    for d in (_standing_scene(override_pending=True), _standing_scene(False, member_movement="R")):
        assert (d.memory.relations[6].first, d.memory.relations[6].area) == (6, "platoon")
        assert d.accel_mps2 <= 0
