"""Each strategy's time-outs on hand-made scenes (issue 14): a lost reply, a lost assignment, a
lost release (RWA), a lost plan and a lost state (MCTS), late answers (AIM).

A message is "lost" by a filter put in front of the strategy's ``decide``: it takes out of one
vehicle's inbox the messages of one kind in chosen ticks — exactly what the channel does to a
lost message, but on purpose. The scene is the RWA golden scene (tests/unit/test_rwa_scene.py),
whose ideal-channel trace is known message by message; each test first checks that the lost
message really is in the ideal run, so that it can fail.
"""

import math
from dataclasses import replace

import pytest
from test_rwa_scene import SCENE

from rowsim.inprocess import run_inprocess
from shared.config import RunConfig, default_strategy_params
from shared.model.channel import ChannelParams
from shared.model.geometry import World
from shared.model.params import ModelParams
from shared.model.perception import Perception
from shared.model.records import VehicleRecord
from shared.protocol.bodies import RETRANSMISSION_SUFFIX
from shared.protocol.messages import decode
from shared.strategies import REGISTRY, make_strategy
from shared.strategies.aim.bodies import AimConfirm, AimDone, AimReject, AimRequest
from shared.strategies.aim.params import AimParams
from shared.strategies.base import Ego, Message
from shared.strategies.mcts.strategy import MctsStrategy
from shared.strategies.rwa.params import RwaParams
from shared.strategies.rwa.strategy import RwaStrategy

RETX = RETRANSMISSION_SUFFIX
DT = 0.1


def play(strategy, cls, lose=lambda vid, tick, m: False, config=None):
    """The scene under ``strategy``; ``lose(vehicle, tick, message)`` says which inbox messages
    never arrive. Returns (result, V2X log (tick, sender, kind, receivers, body), memories by
    (vehicle, tick))."""
    memories = {}
    decide = cls.decide

    def lossy(self, ego, view, inbox, memory, rng):
        kept = [m for m in inbox if not lose(ego.vehicle_id, ego.tick, m)]
        d = decide(self, ego, view, kept, memory, rng)
        memories[(ego.vehicle_id, ego.tick)] = d.memory
        return d

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cls, "decide", lossy)
        return _run(strategy, config, memories)


def _run(strategy, config, memories):
    log = []

    def tap(d):
        if "/v2x/" in d.topic:
            m = decode(d.payload)
            log.append((m.tick, m.sender, m.kind, m.receivers, m.body))

    cfg = config or RunConfig(strategy=strategy, rate_veh_per_lane_h=0, duration_s=60, agents=1)
    rec = run_inprocess(cfg, arrivals=SCENE, tap=tap)
    return rec, sorted(log), memories


def order_of(rec):
    return [r.vehicle_id for r in sorted(rec.vehicles.values(), key=lambda r: r.enter_junction_s)]


REPLY_TICKS = round(RwaParams().reply_timeout_s / DT)
RELEASE_TICKS = round(RwaParams().release_timeout_s / DT)


def test_rwa_lost_intent_reply_is_asked_for_again():
    """0 asks 3 at tick 112; 3's reply (tick 113) is lost: 0 asks again reply_timeout later."""
    rec, log, _ = play("rwa", RwaStrategy, lambda v, t, m: v == 0 and m.kind == "intent_reply" and t == 114)
    assert (112, 0, "intent_query", (3,), ("S",)) in log and (113, 3, "intent_reply", (0,), ("S",)) in log
    again = 112 + REPLY_TICKS
    assert (again, 0, "intent_query" + RETX, (3,), ("S",)) in log
    assert (again + 1, 3, "intent_reply", (0,), ("S",)) in log  # a query, once more answered
    assert (again + 2, 0, "row_assign", (3,), (0, "forbidden_rear")) in log  # decided when the answer came
    assert not any(k == "row_assign" and s == 0 and r == (3,) and t < again + 2 for t, s, k, r, _ in log)
    assert rec.safe and order_of(rec) == [0, 3, 1, 2]


