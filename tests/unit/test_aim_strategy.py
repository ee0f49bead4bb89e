"""AIM end to end (issue 12): the vehicle side without and with the manager, the manager as a
lockstep participant — lost answers, its failure, malformed V2I bodies addressed to it."""

from __future__ import annotations

import pytest

from rowsim.inprocess import run_inprocess
from services.clock.core import RunAborted
from services.intersection_manager.core import ManagerNode
from shared.config import RunConfig
from shared.model import kinematics as kin
from shared.model.demand import Arrival
from shared.model.perception import Perception
from shared.model.records import VehicleRecord
from shared.protocol.messages import V2X, Frame, Tick, decode, encode
from shared.protocol.parts import encode_part, payloads_in
from shared.protocol.topics import Topics
from shared.results.outputs import build_summary
from shared.strategies import REGISTRY, make_strategy
from shared.strategies.aim.bodies import AimConfirm, AimDone, AimReject, AimRequest
from shared.strategies.aim.params import AimParams
from shared.strategies.aim.strategy import DONE, IDLE, PENDING, RESERVED, AimMemory
from shared.strategies.base import MANAGER_ID, Ego, Message

#: a crossing scene: one vehicle per inbound lane, a few seconds apart, then a follower on lane 1
SCENE = [
    Arrival(0, 1, "S", 0.05),
    Arrival(1, 3, "L", 0.55),
    Arrival(2, 5, "R", 1.05),
    Arrival(3, 7, "S", 1.55),
    Arrival(4, 1, "S", 2.05),
    Arrival(5, 5, "S", 2.55),
]


def scene_config(**kw) -> RunConfig:
    return RunConfig(strategy="aim", rate_veh_per_lane_h=0, duration_s=60, agents=1, max_drain_s=60, **kw)


def drive_alone(world, strategy, answer, ticks: int = 400) -> tuple[list[tuple[float, float]], list[str]]:
    """A vehicle of lane 1 going straight, alone, from s = 120 m at 10 m/s; ``answer(body, tick)``
    gives the manager's reply to each request (None: lost). Its (s, v) per tick, and what it sent."""
    p = world.params
    path = world.path(1, "S")
    s, v, memory, sent, states = 120.0, 10.0, None, [], []
    inbox_at: dict[int, list[Message]] = {}
    for tick in range(1, ticks + 1):
        ego = Ego(0, path, s, v, (tick - 1) * p.dt_s, tick)
        view = Perception([VehicleRecord(0, 1, "S", s, v, 0.0, None)], world)
        d = strategy.decide(ego, view, inbox_at.pop(tick, []), memory, None)
        memory = d.memory
        for out in d.messages:
            assert out.receivers == (MANAGER_ID,)
            sent.append(out.kind)
            reply = answer(out.body, tick) if isinstance(out.body, AimRequest) else None
            if reply is not None:
                inbox_at.setdefault(tick + 2, []).append(Message(MANAGER_ID, 0, reply))
        s, v = kin.tick_update(s, v, d.accel_mps2, path.speed_limit_mps, p)
        states.append((s, v))
    return states, sent


def test_without_a_confirmation_a_vehicle_stops_at_its_line_and_never_enters(world):
    strategy = make_strategy("aim", world)
    line = world.path(1, "S").s_entry
    for answer in (lambda body, tick: None, lambda body, tick: AimReject("tile_conflict")):
        states, sent = drive_alone(world, strategy, answer)
        assert max(s for s, _ in states) <= line + 1e-9  # never across the line
        assert states[-1][1] == 0.0 and line - states[-1][0] < 0.05  # standing at it
        assert sent.count("aim_request") >= 6  # it kept asking


def test_requests_are_spaced_by_the_retry_interval_and_lost_answers_cancelled(world):
    strategy = make_strategy("aim", world)
    ticks: list[int] = []

    def lost(body, tick):
        ticks.append(tick)
        return None

    _, sent = drive_alone(world, strategy, lost, ticks=400)
    waits = [b - a for a, b in zip(ticks, ticks[1:])]
    assert waits[:6] == [5, 10, 20, 40, 80, 80]  # retry_interval_s = 5 ticks, doubled per lost answer
    assert sent.count("aim_done") in (len(ticks), len(ticks) - 1)  # each lost answer cancelled


