"""A part of a tick as one sample to the clock, and the clock's relay of the parts in its next tick.

Each part a process plays in a tick (its own, or one it redoes after a takeover) sends V2X
messages, then its ``Frame``, then (when the run keeps them) its ``Checkpoint``. Published one by
one, every receiver woke once per message, the clock waited for two deliveries per process (frame
and checkpoint), and every process received every other process's frame and V2X messages: with N
processes, about N² deliveries a tick on the lockstep's critical path. So:

- **A part is one sample**, to the clock only, on ``part/<publisher>``
  (:meth:`~shared.protocol.topics.Topics.part`):
  ``msgpack([SCHEMA_VERSION, PART_CODE, [[key, payload], ...]])``, each ``payload`` the message's
  exact bytes as :func:`~shared.protocol.messages.encode` gives them and ``key`` its key in the
  run's layout, relative to the run's root (``frame/agent-0``, ``v2x/agent-0/plan/12``,
  ``ckpt/agent-0``), in the order they were sent.
- **The clock relays** every frame and V2X message (not the checkpoints) of the parts that reached
  it since its last ``Tick``, in arrival order, inside its next ``Tick`` (or its ``End``):
  ``msgpack([SCHEMA_VERSION, RELAY_CODE, tick_payload, [[key, payload], ...]])`` on the ``tick``
  (or ``end``) key. The agent processes, the intersection manager and the recorder subscribe to
  the ticks, not to the parts: one delivery a tick each.

A receiver hands each message on as if it had arrived alone under its key (:class:`PartReader`):
the relayed messages first, then the control message. So the acceptance rules (which judge the
key a message names: the publisher of a relayed frame is the process whose part carried it), the
barrier's counts, the recorder's byte counts and every result are those of the messages inside,
whatever the wrapping. The rules of the wrapping itself: a part may only carry messages under keys
naming its own publisher (the router's access control lets a process put only under
``part/<itself>``), on the frame, V2X and checkpoint channels; a relay only frames and V2X
messages (the router lets only the clock put on ``tick`` and ``end``). Any other item is a
protocol violation (``key_mismatch``), dropped.
"""

from __future__ import annotations

import logging
from collections import OrderedDict
from collections.abc import Iterable
from typing import Final

import msgpack

from shared.protocol.acceptance import KEY_MEMO, KEY_MISMATCH, Violations
from shared.protocol.fields import MessageError
from shared.protocol.messages import PART_CODE, RELAY_CODE, SCHEMA_VERSION, Encoder, packb
from shared.protocol.topics import CKPT, FRAME, PART, V2X, Topics, parse

#: The channels a part carries messages of; those a relay carries.
ITEM_CHANNELS: Final = frozenset((FRAME, V2X, CKPT))
RELAYED_CHANNELS: Final = frozenset((FRAME, V2X))
#: How a relay envelope begins (a 4-array, the schema version, the code): told apart from a bare Tick
_RELAY_HEAD: Final = msgpack.packb([SCHEMA_VERSION, RELAY_CODE, b"", []])[:3]


def _relative(topics: Topics, items: Iterable[tuple[str, bytes]]) -> list[tuple[str, bytes]]:
    cut = len(topics.root) + 1
    rel = []
    for key, payload in items:
        if not key.startswith(topics.root + "/"):
            raise ValueError(f"{key!r} is not a key of run {topics.run_id}")
        rel.append((key[cut:], payload))
    return rel


def encode_part(topics: Topics, items: Iterable[tuple[str, bytes]], encoder: Encoder | None = None) -> bytes:
    """The bytes of one part: ``items`` are (full key, encoded message), in the order sent.
    ``encoder``: a node's own, whose packer is kept (the same bytes)."""
    pack = packb if encoder is None else encoder.pack
    return pack([SCHEMA_VERSION, PART_CODE, _relative(topics, items)])


