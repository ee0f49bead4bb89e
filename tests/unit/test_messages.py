import math

import msgpack
import pytest

from shared.model.records import VehicleEvent, VehicleRecord
from shared.protocol import topics
from shared.protocol.messages import (
    _TYPES,
    SCHEMA_VERSION,
    V2X,
    ArrivalInfo,
    Checkpoint,
    DecodeMemo,
    End,
    Frame,
    MessageError,
    RunInfo,
    Spawn,
    Takeover,
    Tick,
    decode,
    encode,
)
from shared.protocol.topics import Topics

SAMPLES = [
    Tick(
        3,
        0.30000000000000004,
        ("agent-0", "agent-1"),
        (ArrivalInfo(4, 5, "L", 0.21),),
        (Spawn(4, "agent-0", 5, "L", 0.21, 5.0),),
        2,
        0,
    ),
    Frame(
        3,
        "agent-1",
        (VehicleRecord(1, 3, "S", 12.5, 9.8, -2.0, None), VehicleRecord(2, 7, "R", 197.0, 0.0, 0.0, 12.3)),
        (VehicleEvent(1, "exit", 0.25, "", 3.5),),
        1,
    ),
    V2X("intent", 9, 4, (1, 2, 3), 0, ("L", 12.0)),
    End(12000, False, (5, 6)),
    RunInfo('{"strategy": "rss"}', 2),
    Checkpoint(3, "agent-1", "agent-0", b"\x01\x02"),
    Takeover(3, "agent-1", "agent-1", "agent-0", (b"\x01", b"")),
]


def test_the_samples_cover_every_message_type():
    assert {type(m) for m in SAMPLES} == set(_TYPES.values())


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda m: type(m).__name__)
def test_round_trip(msg):
    assert decode(encode(msg)) == msg


def test_records_keep_their_type():
    f = decode(encode(SAMPLES[1]))
    assert isinstance(f.records[0], VehicleRecord) and f.records[0].movement == "S"


@pytest.mark.parametrize(
    "payload, reason",
    [
        (b"\xc1garbage", "not msgpack"),
        (msgpack.packb([99, 1]), "schema version"),
        (msgpack.packb([SCHEMA_VERSION, 42]), "unknown message type"),
        (msgpack.packb([SCHEMA_VERSION, 4, 1]), "needs 3 fields"),
        (msgpack.packb({"a": 1}), "envelope"),
        (msgpack.packb([SCHEMA_VERSION, 2, 1, "h", [[1, 2, "S", 1.0, 1.0, 0.0, None]], [], 0]), "bad lane"),
        (msgpack.packb([SCHEMA_VERSION, 2, 1, "h", [[1, 3, "S", math.nan, 1.0, 0.0, None]], [], 0]), "finite"),
        (msgpack.packb([SCHEMA_VERSION, 2, 1, "h", [[1, 3, "S", 1.0]], [], 0]), "array of 7"),
        (msgpack.packb([SCHEMA_VERSION, 2, "one", "h", [], [], 0]), "tick must be an integer"),
        (msgpack.packb([SCHEMA_VERSION, 4, 1, 1, []]), "drained must be a boolean"),
    ],
)
def test_malformed_payloads_raise_clear_errors(payload, reason):
    with pytest.raises(MessageError, match=reason):
        decode(payload)


@pytest.mark.parametrize("vid", [0, 7, (1 << 61) - 1, 1 << 61, (1 << 61) + 1, (1 << 63) - 1, -5])
def test_a_record_decodes_the_same_either_side_of_the_fast_paths_id_bound(vid):
    """Ids up to 2**61 take the record's fast path, larger ones (up to int64's largest) the checked
    one: both give the same VehicleRecord."""
    raw = msgpack.packb([SCHEMA_VERSION, 2, 1, "h", [[vid, 3, "S", 1.5, 2.0, 0.0, None]], [], 0])
    (r,) = decode(raw).records
    assert r == VehicleRecord(vid, 3, "S", 1.5, 2.0, 0.0, None) and type(r) is VehicleRecord


@pytest.mark.parametrize("lane", [-1, 0, 2, 4, 8, 9, 1 << 40, True, 3.0])
def test_a_record_on_a_lane_that_is_not_inbound_is_refused(lane):
    raw = msgpack.packb([SCHEMA_VERSION, 2, 1, "h", [[1, lane, "S", 1.5, 2.0, 0.0, None]], [], 0])
    with pytest.raises(MessageError, match="bad lane"):
        decode(raw)


def test_a_record_id_beyond_int64_is_refused():
    raw = msgpack.packb([SCHEMA_VERSION, 2, 1, "h", [[1 << 63, 3, "S", 1.5, 2.0, 0.0, None]], [], 0])
    with pytest.raises(MessageError, match="vehicle_id"):
        decode(raw)


def test_integer_fields_where_floats_are_expected_are_accepted():
    raw = msgpack.packb([SCHEMA_VERSION, 2, 1, "h", [[1, 3, "S", 1, 2, 0, None]], [], 0])
    assert decode(raw).records[0].s_m == 1.0


def test_topics_reject_bad_run_ids():
    assert Topics("abc").frame("h1") == "rowsim/abc/frame/h1"
    for bad in ("", "a/b", "x*", "$y"):
        with pytest.raises(ValueError):
            Topics(bad)


def test_topics_parse_reads_back_every_key_it_builds():
    t = Topics("run-1")
    assert t.run_id == "run-1" and t.root == f"{topics.ROOT}/run-1"
    assert topics.parse(t.info) == ("run-1", topics.INFO, "")
    assert topics.parse(t.frame("agent-0")) == ("run-1", topics.FRAME, "agent-0")
    assert topics.parse(t.v2x_of("agent-1", "plan", 7)) == topics.Key("run-1", topics.V2X, "agent-1/plan/7")
    assert topics.parse(t.v2x_of("agent-1", "plan", 7)).publisher == "agent-1"
    assert topics.parse(t.alive_of("h")).channel == topics.ALIVE
    for other in ("rowsim", "rowsim/run-1", "other/run-1/tick", "rowsim//tick", "rowsim/run-1/", "test/alive/pub"):
        assert topics.parse(other) is None, other


class _Log:
    def __init__(self) -> None:
        self.warnings: list[str] = []

    def warning(self, fmt: str, *args) -> None:
        self.warnings.append(fmt % args)


def test_decode_memo_decodes_each_payload_once_and_hands_the_same_message():
    memo, log = DecodeMemo(capacity=3), _Log()
    payloads = [encode(m) for m in SAMPLES]
    first = [memo.decode_or_log(bytes(p), "t", log) for p in payloads[:3]]
    assert first == SAMPLES[:3]
    again = [memo.decode_or_log(bytes(p), "t", log) for p in payloads[:3]]  # equal bytes, other objects
    assert all(a is b for a, b in zip(first, again))
    memo.decode_or_log(payloads[3], "t", log)  # a fourth: the oldest is let go, decoded anew (equal, not the same)
    assert memo.decode_or_log(payloads[0], "t", log) == SAMPLES[0]
    assert memo.decode_or_log(payloads[0], "t", log) is not first[0]
    assert not log.warnings


def test_decode_memo_logs_a_malformed_payload_every_time():
    memo, log = DecodeMemo(), _Log()
    assert memo.decode_or_log(b"\xc1", "bad/topic", log) is None
    assert memo.decode_or_log(b"\xc1", "bad/topic", log) is None
    assert len(log.warnings) == 2 and "bad/topic" in log.warnings[0]


def test_decode_memo_needs_room():
    with pytest.raises(ValueError, match="capacity"):
        DecodeMemo(capacity=0)
