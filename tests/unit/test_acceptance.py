"""The acceptance rules every node applies (shared.protocol.acceptance, issue 17), one by one, and
that what they accept does not depend on the order in which messages arrive."""

from __future__ import annotations

import itertools
import logging

import pytest

from shared.model.records import VehicleRecord
from shared.protocol.acceptance import Acceptance
from shared.protocol.messages import V2X, Checkpoint, Frame, Takeover, Tick, encode
from shared.protocol.topics import MANAGER_HOST, Topics

T = Topics("r")
LOG = logging.getLogger("test.acceptance")
MANAGER_ID = -1


def rec(vid: int) -> VehicleRecord:
    return VehicleRecord(vid, 3, "S", 10.0, 5.0, 0.0, None)


def tick(k: int, hosts=("agent-0", "agent-1")) -> tuple[str, Tick]:
    return T.tick, Tick(k, k * 0.1, hosts, (), (), 0, 0)


def frame(k: int, host: str, vids=(), publisher: str | None = None, sent: int = 0) -> tuple[str, Frame]:
    return T.frame(publisher or host), Frame(k, host, tuple(rec(v) for v in vids), (), sent)


def v2x(k: int, sender: int, publisher: str, seq: int = 0, kind: str = "release") -> tuple[str, V2X]:
    return T.v2x_of(publisher, kind, sender), V2X(kind, k, sender, (1,), seq, ())


def feed(a: Acceptance, *deliveries) -> list:
    out = []
    for topic, msg in deliveries:
        out += [m for m, _ in a.admit(topic, msg, encode(msg))]
    return out


def fresh() -> Acceptance:
    return Acceptance(T, LOG, MANAGER_ID)


def test_a_clean_sequence_is_accepted_whole():
    a = fresh()
    msgs = [tick(1), frame(1, "agent-0", [7]), frame(1, "agent-1", [8]), tick(2), v2x(2, 7, "agent-0")]
    assert feed(a, *msgs) == [m for _, m in msgs]
    assert a.violations.total == 0


@pytest.mark.parametrize(
    "topic, msg",
    [
        (T.v2x + "/release/7", V2X("release", 2, 7, (1,), 0, ())),  # the old layout: no publisher
        (T.v2x_of("agent-0", "release", 8), V2X("release", 2, 7, (1,), 0, ())),  # another sender
        (T.v2x_of("agent-0", "plan", 7), V2X("release", 2, 7, (1,), 0, ())),  # another kind
        (T.frame("agent-0"), V2X("release", 2, 7, (1,), 0, ())),  # a V2X message as a frame
        (T.tick + "/agent-0", Tick(2, 0.2, ("agent-0",), (), (), 0, 0)),
        (T.checkpoint("agent-0"), Checkpoint(1, "agent-0", "agent-1", b"")),  # another sender
        ("rowsim/other-run/tick", Tick(2, 0.2, ("agent-0",), (), (), 0, 0)),
    ],
)
def test_a_key_that_disagrees_with_its_payload_is_a_violation(topic, msg):
    a = fresh()
    feed(a, tick(1), frame(1, "agent-0", [7]), frame(1, "agent-1", [8]))
    assert feed(a, (topic, msg)) == []
    assert dict(a.violations.by_kind) == {"key_mismatch": 1}


def test_ticks_come_in_turn():
    a = fresh()
    feed(a, tick(1))
    assert feed(a, tick(4, ("agent-0",))) == []  # a forged Tick k+3
    assert feed(a, tick(1)) == []  # an identical copy: harmless
    assert a.violations.total == 1 and a.violations.by_kind["tick_out_of_turn"] == 1
    assert feed(a, tick(1, ("agent-0",))) == []  # a second, different Tick 1
    assert a.violations.by_kind["contradicting_tick"] == 1 and 1 in a.contradicted
    assert len(feed(a, tick(2))) == 1  # the real next one is still believed


def test_a_second_different_frame_contradicts_and_an_identical_one_is_harmless():
    a = fresh()
    feed(a, tick(1), frame(1, "agent-0", [7]))
    assert feed(a, frame(1, "agent-0", [7])) == [] and a.violations.total == 0 and a.duplicates == 1
    assert feed(a, frame(1, "agent-0", [7, 9])) == []
    assert dict(a.violations.by_kind) == {"contradicting_frame": 1} and a.contradicted == {1}