def test_a_confirmed_vehicle_arrives_as_it_proposed_and_releases_on_exit(world):
    strategy = make_strategy("aim", world)
    p, path = world.params, world.path(1, "S")
    proposals: list[tuple[int, AimRequest]] = []

    def confirm(body, tick):
        proposals.append((tick, body))
        return AimConfirm(body.arrival_s, body.arrival_speed_mps)

    states, sent = drive_alone(world, strategy, confirm, ticks=120)
    assert sent == ["aim_request", "aim_done"]  # asked once, released once
    ((_, req),) = proposals
    # the tick at which the front crosses the line, interpolated as the agent does
    crossing = [
        (k + 1, s0, s1)
        for k, ((s0, _), (s1, _)) in enumerate(zip([(120.0, 10.0), *states], states))
        if s0 <= path.s_entry < s1
    ]
    ((k, s0, s1),) = crossing
    t_cross = (k - 1) * p.dt_s + p.dt_s * (path.s_entry - s0) / (s1 - s0)
    assert t_cross == pytest.approx(req.arrival_s, abs=1e-9)  # cruising at the limit: exact


def test_decide_settles_a_pending_request_by_its_answer(world):
    strategy = make_strategy("aim", world)
    path = world.path(1, "S")
    ego = Ego(0, path, 150.0, 10.0, 9.9, 100)
    view = Perception([VehicleRecord(0, 1, "S", 150.0, 10.0, 0.0, None)], world)
    d = strategy.decide(ego, view, [], None, None)
    (out,) = d.messages
    assert isinstance(out.body, AimRequest) and d.memory.phase == PENDING and d.memory.sent_tick == 100
    mem = d.memory
    later = ego.replace(s_m=mem.expect_s_m, speed_mps=mem.expect_speed_mps, tick=102, t_s=10.1)
    confirm = Message(MANAGER_ID, 0, AimConfirm(mem.arrival_s, mem.arrival_speed_mps))
    assert strategy.decide(later, view, [confirm], mem, None).memory.phase == RESERVED
    # the same confirmation found in another state (car following bound meanwhile): cancelled
    moved = later.replace(s_m=later.s_m - 0.5)
    d = strategy.decide(moved, view, [confirm], mem, None)
    assert d.memory.phase == IDLE and [m.body for m in d.messages] == [AimDone("cancel")]
    # no answer at all: rejected, and a cancel frees whatever a lost confirmation booked
    d = strategy.decide(later, view, [], mem, None)
    assert d.memory.phase == IDLE and d.memory.next_request_tick == 105 and d.messages[0].body == AimDone("cancel")
    # an answer that is not the manager's, or of another arrival, is refused (the agent drops it)
    with pytest.raises(ValueError):
        strategy.decide(later, view, [Message(7, 0, confirm.body)], mem, None)
    with pytest.raises(ValueError):
        strategy.decide(later, view, [Message(MANAGER_ID, 0, AimConfirm(mem.arrival_s + 0.1, 1.0))], mem, None)
    with pytest.raises(ValueError):  # nothing pending
        strategy.decide(later, view, [confirm], AimMemory(phase=DONE), None)


def test_the_manager_serves_requests_and_releases(world):
    manager = REGISTRY["aim"].manager(world, AimParams())
    a = Message(3, 0, AimRequest(5.0, 10.0, 1, "S"))
    b = Message(1, 0, AimRequest(5.0, 10.0, 3, "S"))  # crossing at the same time: 1 is served first
    step = manager.serve(40, 3.9, [a, b])
    assert [(m.receivers, m.body) for m in step.messages] == [
        ((1,), AimConfirm(5.0, 10.0)),
        ((3,), AimReject("tile_conflict")),
    ]
    release = [Message(1, 0, AimDone("exit")), Message(3, 0, AimRequest(5.0, 10.0, 1, "S"))]
    assert [m.body for m in manager.serve(41, 4.0, release).messages] == [AimReject("retry_too_soon")]
    step = manager.serve(44, 4.4, release[1:])
    assert [m.body for m in step.messages] == [AimConfirm(5.0, 10.0)]
    step = manager.serve(42, 4.1, [Message(2, 0, AimConfirm(5.0, 1.0)), Message(MANAGER_ID, 1, AimDone("exit"))])
    assert step.messages == () and step.dropped == ("aim_confirm", "aim_done")


def test_aim_scene_is_safe_and_every_vehicle_crosses_once():
    rec = run_inprocess(scene_config(), arrivals=SCENE)
    assert rec.safe and all(r.exit_s is not None for r in rec.vehicles.values())
    assert rec.v2x["aim_confirm"].messages >= len(SCENE) and rec.v2x["aim_done"].messages >= len(SCENE)