def test_rwa_lost_assignment_is_asked_for_again_and_resent():
    """0's assignment to 3 (tick 114) is lost: 3, which answered 0's query at 113, sends its reply
    again reply_timeout later, and 0 answers with the pair's order, marked as a retransmission."""
    rec, log, mem = play("rwa", RwaStrategy, lambda v, t, m: v == 3 and m.kind == "row_assign" and t == 115)
    again = 113 + REPLY_TICKS
    assert (again, 3, "intent_reply" + RETX, (0,), ("S",)) in log
    assert (again + 1, 0, "row_assign" + RETX, (3,), (0, "forbidden_rear")) in log
    assert 0 not in mem[(3, again)].relations and mem[(3, again + 2)].relations[0].first == 0
    assert rec.safe and order_of(rec) == [0, 3, 1, 2]


def test_rwa_lost_release_expires_after_the_release_timeout(rwa_ideal):
    """0's release to 3 (tick 205) is lost: 3 takes it as given release_timeout after the sensors
    showed 0 past its conflict zone (tick 205, the tick 0 sent it), instead of holding it."""
    _, ideal_log, ideal = rwa_ideal
    assert (205, 0, "release", (3,), ()) in ideal_log
    assert not ideal[(3, 205)].relations[0].cleared and ideal[(3, 206)].relations[0].cleared
    rec, _, mem = play("rwa", RwaStrategy, lambda v, t, m: v == 3 and m.kind == "release" and t == 206)
    expire = 205 + RELEASE_TICKS
    assert all(mem[(3, t)].relations[0].binds for t in range(205, expire))
    assert mem[(3, expire)].relations[0].cleared
    assert rec.safe and order_of(rec) == [0, 3, 1, 2]


def test_rwa_ideal_scene_has_no_retransmission(rwa_ideal):
    _, log, _ = rwa_ideal
    assert not any(k.endswith(RETX) for _, _, k, _, _ in log)


def mcts_config(**params):
    sp = default_strategy_params()
    sp["mcts"] = replace(sp["mcts"], **params)
    return RunConfig(strategy="mcts", rate_veh_per_lane_h=0, duration_s=60, agents=1, strategy_params=sp)


@pytest.fixture(scope="module")
def rwa_ideal():
    return play("rwa", RwaStrategy)


@pytest.fixture(scope="module")
def mcts_ideal():
    return play("mcts", MctsStrategy)


def test_mcts_lost_plans_hold_a_vehicle_at_its_line_until_a_plan_comes(mcts_ideal):
    """Vehicle 3 loses the plans of every round from one whose plan was due 2 s or more before
    its ideal entry up to the one before that entry: from the tick the first of them was due it
    holds at its line, entering only once the next plan is in."""
    ideal, _, _ = mcts_ideal
    t_enter = round(ideal.vehicles[3].enter_junction_s / DT)
    first = (t_enter - 22) // 10 * 10  # a round whose plan is due 2 s or more before 3 entered
    lost = tuple(range(first, t_enter - 1, 10))
    rec, log, mem = play(
        "mcts", MctsStrategy, lambda v, t, m: v == 3 and m.kind == "plan" and m.body.round_tick in lost
    )
    assert any(k == "plan" and 3 in r and b[0] == first for _, _, k, r, b in log)  # it was sent
    back = lost[-1] + 10 + 2  # the next plan's tick in 3's inbox
    assert round(ideal.vehicles[3].enter_junction_s / DT) < back
    assert rec.vehicles[3].enter_junction_s >= back * DT - 1e-9
    assert mem[(3, first + 2)].plan.round_tick == first - 10  # it held an older plan, and did not drive by it
    assert rec.safe and all(r.exit_s is not None for r in rec.vehicles.values())


