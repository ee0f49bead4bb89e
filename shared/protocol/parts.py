"""A part of a tick as one sample: its V2X messages, frame and checkpoint in one delivery.

Each part a process plays in a tick (its own, or one it redoes after a takeover) sends V2X
messages, then its ``Frame``, then (when the run keeps them) its ``Checkpoint``. Published one by
one, every receiver woke once per message and the clock waited for two deliveries per process
(frame and checkpoint) on the lockstep's critical path. So they travel as one sample on
``part/<publisher>`` (:meth:`~shared.protocol.topics.Topics.part`):
``msgpack([SCHEMA_VERSION, PART_CODE, [[key, payload], ...]])``, each ``payload`` the message's
exact bytes as :func:`~shared.protocol.messages.encode` gives them and ``key`` its key in the
run's layout, relative to the run's root (``frame/agent-0``, ``v2x/agent-0/plan/12``,
``ckpt/agent-0``), in the order they were sent.

A receiver hands each item on as if it had arrived alone under its key (:class:`PartReader`), so
the acceptance rules, the barrier's counts and the recorder's byte counts are those of the
messages inside, whatever the wrapping. The one rule of the wrapping itself: a part may only
carry messages under keys naming its own publisher (the router's access control lets a process
put only under ``part/<itself>``), on the frame, V2X and checkpoint channels; any other item is a
protocol violation (``key_mismatch``), dropped.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable

import msgpack

from shared.protocol.acceptance import KEY_MISMATCH, Violations
from shared.protocol.fields import MessageError
from shared.protocol.messages import PART_CODE, SCHEMA_VERSION
from shared.protocol.topics import CKPT, FRAME, V2X, Topics, parse

#: The channels a part carries messages of.
ITEM_CHANNELS = frozenset((FRAME, V2X, CKPT))


def encode_part(topics: Topics, items: Iterable[tuple[str, bytes]]) -> bytes:
    """The bytes of one part: ``items`` are (full key, encoded message), in the order sent."""
    cut = len(topics.root) + 1
    rel = []
    for key, payload in items:
        if not key.startswith(topics.root + "/"):
            raise ValueError(f"{key!r} is not a key of run {topics.run_id}")
        rel.append((key[cut:], payload))
    return msgpack.packb([SCHEMA_VERSION, PART_CODE, rel], use_bin_type=True)


def decode_items(payload: bytes) -> list[tuple[str, bytes]]:
    """The (relative key, payload) items of a part; :class:`MessageError` on anything else."""
    try:
        obj = msgpack.unpackb(payload, raw=False, use_list=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several unrelated types
        raise MessageError(f"not msgpack: {exc}") from None
    if not isinstance(obj, tuple) or len(obj) != 3 or obj[0] != SCHEMA_VERSION or obj[1] != PART_CODE:
        raise MessageError("not a part envelope of this schema version")
    if not isinstance(obj[2], tuple):
        raise MessageError("a part's items must be an array")
    items = []
    for item in obj[2]:
        if not (isinstance(item, tuple) and len(item) == 2 and type(item[0]) is str and type(item[1]) is bytes):
            raise MessageError(f"a part's item must be [key, bytes], got {item!r:.80}")
        items.append((item[0], item[1]))
    return items


class PartReader:
    """What a node's deliveries stand for: each part's messages under their own keys.

    ``channels``: the item channels this node reads (the clock: frames and checkpoints; agents and
    the recorder: V2X messages and frames); the others' items are skipped undecoded. A sample that
    is not a part is handed on as it is (on a bus without access control the nodes still judge a
    message published alone under its own key, by the same rules).
    """

    def __init__(self, topics: Topics, violations: Violations, log: logging.Logger, channels: Iterable[str]):
        self.topics = topics
        self.violations = violations
        self.log = log
        self.channels = frozenset(channels)
        if not self.channels <= ITEM_CHANNELS:
            extra = sorted(self.channels - ITEM_CHANNELS)
            raise ValueError(f"a part carries only {sorted(ITEM_CHANNELS)}, not {extra}")
        self._prefix = topics.parts + "/"

    def expand(self, topic: str, payload: bytes) -> list[tuple[str, bytes]] | None:
        """The (key, payload) samples the sample on ``topic`` stands for, in order; None if it is
        a malformed part (logged)."""
        if not topic.startswith(self._prefix):
            return [(topic, payload)]
        publisher = topic[len(self._prefix) :]
        if not publisher or "/" in publisher:
            self.violations.add(KEY_MISMATCH, f"no single publisher chunk on {topic}")
            return []
        try:
            items = decode_items(payload)
        except MessageError as exc:
            self.log.warning("dropped a malformed part on %s: %s", topic, exc)
            return None
        out: list[tuple[str, bytes]] = []
        root = self.topics.root + "/"
        for rel, item in items:
            key = parse(root + rel)
            if key is None or key.channel not in ITEM_CHANNELS or key.publisher != publisher:
                self.violations.add(KEY_MISMATCH, f"an item under {rel!r} in a part on {topic}")
            elif key.channel in self.channels:
                out.append((root + rel, item))
        return out
