"""Typed V2X bodies: each kind encodes as the tuple it always was, and decodes only from exactly
that shape — anything else is a MessageError, never an exception of another type."""

import math
from dataclasses import dataclass
from typing import ClassVar

import msgpack
import pytest

from shared.protocol import fields
from shared.protocol.bodies import Body, checked, decode_body, kinds
from shared.protocol.fields import MessageError
from shared.strategies import REGISTRY
from shared.strategies.mcts.bodies import PlanBody, Slot, StateShare
from shared.strategies.rwa.bodies import (
    IntentQuery,
    IntentReply,
    PlatoonAssign,
    PlatoonCheck,
    PlatoonInvite,
    PlatoonJoin,
    PlatoonQuery,
    PlatoonReply,
    Release,
    RowAssign,
    RowOverride,
    RowOverrideRefused,
    RowReply,
    RowRequest,
)

HUGE = (1 << 63, (1 << 64) - 1)  # msgpack carries them; no vehicle id or tick is one

#: one body of every kind, with the wire tuple it has always had
GOOD = [
    (IntentQuery("L"), ("L",)),
    (IntentReply("S"), ("S",)),
    (RowAssign(7, "negotiation"), (7, "negotiation")),
    (RowAssign(-1, "none"), (-1, "none")),
    (RowRequest(), ()),
    (RowReply(True), (True,)),
    (Release(), ()),
    (RowOverride(), ()),
    (RowOverrideRefused(), ()),
    (PlatoonQuery("L", (3, 4)), ("L", (3, 4))),
    (PlatoonReply("S", (5,)), ("S", (5,))),
    (PlatoonInvite("R"), ("R",)),
    (PlatoonJoin("R"), ("R",)),
    (PlatoonAssign("S", 7, "platoon"), ("S", 7, "platoon")),
    (PlatoonCheck(), ()),
    (StateShare(40, 3, "R", 150.25, 4.5), (40, 3, "R", 150.25, 4.5)),
    (PlanBody(39, (Slot(3, 3, "L", 12.5), Slot(1, 1, "S", 14.0))), (39, ((3, 3, "L", 12.5), (1, 1, "S", 14.0)))),
    (PlanBody(39, ()), (39, ())),
]


def wire(raw):
    """What a receiver's envelope decoder hands over: msgpack arrays as tuples."""
    return msgpack.unpackb(msgpack.packb(raw), use_list=False)


@pytest.mark.parametrize("body, raw", GOOD, ids=lambda x: type(x).__name__ if isinstance(x, Body) else "")
def test_bodies_encode_as_before_and_round_trip(body, raw):
    assert body.to_wire() == raw
    assert msgpack.packb(body.to_wire()) == msgpack.packb(raw)  # the same bytes on the wire
    back = type(body).from_wire(wire(body.to_wire()))
    assert back == body and type(back) is type(body)
    if isinstance(body, PlanBody):
        assert all(type(s) is Slot for s in back.slots)


def test_every_strategy_registers_the_kinds_it_sends():
    assert dict(REGISTRY["rss"].bodies) == {}
    assert set(REGISTRY["rwa"].bodies) == {
        "intent_query",
        "intent_reply",
        "row_assign",
        "row_request",
        "row_reply",
        "release",
        "row_override",
        "row_override_refused",
        *("platoon_query", "platoon_reply", "platoon_invite", "platoon_join", "platoon_assign", "platoon_check"),
    }
    assert set(REGISTRY["mcts"].bodies) == {"state_share", "plan"}


def shapes(good: tuple, types: tuple[str, ...]):
    """Malformed variants of a good wire tuple: wrong lengths, then each field replaced by values
    of its type that are not allowed and by values of other types."""
    yield "empty", ()
    yield "too short", good[:-1]
    yield "too long", (*good, 0)
    bad: dict[str, list[object]] = {
        "int": [True, 1.5, "1", math.inf, None, (1,), *HUGE],
        "float": [math.nan, math.inf, -math.inf, "1.0", True, None],
        "speed": [-1.0, 100.0, math.nan, math.inf],
        "lane": [2, 0, 9, "3", 3.0, True],
        "movement": ["U", "", "s", 1, None],
        "bool": [1, 0, "yes", None],
        "how": ["bogus", 1, None],
        "slots": ["slots", 5, None],
    }
    for i, t in enumerate(types):
        for v in bad[t]:
            yield f"field {i} = {v!r}", good[:i] + (v,) + good[i + 1 :]


