"""Cooperative driving by MCTS as a strategy: who plans, what goes on the bus, bad messages."""

from dataclasses import replace

import numpy as np
from test_rwa_scene import SCENE  # the RWA golden scene's four vehicles

from rowsim.inprocess import run_inprocess
from services.vehicle_agent.agent import VehicleAgent
from shared.config import RunConfig
from shared.model.geometry import INBOUND_LANES, MOVEMENTS, World
from shared.model.params import ModelParams
from shared.model.perception import Perception
from shared.model.records import VehicleRecord
from shared.protocol.messages import V2X, decode
from shared.strategies import Ego
from shared.strategies.base import Message
from shared.strategies.mcts import SPEC, MctsParams
from shared.strategies.mcts.bodies import PlanBody
from shared.strategies.mcts.strategy import (
    PLAN,
    PLANNER_EXIT_GUARD_M,
    STATE_SHARE,
    MctsMemory,
    MctsStrategy,
    MyPart,
    Plan,
    Slot,
)

P = ModelParams()
M = MctsParams()
WORLD = World(P)


def play(config: RunConfig | None = None):
    log = []

    def tap(d):
        if "/v2x/" in d.topic:
            m = decode(d.payload)
            log.append(m)

    cfg = replace(config or RunConfig(), strategy="mcts", rate_veh_per_lane_h=0, duration_s=60, agents=1)
    rec = run_inprocess(cfg, arrivals=SCENE, tap=tap)
    return rec, log


def test_rounds_on_the_bus():
    rec, log = play()
    assert rec.safe
    assert {m.kind for m in log} == {STATE_SHARE, PLAN}
    period = round(M.replan_period_s / P.dt_s)
    shares = [m for m in log if m.kind == STATE_SHARE]
    plans = [m for m in log if m.kind == PLAN]
    for m in shares:  # sent at round ticks, to one planner, with the round in the body
        assert m.tick % period == 0 and m.body[0] == m.tick and len(m.receivers) == 1
    # vehicle 0 (lowest id) plans every round while it is in the model, one tick after the shares
    assert {m.receivers[0] for m in shares if m.tick < 250} == {0}
    for m in plans:
        assert m.body[0] == m.tick - 1 and m.sender not in m.receivers
        order = [slot[0] for slot in m.body[1]]
        assert len(order) == len(set(order))
    assert {m.tick - 1 for m in plans} == {m.tick for m in shares}
    # once everyone has left the junction there is nothing to share
    last_entry = max(r.enter_junction_s for r in rec.vehicles.values())
    assert max(m.tick for m in shares) * P.dt_s < last_entry + 5.0
    # every vehicle went through, in an order the plans fixed
    assert all(r.exit_s is not None for r in rec.vehicles.values())


def test_exact_and_tree_search_plan_this_scene_alike():
    """Four vehicles: the tree search's plans have the optimum's delay, so the runs agree."""
    rec_mcts, _ = play()
    rec_exact, _ = play(RunConfig().with_params({"mcts_exact_up_to": 40}))
    delays = lambda rec: [
        round(r.exit_s - r.arrival_s, 6) for r in sorted(rec.vehicles.values(), key=lambda r: r.vehicle_id)
    ]
    assert delays(rec_mcts) == delays(rec_exact)


def ego_at(vid, lane, mv, s, v, tick):
    return Ego(vid, WORLD.path(lane, mv), s, v, (tick - 1) * P.dt_s, tick)


def test_planner_election_skips_vehicles_about_to_leave():
    strat = MctsStrategy(WORLD, M)
    leaving = WORLD.path(1, "S").length - 1.0
    view = Perception(
        [VehicleRecord(4, 1, "S", leaving, 10.0, 0.0, None), VehicleRecord(7, 3, "L", 50.0, 5.0, 0.0, None)], WORLD
    )
    assert strat.planner(view) == 7
    assert strat.planner(Perception([], WORLD)) is None


def test_malformed_plans_and_shares_are_dropped_by_the_agent():
    """Bodies that do not decode never reach the strategy: the agent drops them, one event each."""
    good = Plan(5, (Slot(3, 3, "L", 12.0), Slot(1, 1, "S", 14.0)))
    agent = VehicleAgent(1, 1, "S", 0.0, 10.0, WORLD, MctsStrategy(WORLD, M), seed=1, bodies=SPEC.bodies)
    agent.s, agent.memory = 150.0, MctsMemory(plan=good)
    view = Perception([VehicleRecord(1, 1, "S", 150.0, 10.0, 0.0, None)], WORLD)
    inbox = [
        V2X(PLAN, 7, 3, (1,), 0, ("not", "a", "plan")),
        V2X(PLAN, 7, 3, (1,), 1, (6, ((3, 9, "L", 1.0),))),  # lane 9 does not exist
        V2X(PLAN, 7, 3, (1,), 2, (6, ((3, 3, "L", float("nan")),))),
        V2X(STATE_SHARE, 7, 3, (1,), 3, (7, 3)),
        V2X(STATE_SHARE, 7, 4, (1,), 0, (7, 3, "L", float("nan"), 3.0)),  # a position that is not one
        V2X(STATE_SHARE, 7, 5, (1,), 0, (7, 3, "L", 20.0, -4.0)),  # nor a speed
    ]
    record, events, _ = agent.step(8, 0.7, view, inbox)
    assert [(e.kind, e.detail) for e in events] == [("v2x_dropped", PLAN)] * 3 + [("v2x_dropped", STATE_SHARE)] * 3
    assert agent.memory.plan == good
    assert record is not None and np.isfinite(VehicleRecord(*record).accel_mps2)