def test_frames_of_unlisted_parts_and_of_the_far_future_are_violations():
    a = fresh()
    feed(a, tick(1))
    assert feed(a, frame(1, "agent-9")) == []
    assert feed(a, frame(1 + 21, "agent-0")) == []  # beyond FUTURE_TICKS
    assert dict(a.violations.by_kind) == {"unlisted_frame": 1, "future_tick": 1}


def test_a_part_published_by_another_process_needs_the_takeover_whatever_the_order():
    takeover = (T.takeover, Takeover(2, "agent-1", "agent-1", "agent-0", ()))
    redone = frame(2, "agent-1", [8], publisher="agent-0")
    base = [tick(1), frame(1, "agent-0", [7]), frame(1, "agent-1", [8]), tick(2)]
    for order in ([takeover, redone], [redone, takeover]):
        a = fresh()
        out = feed(a, *base, *order)
        assert redone[1] in out and a.violations.total == 0
    a = fresh()
    assert redone[1] not in feed(a, *base, redone, tick(3))  # no takeover: held, never accepted
    a.forget_before(3)
    assert dict(a.violations.by_kind) == {"unauthorized": 1}


def test_v2x_senders_are_the_vehicles_their_publisher_hosts():
    a = fresh()
    feed(a, tick(1), frame(1, "agent-0", [7]), frame(1, "agent-1", [8]), tick(2))
    good, of_the_other, made_up = v2x(2, 7, "agent-0"), v2x(2, 8, "agent-0"), v2x(2, 900_000, "agent-1")
    assert feed(a, good, of_the_other, made_up) == [good[1]]
    a.forget_before(3)
    assert dict(a.violations.by_kind) == {"unhosted_sender": 2}


def test_a_v2x_message_before_the_frame_that_hosts_its_sender_is_held_then_accepted():
    msgs = [tick(1), frame(1, "agent-0", [7]), tick(2), v2x(2, 7, "agent-0")]
    for order in itertools.permutations(msgs[1:]):
        a = fresh()
        out = feed(a, msgs[0], *order)
        assert msgs[3][1] in out and a.violations.total == 0, order


def test_an_adopter_sends_for_the_vehicles_it_adopted_then_and_after():
    a = fresh()
    feed(a, tick(1), frame(1, "agent-0", [7]), frame(1, "agent-1", [8]), tick(2))
    feed(a, (T.takeover, Takeover(2, "agent-1", "agent-1", "agent-0", ())))
    redone = v2x(2, 8, "agent-0")  # agent-1's vehicle, in its redone part of tick 2
    assert feed(a, redone) == [redone[1]]
    feed(a, frame(2, "agent-0", [7]), frame(2, "agent-1", [8], publisher="agent-0"), tick(3, ("agent-0",)))
    after = v2x(3, 8, "agent-0")  # hosted by agent-0 from then on
    assert feed(a, after) == [after[1]] and a.violations.total == 0


def test_only_the_manager_sends_as_the_manager():
    a = fresh()
    both = ("agent-0", MANAGER_HOST)
    feed(a, tick(1, both), frame(1, "agent-0", [7]), frame(1, MANAGER_HOST), tick(2, both))
    ok = v2x(2, MANAGER_ID, MANAGER_HOST, kind="aim_confirm")
    assert feed(a, ok, v2x(2, 7, MANAGER_HOST), v2x(2, MANAGER_ID, "agent-0")) == [ok[1]]
    a.forget_before(3)
    assert a.violations.by_kind["unhosted_sender"] == 2


def test_a_new_message_of_a_closed_tick_is_late():
    a = fresh()
    feed(a, tick(1), frame(1, "agent-0", [7]), frame(1, "agent-1", [8]), tick(2), v2x(2, 7, "agent-0"))
    a.close(2)
    assert feed(a, v2x(2, 7, "agent-0")) == [] and a.violations.total == 0  # a copy: harmless
    assert feed(a, v2x(2, 7, "agent-0", seq=5)) == []
    assert dict(a.violations.by_kind) == {"late": 1}