def encode_relay(
    topics: Topics, control: bytes, items: Iterable[tuple[str, bytes]], encoder: Encoder | None = None
) -> bytes:
    """The clock's ``Tick`` or ``End`` (its encoded bytes) with the relayed (full key, message) items."""
    pack = packb if encoder is None else encoder.pack
    return pack([SCHEMA_VERSION, RELAY_CODE, control, _relative(topics, items)])


def _items(raw) -> list[tuple[str, bytes]]:
    if not isinstance(raw, tuple):
        raise MessageError("a part's items must be an array")
    items = []
    for item in raw:
        if not (isinstance(item, tuple) and len(item) == 2 and type(item[0]) is str and type(item[1]) is bytes):
            raise MessageError(f"a part's item must be [key, bytes], got {item!r:.80}")
        items.append((item[0], item[1]))
    return items


def _unpack(payload: bytes, code: int, n: int) -> tuple:
    try:
        obj = msgpack.unpackb(payload, raw=False, use_list=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several unrelated types
        raise MessageError(f"not msgpack: {exc}") from None
    if not isinstance(obj, tuple) or len(obj) != n or obj[0] != SCHEMA_VERSION or obj[1] != code:
        raise MessageError(f"not a {'part' if code == PART_CODE else 'relay'} envelope of this schema version")
    return obj


def decode_items(payload: bytes) -> list[tuple[str, bytes]]:
    """The (relative key, payload) items of a part; :class:`MessageError` on anything else."""
    return _items(_unpack(payload, PART_CODE, 3)[2])


def decode_relay(payload: bytes) -> tuple[bytes, list[tuple[str, bytes]]]:
    """The control message's bytes and the (relative key, payload) items of a relay."""
    obj = _unpack(payload, RELAY_CODE, 4)
    if type(obj[2]) is not bytes:
        raise MessageError("a relay's control message must be bytes")
    return obj[2], _items(obj[3])


def is_relay(payload: bytes) -> bool:
    """Whether ``payload`` is a relay envelope (not a bare message)."""
    return payload[:3] == _RELAY_HEAD


def payloads_in(topic: str, payload: bytes) -> list[bytes]:
    """The messages' bytes a sample holds, unchecked (a relay's items then its control message, a
    part's items, or the sample itself): for tools and tests that only watch; nodes use
    :class:`PartReader`."""
    if is_relay(payload):
        control, items = decode_relay(payload)
        return [*(p for _, p in items), control]
    key = parse(topic)
    if key is not None and key.channel == PART:
        return [p for _, p in decode_items(payload)]
    return [payload]


class RelayMemo:
    """:meth:`PartReader.expand` of a relay, shared by the nodes of one process that are handed the
    same relay (an in-process run: every node receives the same bytes). Expanding a relay is a pure
    function of its key, its bytes and the channels a node reads, so a node that reads the same
    channels as one that expanded it gets the same list (not to be changed: every node reads it)
    — and the same item payload objects, whose hashes the decoding memo then finds kept. An
    expansion that counted a protocol violation is never kept: each node counts its own. Keeps the
    last ``capacity`` relays (every node reads a relay within one round of the in-memory pump)."""

    def __init__(self, capacity: int = 8):
        if capacity < 1:
            raise ValueError(f"capacity must be at least 1, got {capacity}")
        self.capacity = capacity
        self._kept: OrderedDict[bytes, tuple[str, frozenset[str], list[tuple[str, bytes]]]] = OrderedDict()

    def get(self, topic: str, payload: bytes, channels: frozenset[str]) -> list[tuple[str, bytes]] | None:
        """The expansion kept for this relay as a node reading ``channels`` gets it, or None."""
        got = self._kept.get(payload)
        if got is None or got[0] != topic or got[1] != channels:
            return None
        return got[2]

    def keep(self, topic: str, payload: bytes, channels: frozenset[str], samples: list[tuple[str, bytes]]) -> None:
        kept = self._kept
        if len(kept) >= self.capacity:
            kept.popitem(last=False)  # the oldest
        kept[payload] = (topic, channels, samples)


class PartReader:
    """What a node's deliveries stand for: each part's or relay's messages under their own keys.

    ``channels``: the item channels this node reads (the clock: frames and checkpoints; agents and
    the recorder: V2X messages and frames); the others' items are skipped undecoded. ``parts``:
    whether this node reads parts at all (only the clock does; a watcher of every key that also
    sees the relays skips them). A sample that is neither is handed on as it is (on a bus without
    access control the nodes still judge a message published alone under its own key, by the same
    rules).
    """

    def __init__(
        self, topics: Topics, violations: Violations, log: logging.Logger, channels: Iterable[str], parts: bool = True
    ):
        self.topics = topics
        self.violations = violations
        self.log = log
        self.channels = frozenset(channels)
        if not self.channels <= ITEM_CHANNELS:
            extra = sorted(self.channels - ITEM_CHANNELS)
            raise ValueError(f"a part carries only {sorted(ITEM_CHANNELS)}, not {extra}")
        self.parts = parts
        self._prefix = topics.parts + "/"
        self._control = (topics.tick, topics.end)
        self._root = topics.root + "/"
        #: per publisher named by the sample (None: a relay), each relative key that passed the
        #: rules → its full key, or "" for an item of a channel this node does not read: a key
        #: recurs tick after tick (a process's frame, a sender's kind of message), so it is split,
        #: checked and joined once, and the full key is the same string object each time (its
        #: hash kept: the acceptance rules look it up next). Cleared when it holds KEY_MEMO keys.
        self._known: dict[str | None, dict[str, str]] = {}
        #: the relays' expansions shared with the other nodes of this process (an in-process run sets it)
        self.relays: RelayMemo | None = None

    def expand(self, topic: str, payload: bytes) -> list[tuple[str, bytes]] | None:
        """The (key, payload) samples the sample on ``topic`` stands for, in order; None if it is
        a malformed part or relay (logged)."""
        relay = topic in self._control and is_relay(payload)
        if not relay and not topic.startswith(self._prefix):
            return [(topic, payload)]
        try:
            if relay:
                memo = self.relays
                if memo is not None:
                    kept = memo.get(topic, payload, self.channels)
                    if kept is not None:
                        return kept
                seen = self.violations.total
                control, items = decode_relay(payload)
                samples = [*self._items(topic, None, items, RELAYED_CHANNELS), (topic, control)]
                if memo is not None and self.violations.total == seen:
                    memo.keep(topic, payload, self.channels, samples)
                return samples
            if not self.parts:
                return []
            publisher = topic[len(self._prefix) :]
            if not publisher or "/" in publisher:
                self.violations.add(KEY_MISMATCH, f"no single publisher chunk on {topic}")
                return []
            return self._items(topic, publisher, decode_items(payload), ITEM_CHANNELS)
        except MessageError as exc:
            self.log.warning("dropped a malformed %s on %s: %s", "relay" if relay else "part", topic, exc)
            return None

    def _items(self, topic: str, publisher: str | None, items, allowed: frozenset[str]) -> list[tuple[str, bytes]]:
        """The items on ``allowed`` channels naming ``publisher`` (None: any) that this node reads."""
        out: list[tuple[str, bytes]] = []
        known = self._known.get(publisher)  # (``allowed`` follows from the publisher: None, a relay's)
        if known is None:
            if len(self._known) >= KEY_MEMO:
                self._known.clear()
            known = self._known[publisher] = {}
        for rel, item in items:
            full = known.get(rel)
            if full is None:
                chunks = rel.split("/", 2)  # channel, publisher[, rest]: what parse() reads, without the root
                channel, named = chunks[0], chunks[1] if len(chunks) > 1 else ""
                if channel not in allowed or not named or publisher not in (None, named):
                    self.violations.add(KEY_MISMATCH, f"an item under {rel!r} in a sample on {topic}")
                    continue  # (never kept: a violation is counted each time)
                full = self._root + rel if channel in self.channels else ""
                if len(known) >= KEY_MEMO:
                    known.clear()
                known[rel] = full
            if full:
                out.append((full, item))
        return out
