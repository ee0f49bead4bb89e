"""What a node's own message decodes to, known without decoding it (an in-process run's
DecodeMemo.encode): it must be exactly what decode(encode(m)) gives — same values, same types all
the way down — or nothing, never something else."""

import enum
import math
import random

import numpy as np
import pytest
from test_messages import SAMPLES

from shared.model.records import VehicleEvent, VehicleRecord
from shared.protocol.messages import (
    V2X,
    DecodeMemo,
    Encoder,
    End,
    Frame,
    MessageError,
    RunInfo,
    as_decoded,
    decode,
    encode,
    same_message,
)


class Lane(enum.IntEnum):
    N = 3


class Move(str, enum.Enum):
    S = "S"


def _decoded_or_none(m):
    try:
        return decode(encode(m))
    except MessageError:
        return None


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda m: type(m).__name__)
def test_every_sample_is_known_as_it_decodes(msg):
    known = as_decoded(msg)
    assert known is not None and same_message(known, decode(encode(msg)))


def test_same_message_tells_apart_what_equality_takes_for_equal():
    assert same_message((1, 2.0, "a", None, (b"x",)), (1, 2.0, "a", None, (b"x",)))
    assert not same_message(1, 1.0)
    assert not same_message(0.0, -0.0)
    assert not same_message(True, 1)
    assert not same_message((1, 2), [1, 2])
    assert not same_message(VehicleRecord(1, 3, "S", 1.0, 2.0, 0.0, None), (1, 3, "S", 1.0, 2.0, 0.0, None))
    assert not same_message({"a": 1, "b": 2}, {"b": 2, "a": 1})  # the order of a map is kept on the wire


def test_records_from_plain_tuples_become_vehicle_records():
    frame = Frame(4, "agent-0", ((1, 3, "S", 12.5, 9.8, -2.0, None), (2, 7, "L", 0.0, 0.0, 0.0, 3.5)), (), 0)
    known = as_decoded(frame)
    assert known is not None and same_message(known, decode(encode(frame)))
    assert all(type(r) is VehicleRecord for r in known.records)


@pytest.mark.parametrize(
    "record",
    [
        (1, 3, "S", np.float64(12.5), 9.8, 0.0, None),  # packs as a float, decodes as one
        (1, Lane.N, "S", 12.5, 9.8, 0.0, None),  # packs as an int
        (1, 3, Move.S, 12.5, 9.8, 0.0, None),  # packs as a str
        (1, 3, "S", 12, 9.8, 0.0, None),  # an int where a float goes: decoding makes it a float
    ],
    ids=["numpy-float", "int-enum", "str-enum", "int-for-float"],
)
def test_a_field_of_another_type_is_never_kept_as_it_is(record):
    frame = Frame(4, "agent-0", (record,), (), 0)
    known, real = as_decoded(frame), decode(encode(frame))
    assert known is None or same_message(known, real)
    assert all(type(x) in (int, float, str, type(None)) for x in real.records[0].fields())


@pytest.mark.parametrize(
    "record",
    [
        (1, 3, "S", math.nan, 9.8, 0.0, None),
        (1, 3, "S", 1.0, math.inf, 0.0, None),
        (True, 3, "S", 1.0, 2.0, 0.0, None),
        (1, 2, "S", 1.0, 2.0, 0.0, None),  # lane 2 is not inbound
        (1, 3, "U", 1.0, 2.0, 0.0, None),
        (1, 3, "S", 1.0, 2.0, 0.0),
    ],
)
def test_what_decoding_refuses_is_not_known(record):
    frame = Frame(4, "agent-0", (record,), (), 0)
    with pytest.raises(MessageError):
        decode(encode(frame))
    assert as_decoded(frame) is None