def test_an_agent_host_never_steps_on_a_contradicted_tick():
    """Two different frames of agent-1 for tick 1: which is true cannot be told without the
    router's access control, so agent-0 does not step tick 2 (the run then fails loudly)."""
    from services.vehicle_agent.host import AgentHost
    from shared.bus import MemoryNetwork, Sample
    from shared.config import RunConfig

    bus = MemoryNetwork().bus()
    host = AgentHost(RunConfig(strategy="rss", rate_veh_per_lane_h=0, duration_s=1), bus, "r", "agent-0")
    host.start()

    def deliver(topic, msg) -> None:
        host.handle(Sample(topic, encode(msg)))
        while (own := bus.receive(timeout_s=0)) is not None:  # what it published itself
            host.handle(own)

    deliver(*tick(1))
    deliver(*frame(1, "agent-1", [8]))
    deliver(*frame(1, "agent-1", [8, 9]))  # the forged copy (or the true one: nobody can tell)
    deliver(T.tick, Tick(2, 0.2, ("agent-0", "agent-1"), (), (), 2, 0))
    assert host.next_tick == 2 and host.violations.by_kind["contradicting_frame"] == 1
    assert 2 in host.ticks, "it stepped tick 2 on a contradicted tick 1"


def test_a_flood_of_messages_waiting_to_be_judged_is_capped(monkeypatch):
    import shared.protocol.acceptance as acceptance

    monkeypatch.setattr(acceptance, "MAX_HELD", 3)
    a = fresh()
    feed(a, tick(1), tick(2))
    feed(a, *(v2x(2, 900_000, "agent-0", seq=i) for i in range(5)))  # nobody's vehicle: held, then dropped
    assert dict(a.violations.by_kind) == {"held_overflow": 2}
    a.forget_before(3)
    assert dict(a.violations.by_kind) == {"held_overflow": 2, "unhosted_sender": 3}


def test_keys_are_judged_the_same_past_the_key_memo(monkeypatch):
    """Each node keeps the keys it read back; with more distinct keys than it keeps (vehicles come
    and go; a flood of forged keys) every message is still judged by its own key."""
    monkeypatch.setattr("shared.protocol.acceptance.KEY_MEMO", 4)
    a = fresh()
    vids = list(range(10, 20))
    feed(a, tick(1), frame(1, "agent-0", vids), frame(1, "agent-1", [8]), tick(2))
    honest = [v2x(2, v, "agent-0") for v in vids]
    forged = [(T.v2x_of("agent-0", "release", v + 100), V2X("release", 2, v, (1,), 1, ())) for v in vids]
    for _ in range(2):  # the second time round, some keys are memoised and some were forgotten
        a._v2x.clear()
        assert feed(a, *honest) == [m for _, m in honest]
        assert feed(a, *forged) == []
    assert dict(a.violations.by_kind) == {"key_mismatch": 2 * len(vids)}
    assert len(a._keys) <= 4


def _kept_ticks(a: Acceptance) -> set[int]:
    """Every tick any table of ``a`` keeps something of."""
    tables = (a._ticks, a._adopters, a._frames, a._v2x, a._senders, a._held)
    return {k for table in tables for k in table} | a._closed


@pytest.mark.parametrize("step", [1, 2, 64, 65, 500], ids=lambda s: f"step{s}")
def test_forgetting_keeps_nothing_of_the_ticks_before_and_everything_after(step):
    # forget_before looks kept ticks up by key over short stretches and scans over long ones
    # (_FORGET_BY_KEY = 64): both leave exactly the ticks from the new floor on
    a = fresh()
    last = 0
    for k in range(1, 600):
        feed(a, tick(k), frame(k, "agent-0", [7]), frame(k, "agent-1", [8]), v2x(k, 7, "agent-0", seq=k))
        feed(a, frame(k + 1, "agent-0", [7], publisher="agent-1"))  # held: not its part (yet)
        a.adopt(k + 1, "agent-1", "agent-0")
        a.close(k - 1)
        if k % step == 0:
            a.forget_before(k - 1)
            last = a.floor
            assert last == max(1, k - 1)
            assert min(_kept_ticks(a)) == last  # nothing before the floor, the floor's own kept
            assert k in a._ticks and k in a._frames and k + 1 in a._adopters and k + 1 in a._held
            assert k in a._v2x or k == 1  # (a V2X message of tick 1 has no frame of tick 0 to be sent by)
    assert a.floor == last > 400
    assert a.violations.total > 0  # the held frames of forgotten ticks were judged, never accepted


def test_a_takeover_or_a_close_of_a_forgotten_tick_keeps_nothing():
    a = fresh()
    feed(a, tick(1), tick(2), tick(3))
    a.forget_before(3)
    a.adopt(1, "agent-0", "agent-1")
    a.close(2)
    feed(a, (T.takeover, Takeover(2, "agent-0", "agent-0", "agent-1", ())))
    assert min(_kept_ticks(a)) >= 3