def test_a_vehicle_without_a_slot_stops_at_its_line():
    strat = MctsStrategy(WORLD, M)
    path = WORLD.path(5, "S")
    s, v = path.s_entry - 20.0, 10.0  # 20 m out at 10 m/s: a comfortable stop needs 25 m
    view = Perception([VehicleRecord(2, 5, "S", s, v, 0.0, None)], WORLD)
    d = strat.decide(ego_at(2, 5, "S", s, v, 3), view, [], None, np.random.default_rng(0))
    assert d.accel_mps2 < 0  # braking for the line
    plan = Plan(1, (Slot(2, 5, "S", 0.0),))
    d = strat.decide(ego_at(2, 5, "S", s, v, 3), view, [], MctsMemory(plan=plan), np.random.default_rng(0))
    assert d.accel_mps2 == P.accel_max_mps2  # with a slot and no one before it: no constraint


def _my_part_by_the_table(strat, ego, plan):
    """The rule :meth:`MctsStrategy.my_part` had before its per-lane lookup: the conflict table
    asked slot by slot."""
    if plan is None:
        return None
    path = ego.path
    mine = (path.lane_in, path.movement)
    ahead = []
    for slot in plan.slots:
        if slot.vehicle_id == ego.vehicle_id:
            return MyPart(slot.entry_s, tuple(ahead))
        if slot.lane_in != path.lane_in and (mine, (slot.lane_in, slot.movement)) in strat.table:
            ahead.append((slot.vehicle_id, slot.lane_in, slot.movement))
    return None


def test_my_part_is_the_conflict_tables_rule():
    strat = MctsStrategy(WORLD, M)
    rng = np.random.default_rng(16)
    for k in range(400):
        n = int(rng.integers(0, 30))
        ids = rng.permutation(40)[:n]
        slots = tuple(
            Slot(int(vid), int(rng.choice(INBOUND_LANES)), str(rng.choice(MOVEMENTS)), float(rng.uniform(0, 60)))
            for vid in ids
        )
        plan = Plan(k, slots) if k % 20 else None
        for lane in INBOUND_LANES:
            for mv in MOVEMENTS:
                ego = ego_at(int(rng.integers(0, 40)), lane, mv, 10.0, 5.0, 3)  # in the plan or not
                assert strat.my_part(ego, plan) == _my_part_by_the_table(strat, ego, plan)


def test_a_vehicle_absent_from_its_plan_remembers_it_until_a_new_plan():
    strat = MctsStrategy(WORLD, M)
    path = WORLD.path(5, "S")
    s, v = path.s_entry - 20.0, 10.0
    view = Perception(
        [VehicleRecord(2, 5, "S", s, v, 0.0, None), VehicleRecord(9, 1, "L", 50.0, 5.0, 0.0, None)], WORLD
    )
    plan = Plan(1, (Slot(9, 1, "L", 3.0),))
    mem = strat.decide(ego_at(2, 5, "S", s, v, 3), view, [], MctsMemory(plan=plan), np.random.default_rng(0)).memory
    assert mem.plan is plan and mem.part is None and mem.absent
    newer = Message(9, 0, PlanBody(2, (Slot(9, 1, "L", 3.0), Slot(2, 5, "S", 4.0))), 3)
    mem = strat.decide(ego_at(2, 5, "S", s, v, 4), view, [newer], mem, np.random.default_rng(0)).memory
    assert mem.plan.round_tick == 2 and not mem.absent and mem.part == MyPart(4.0, ((9, 1, "L"),))


def test_planner_is_the_lowest_id_not_leaving_on_random_frames():
    """The election asks the lowest ids first; the elected one is the old rule's: the least of all
    those not about to leave."""
    strat = MctsStrategy(WORLD, M)
    rng = np.random.default_rng(11)
    for _ in range(300):
        records = []
        for vid in rng.permutation(60)[: int(rng.integers(0, 25))]:
            lane, mv = int(rng.choice(INBOUND_LANES)), str(rng.choice(MOVEMENTS))
            length = WORLD.path(lane, mv).length
            s = (
                float(length - rng.uniform(0.0, 2 * PLANNER_EXIT_GUARD_M))
                if rng.random() < 0.5
                else float(rng.uniform(0, length))
            )
            records.append(VehicleRecord(int(vid), lane, mv, s, 5.0, 0.0, None))
        view = Perception(records, WORLD)
        ids = [vid for vid in view.records if not view.leaving(vid, PLANNER_EXIT_GUARD_M)]
        assert strat.planner(view) == (min(ids) if ids else None)