def test_mcts_lost_state_keeps_a_vehicle_in_the_plan(mcts_ideal):
    """Vehicle 3's state share of a round is lost on its way to the planner (0): the planner keeps
    it in that round's plan, from its previous plan's slot and what the sensors show."""
    ideal, ideal_log, _ = mcts_ideal
    t_enter = round(ideal.vehicles[3].enter_junction_s / DT)
    r = (t_enter - 5) // 10 * 10  # the last round before 3 entered
    assert (r, 3, "state_share") in {(t, s, k) for t, s, k, _, _ in ideal_log}
    rec, log, _ = play(
        "mcts", MctsStrategy, lambda v, t, m: v == 0 and m.kind == "state_share" and m.sender == 3 and t == r + 1
    )
    plan = next(b for t, s, k, _, b in log if k == "plan" and b[0] == r)
    assert 3 in [slot[0] for slot in plan[1]]
    assert rec.safe and all(r.exit_s is not None for r in rec.vehicles.values())


def aim_config(latency, delay_ticks):
    sp = default_strategy_params()
    sp["aim"] = replace(sp["aim"], channel_delay_ticks=delay_ticks)
    return RunConfig(
        strategy="aim",
        rate_veh_per_lane_h=0,
        duration_s=60,
        agents=1,
        strategy_params=sp,
        channel=ChannelParams(v2x_latency_ticks=latency),
    )


def test_aim_late_answers_need_the_delay_allowance():
    """Every message 2 ticks late: a vehicle that waits the ideal 2 ticks for its answer never
    has one (each answer is late, dropped, its request cancelled) and stands at its line; one that
    allows for the delay (aim_channel_delay_ticks = 2) crosses, safely."""
    stuck = run_inprocess(aim_config(2, 0), arrivals=SCENE)
    assert stuck.safe and all(r.enter_junction_s is None for r in stuck.vehicles.values())
    ok = run_inprocess(aim_config(2, 2), arrivals=SCENE)
    assert ok.safe and all(r.exit_s is not None for r in ok.vehicles.values())


def test_aim_lost_release_holds_tiles_only_until_the_reservation_has_crossed():
    """Vehicle 1's ``aim_done exit`` is lost: its booking blocks a crossing request for the same
    time, and expires once its last tile interval (its crossing, with buffers) is over."""
    world = World(ModelParams())
    manager = REGISTRY["aim"].manager(world, AimParams())
    (ok,) = manager.serve(40, 3.9, [Message(1, 0, AimRequest(5.0, 10.0, 1, "S"))]).messages
    assert ok.body == AimConfirm(5.0, 10.0)
    held = manager.grid.reservation(1)
    end = max(t.t_out for t in held.tiles)  # the reservation's last tile interval ends here (s)
    crossing = Message(3, 0, AimRequest(5.0, 10.0, 3, "S"))
    (no,) = manager.serve(41, 4.0, [crossing]).messages
    assert no.body == AimReject("tile_conflict")
    # no release ever comes; after the end of its intervals the booking is gone
    tick = math.ceil(end / DT) + 1
    later = Message(3, 0, AimRequest(tick * DT + 1.0, 10.0, 3, "S"))
    (yes,) = manager.serve(tick, tick * DT, [later]).messages
    assert manager.grid.reservation(1) is None and isinstance(yes.body, AimConfirm)


def test_aim_a_cancel_is_not_overtaken_by_the_next_request():
    """With aim_channel_delay_ticks = 3 a cancel may take 4 ticks to reach the manager and a
    request only 1: after a cancel, no request for 1 + 3 ticks (with 0: the next tick)."""
    world = World(ModelParams())
    path = world.path(1, "S")
    view = Perception([VehicleRecord(0, 1, "S", 150.0, 10.0, 0.0, None)], world)
    for delay in (0, 3):
        strategy = make_strategy("aim", world, AimParams(channel_delay_ticks=delay))
        ego = Ego(0, path, 150.0, 10.0, 9.9, 100)
        mem = strategy.decide(ego, view, [], None, None).memory
        settle = 100 + 2 + 2 * delay
        later = ego.replace(s_m=mem.expect_s_m, speed_mps=mem.expect_speed_mps, tick=settle, t_s=(settle - 1) * DT)
        d = strategy.decide(later, view, [], mem, None)  # no answer: cancelled
        assert [m.body for m in d.messages] == [AimDone("cancel")]
        assert d.memory.next_request_tick >= settle + 1 + delay