def test_bodies_of_lists_and_maps_are_known_as_tuples_and_dicts():
    m = V2X("plan", 3, 7, (1, 2), 0, ([1, [2.5, "x"]], {"a": [1, 2], "b": None}, b"\x00"))
    known = as_decoded(m)
    assert known is not None and same_message(known, decode(encode(m)))
    assert known.body == ((1, (2.5, "x")), {"a": (1, 2), "b": None}, b"\x00")
    assert as_decoded(V2X("plan", 3, 7, (1,), 0, ({1: "int key"},))) is None  # decoding refuses it
    with pytest.raises(MessageError):
        decode(encode(V2X("plan", 3, 7, (1,), 0, ({1: "int key"},))))


def _value(rng: random.Random, depth: int = 0):
    kinds = ["int", "float", "str", "none", "bool", "bytes", "npfloat", "enum"]
    if depth < 3:
        kinds += ["list", "tuple", "dict"]
    kind = rng.choice(kinds)
    if kind == "int":
        return rng.choice([0, 1, -1, 127, 128, 255, 256, 2**31, -(2**63), 2**63 - 1, rng.randint(-1000, 1000)])
    if kind == "float":
        return rng.choice([0.0, -0.0, 1.5, -2.25, 1e300, 5e-324, rng.uniform(-100, 100)])
    if kind == "str":
        return rng.choice(["", "a", "plan", "é", "日本"])
    if kind == "none":
        return None
    if kind == "bool":
        return rng.random() < 0.5
    if kind == "bytes":
        return bytes(rng.randrange(256) for _ in range(rng.randrange(4)))
    if kind == "npfloat":
        return np.float64(rng.uniform(-5, 5))
    if kind == "enum":
        return rng.choice([Lane.N, Move.S])
    items = [_value(rng, depth + 1) for _ in range(rng.randrange(4))]
    if kind == "list":
        return items
    if kind == "tuple":
        return tuple(items)
    return {rng.choice(["k", "v", "w", "x"]) + str(i): v for i, v in enumerate(items)}


def test_random_bodies_are_known_exactly_as_they_decode_or_not_at_all():
    rng = random.Random(20261224)
    kept = 0
    for _ in range(2000):
        m = V2X("k", rng.randrange(10), rng.randrange(10), (1,), 0, tuple(_value(rng) for _ in range(rng.randrange(4))))
        known, real = as_decoded(m), _decoded_or_none(m)
        if known is not None:
            kept += 1
            assert real is not None and same_message(known, real), m
    assert kept > 500  # most bodies are of exact types: the test is not vacuous


def test_the_memo_keeps_what_its_encodings_decode_to():
    memo = DecodeMemo(verify=True)
    frame = Frame(4, "agent-0", ((1, 3, "S", 12.5, 9.8, -2.0, None),), (VehicleEvent(1, "exit", 0.4, "", 3.0),), 0)
    payload = memo.encode(frame)
    assert payload == encode(frame)
    got = memo.decode_or_log(bytes(payload), "t", None)  # equal bytes, as a receiver gets them
    assert got is memo.decode_or_log(bytes(payload), "t", None)
    assert same_message(got, decode(payload))
    info = RunInfo('{"strategy": "rss"}', 2, "ab")
    assert same_message(memo.decode_or_log(memo.encode(info), "t", None), info)


def test_a_memo_told_not_to_keep_them_decodes_them():
    memo = DecodeMemo(known=False)
    frame = Frame(4, "agent-0", ((1, 3, "S", 12.5, 9.8, -2.0, None),), (), 0)
    payload = memo.encode(frame)
    assert payload == encode(frame) and len(memo._decoded) == 0


def test_an_encoder_gives_the_bytes_of_encode_even_after_a_failed_pack():
    enc = Encoder()
    for m in SAMPLES:
        assert enc.encode(m) == encode(m)
    with pytest.raises(OverflowError):
        enc.encode(End(1, False, (2**70,)))  # no int of msgpack's: nothing is left half packed
    assert [enc.encode(m) for m in SAMPLES] == [encode(m) for m in SAMPLES]
    with pytest.raises(MessageError, match="not a message type"):
        enc.encode((1, 2))