SLOT = (3, 3, "L", 12.5)
BAD_SLOTS = [
    (math.inf, 3, "L", 12.5),  # a vehicle id that is a float (int(inf) would overflow)
    (-1, 3, "L", 12.5),
    (True, 3, "L", 12.5),
    ((1 << 64) - 1, 3, "L", 12.5),
    (3, 9, "L", 12.5),
    (3, 3, "X", 12.5),
    (3, 3, "L", math.nan),
    (3, 3, "L"),
    (*SLOT, 0),
    5,
    (),
]

CASES = [
    (IntentQuery, ("L",), ("movement",)),
    (IntentReply, ("L",), ("movement",)),
    (RowAssign, (7, "negotiation"), ("int", "how")),
    (RowReply, (True,), ("bool",)),
    (StateShare, (40, 3, "R", 150.25, 4.5), ("int", "lane", "movement", "float", "speed")),
    (PlanBody, (39, (SLOT,)), ("int", "slots")),
]


@pytest.mark.parametrize(
    "cls, good, types", CASES, ids=lambda x: x.kind if isinstance(x, type) and issubclass(x, Body) else ""
)
def test_every_malformed_shape_is_a_message_error(cls, good, types):
    cases = list(shapes(good, types))
    if cls is PlanBody:
        cases += [(f"slot {s!r}", (39, (SLOT, s))) for s in BAD_SLOTS]
    assert len(cases) > 5
    table = REGISTRY["mcts" if cls in (StateShare, PlanBody) else "rwa"].bodies
    for what, raw in cases:
        for decode in (cls.from_wire, lambda raw: decode_body(cls.kind, raw, table)):
            try:
                decode(wire(raw))
            except MessageError:
                continue
            pytest.fail(f"a {cls.kind} body with {what} was accepted: {raw!r}")


@pytest.mark.parametrize("cls", [RowRequest, Release, RowOverride, RowOverrideRefused])
def test_empty_bodies_take_nothing(cls):
    assert cls.from_wire(()) == cls()
    for raw in [(0,), (None,), ("x", 1)]:
        with pytest.raises(MessageError, match="array of 0"):
            cls.from_wire(raw)


def test_a_body_must_be_an_array():
    for raw in [None, 5, "L", ["L"], b"L"]:
        with pytest.raises(MessageError):
            IntentQuery.from_wire(raw)


def test_unknown_kinds_are_refused():
    with pytest.raises(MessageError, match="unknown V2X kind"):
        decode_body("state_share", (40, 3, "R", 1.0, 1.0), REGISTRY["rwa"].bodies)
    with pytest.raises(MessageError, match="unknown V2X kind"):
        decode_body("intent_query", ("L",), REGISTRY["rss"].bodies)


def test_errors_name_the_field_and_cut_long_values():
    with pytest.raises(MessageError, match=r"state_share\.speed_mps"):
        StateShare.from_wire((40, 3, "R", 1.0, -2.0))
    with pytest.raises(MessageError) as exc:
        IntentQuery.from_wire(("x" * 10_000,))
    assert len(str(exc.value)) < 300


def test_a_kinds_table_checks_its_classes():
    @dataclass(frozen=True)
    class Unchecked(Body):
        kind: ClassVar[str] = "unchecked"
        x: int

    @dataclass(frozen=True)
    class Twin(Body):
        kind: ClassVar[str] = "intent_query"
        movement: str = checked(fields.movement)

    with pytest.raises(TypeError, match="no checker"):
        kinds(Unchecked)
    with pytest.raises(TypeError, match="unique"):
        kinds(IntentQuery, Twin)


def test_envelope_integers_are_64_bits_too():
    with pytest.raises(MessageError, match="64 bits"):
        fields.integer((1 << 64) - 1, "sender")
    assert fields.integer(-(1 << 63), "x") == -(1 << 63)


@pytest.mark.parametrize("n", [0, 1, 257, (1 << 60) - 1, 1 << 60, (1 << 60) + 1, (1 << 63) - 1])
def test_envelope_integers_either_side_of_the_machine_word_bound(n):
    """``fields.integer`` compares small ints natively and the rest as before: the same answers."""
    for x in (n, -n, -(1 << 63)):
        assert fields.integer(x, "x") == x and type(fields.integer(x, "x")) is int
    for bad in (True, 1 << 63, -(1 << 63) - 1, 1.0, "1"):
        with pytest.raises(MessageError):
            fields.integer(bad, "x")