def test_lost_confirmations_never_let_a_vehicle_enter():
    """Every answer to vehicle 1 is lost: it stops at its line, never enters; the others pass, safely."""
    cfg = scene_config()
    rec = run_inprocess(cfg, arrivals=SCENE, keep_trace=True, manager=lambda bus: silent(cfg, bus, {1}))
    assert rec.safe
    victim = rec.vehicles[1]
    assert victim.enter_junction_s is None and victim.exit_s is None
    others = [r for r in rec.vehicles.values() if r.vehicle_id != 1]
    assert all(r.exit_s is not None for r in others if r.lane_in != 3)
    line = 197.0
    last = max((t for t in rec.trace if t.vehicle_id == 1), key=lambda t: t.t_s)
    assert last.speed_mps == 0.0 and line - 0.05 < last.s_m <= line  # standing at its line


def silent(cfg: RunConfig, bus, victims) -> ManagerNode:
    return ManagerNode(cfg, bus, "local", checkpoints=False, silent_to=victims)


def test_the_managers_failure_fails_the_run_clearly():
    cfg = scene_config()

    def dying(bus) -> ManagerNode:
        node = ManagerNode(cfg, bus, "local", checkpoints=False)
        serve = node._serve

        def serve_then_die(tick: Tick) -> None:
            if tick.tick == 50:
                bus.close()  # its liveliness token vanishes
                node.done = True
                return
            serve(tick)

        node._serve = serve_then_die  # type: ignore[method-assign]
        return node

    with pytest.raises(RunAborted, match="intersection manager failed during tick 50"):
        run_inprocess(cfg, arrivals=SCENE, manager=dying)


def test_malformed_requests_to_the_manager_are_dropped_and_counted():
    cfg = scene_config()
    forged = [
        ("aim_request", ()),
        ("aim_request", (5.0, 10.0, 1)),
        ("aim_request", (5.0, -1.0, 1, "S")),
        ("aim_request", (float("nan"), 10.0, 1, "S")),
        ("aim_request", (5.0, 10.0, 2, "S")),
        ("aim_request", (5.0, 10.0, 1, "U")),
        ("aim_done", ("later",)),
        ("aim_done", (True,)),
        ("aim_confirm", (5.0, 10.0)),  # well formed, but no kind a manager takes
        ("plan", (1, ())),
    ]

    def attacker(bus):
        # from a real vehicle, under the key of its process (a made-up sender is never accepted:
        # tests/integration/test_forged_frames.py), ten ticks ahead: in before the manager serves it
        topics = Topics("local")
        bus.subscribe(topics.tick)
        last: list = []  # the frames come relayed in the ticks (shared.protocol.parts)

        def handle(d):
            for msg in map(decode, payloads_in(d.topic, d.payload)):
                if isinstance(msg, Frame) and msg.records:
                    last[:] = msg.records
                if isinstance(msg, Tick) and msg.tick == 30:
                    sender = min(last, key=lambda r: r.s_m).vehicle_id  # on the road ten ticks later
                    items = [
                        (
                            topics.v2x_of("agent-0", kind, sender),
                            encode(V2X(kind, 40, sender, (MANAGER_ID,), seq, body)),
                        )
                        for seq, (kind, body) in enumerate(forged, start=10_000)
                    ]
                    bus.publish(topics.part("agent-0"), encode_part(topics, items))

        return handle

    clean = run_inprocess(cfg, arrivals=SCENE)
    rec = run_inprocess(cfg, arrivals=SCENE, nodes=[attacker])
    summary = build_summary(rec, wall_s=0.0, transport="test")
    assert summary["v2x_dropped_total"] == len(forged) and summary["safe"]["safe"]
    key = lambda r: (r.vehicle_id, r.enter_junction_s, r.exit_s)  # noqa: E731
    assert sorted(map(key, rec.vehicles.values())) == sorted(map(key, clean.vehicles.values()))


def test_strategies_without_a_manager_have_none_in_their_ticks():
    seen: list[tuple[str, ...]] = []

    def tap(d):
        if d.kind == "sample" and d.topic.endswith("/tick"):
            seen.append(decode(d.payload).hosts)

    run_inprocess(RunConfig(strategy="rwa", rate_veh_per_lane_h=0, duration_s=1, agents=2), arrivals=[], tap=tap)
    assert seen and all(h == ("agent-0", "agent-1") for h in seen)
    seen.clear()
    run_inprocess(RunConfig(strategy="aim", rate_veh_per_lane_h=0, duration_s=1, agents=2), arrivals=[], tap=tap)
    assert seen and all(h == ("agent-0", "agent-1", "intersection-manager") for h in seen)
