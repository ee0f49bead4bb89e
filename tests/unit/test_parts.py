"""A part of a tick as one sample, and the clock's relay of the parts in its next tick
(shared.protocol.parts): what goes in comes out under its own keys, byte for byte; a part may
carry only its publisher's frame, V2X and checkpoint messages, a relay only frames and V2X."""

from __future__ import annotations

import logging

import msgpack
import pytest

from shared.protocol.acceptance import KEY_MISMATCH, Violations
from shared.protocol.messages import SCHEMA_VERSION, V2X, Checkpoint, Encoder, End, Frame, Tick, encode
from shared.protocol.parts import (
    PartReader,
    RelayMemo,
    decode_items,
    decode_relay,
    encode_part,
    encode_relay,
    is_relay,
    payloads_in,
)
from shared.protocol.topics import CKPT, FRAME, Topics
from shared.protocol.topics import V2X as V2X_CHANNEL

T = Topics("run-1")
log = logging.getLogger("test.parts")


def items_of(host: str) -> list[tuple[str, bytes]]:
    v2x = V2X("release", 3, 7, (8,), 0, ())
    return [
        (T.v2x_of(host, v2x.kind, v2x.sender), encode(v2x)),
        (T.frame(host), encode(Frame(3, host, (), (), 1))),
        (T.checkpoint(host), encode(Checkpoint(3, host, host, b"\x90"))),
    ]


def forged_part(items: list[tuple[str, str | bytes]]) -> bytes:
    """A part built by hand, as a forger would: keys relative to the run's root."""
    rel = [(k.removeprefix(T.root + "/"), p) for k, p in items]
    return msgpack.packb([SCHEMA_VERSION, 8, rel], use_bin_type=True)


def reader(*channels: str) -> PartReader:
    return PartReader(T, Violations(log), log, channels or (V2X_CHANNEL, FRAME, CKPT))


def test_a_part_gives_back_its_messages_in_order_byte_for_byte():
    items = items_of("agent-0")
    assert reader().expand(T.part("agent-0"), encode_part(T, items)) == items


def test_a_reader_skips_the_channels_it_does_not_read():
    items = items_of("agent-0")
    payload = encode_part(T, items)
    assert reader(FRAME, CKPT).expand(T.part("agent-0"), payload) == items[1:]
    assert reader(V2X_CHANNEL, FRAME).expand(T.part("agent-0"), payload) == items[:2]


def test_any_other_sample_is_handed_on_as_it_is():
    topic, payload = items_of("agent-0")[1]
    assert reader().expand(topic, payload) == [(topic, payload)]


def test_items_under_another_publisher_or_channel_are_violations():
    r = reader()
    forged = [
        *items_of("agent-1"),  # another process's keys inside agent-0's part
        (T.tick, b"x"),  # a control key
        (T.part("agent-0"), b"x"),  # a part inside a part
        ("bogus/agent-0", b"x"),  # not a channel of the layout
        ("", b"x"),  # the root itself
    ]
    own = items_of("agent-0")[1]
    assert r.expand(T.part("agent-0"), forged_part([*forged, own])) == [own]
    assert r.violations.by_kind == {KEY_MISMATCH: len(forged)}


def test_a_part_key_must_name_one_publisher():
    r = reader()
    assert r.expand(f"{T.parts}/agent-0/more", encode_part(T, items_of("agent-0"))) == []
    assert r.violations.by_kind == {KEY_MISMATCH: 1}


@pytest.mark.parametrize(
    "payload",
    [
        b"\xc1",  # not msgpack
        msgpack.packb([SCHEMA_VERSION + 1, 8, []]),  # another schema version
        msgpack.packb([SCHEMA_VERSION, 2, []]),  # another type code
        msgpack.packb([SCHEMA_VERSION, 8, [["frame/agent-0"]]]),  # an item without payload
        forged_part([("frame/agent-0", "text")]),  # a str payload
        msgpack.packb([SCHEMA_VERSION, 8, {"a": 1}]),  # items not an array
    ],
)
def test_a_malformed_part_is_refused(payload):
    with pytest.raises(Exception, match="part|msgpack"):
        decode_items(payload)
    assert reader().expand(T.part("agent-0"), payload) is None


def test_encode_refuses_keys_of_another_run():
    with pytest.raises(ValueError, match="not a key of run"):
        encode_part(T, [(Topics("run-2").frame("agent-0"), b"x")])
    with pytest.raises(ValueError, match="carries only"):
        PartReader(T, Violations(log), log, ("tick",))


# --- the clock's relay of the parts in its next Tick ----------------------------------------------
def tick_payload(k: int = 4) -> bytes:
    return encode(Tick(k, k * 0.1, ("agent-0", "agent-1"), (), (), 2, 1))


def test_a_relay_gives_back_its_items_then_the_tick():
    items = items_of("agent-0")[:2] + items_of("agent-1")[:2]  # V2X and frames of two processes
    payload = encode_relay(T, tick_payload(), items)
    assert is_relay(payload) and not is_relay(tick_payload())
    assert reader().expand(T.tick, payload) == [*items, (T.tick, tick_payload())]
    assert reader(FRAME).expand(T.tick, payload) == [items[1], items[3], (T.tick, tick_payload())]
    assert payloads_in(T.tick, payload) == [p for _, p in items] + [tick_payload()]
    end = encode(End(9, True, ()))
    assert reader().expand(T.end, encode_relay(T, end, items)) == [*items, (T.end, end)]


def test_a_bare_tick_is_handed_on_as_it_is():
    assert reader().expand(T.tick, tick_payload()) == [(T.tick, tick_payload())]


def test_a_relay_carries_no_checkpoint_nor_control_message():
    r = reader()
    ckpt = items_of("agent-0")[2]
    forged = [ckpt, (T.takeover, b"x"), (T.frames + "/", b"x")]  # a checkpoint, a control key, no publisher
    frame = items_of("agent-1")[1]
    assert r.expand(T.tick, encode_relay(T, tick_payload(), [*forged, frame])) == [frame, (T.tick, tick_payload())]
    assert r.violations.by_kind == {KEY_MISMATCH: len(forged)}


def test_a_relay_only_counts_on_the_control_keys():
    """On a frame key a relay is not one: handed on, and refused by decoding as no message."""
    payload = encode_relay(T, tick_payload(), items_of("agent-0")[:2])
    assert reader().expand(T.frame("agent-0"), payload) == [(T.frame("agent-0"), payload)]


def test_a_reader_that_reads_no_parts_skips_them():
    payload = encode_part(T, items_of("agent-0"))
    r = PartReader(T, Violations(log), log, (V2X_CHANNEL, FRAME), parts=False)
    assert r.expand(T.part("agent-0"), payload) == [] and r.violations.total == 0


def test_a_malformed_relay_is_refused():
    bad = msgpack.packb([SCHEMA_VERSION, 9, "not bytes", []])
    assert is_relay(bad)
    with pytest.raises(Exception, match="control message must be bytes"):
        decode_relay(bad)
    assert reader().expand(T.tick, bad) is None


def test_a_nodes_kept_packer_gives_the_same_parts_and_relays():
    enc = Encoder()
    items = items_of("agent-0") + items_of("agent-1")
    for _ in range(2):  # the packer is used again
        assert encode_part(T, items, enc) == encode_part(T, items) == forged_part(items)
        assert encode_relay(T, tick_payload(), items, enc) == encode_relay(T, tick_payload(), items)


# --- the relays' expansions shared in one process (an in-process run) -----------------------------
def test_readers_sharing_a_relay_memo_expand_as_each_would_alone():
    """A second reader of the same channels gets the first's expansion (the same item payload
    objects); one of other channels, or a relay under another key, expands for itself; a relay
    whose expansion counted a violation is not kept, so every reader counts it."""
    memo = RelayMemo()
    items = items_of("agent-0")[:2] + items_of("agent-1")[:2]
    payload = encode_relay(T, tick_payload(), items)
    first, second, frames_only = reader(V2X_CHANNEL, FRAME), reader(V2X_CHANNEL, FRAME), reader(FRAME)
    for r in (first, second, frames_only):
        r.relays = memo
    alone = reader(V2X_CHANNEL, FRAME).expand(T.tick, payload)
    got = first.expand(T.tick, payload)
    assert got == alone == [*items, (T.tick, tick_payload())]
    again = second.expand(T.tick, payload)
    assert again is got  # kept: not expanded again
    assert frames_only.expand(T.tick, payload) == reader(FRAME).expand(T.tick, payload) != got
    end = encode(End(9, True, ()))
    assert second.expand(T.end, encode_relay(T, end, items)) == [*items, (T.end, end)]

    forged = encode_relay(T, tick_payload(), [items_of("agent-0")[2], *items])  # a checkpoint: a violation
    for r in (first, second):
        assert r.expand(T.tick, forged) == [*items, (T.tick, tick_payload())]
        assert r.violations.by_kind == {KEY_MISMATCH: 1}


def test_a_relay_memo_keeps_the_last_relays():
    memo = RelayMemo(capacity=2)
    r = reader()
    r.relays = memo
    payloads = [encode_relay(T, tick_payload(k), items_of("agent-0")[:2]) for k in (4, 5, 6)]
    first = [r.expand(T.tick, p) for p in payloads]
    assert r.expand(T.tick, payloads[2]) is first[2] and r.expand(T.tick, payloads[1]) is first[1]
    assert r.expand(T.tick, payloads[0]) is not first[0]  # let go: expanded again, equal
    assert r.expand(T.tick, payloads[0]) == first[0]
    with pytest.raises(ValueError, match="at least 1"):
        RelayMemo(capacity=0)
