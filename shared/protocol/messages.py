"""Messages of the run protocol, as immutable NamedTuples with a pure msgpack codec.

Every payload on the bus is ``msgpack([SCHEMA_VERSION, type_code, *fields])``. Decoding checks
the version, the type code and the shape of every field, and raises :class:`MessageError` with
a clear reason on anything else, so that a malformed message is reported and dropped instead of
crashing a service or skewing a result.

Channels (see ``topics``):

* control — :class:`RunInfo`, :class:`Tick` (clock → all) and :class:`End`; never counted as V2X;
* sensing — :class:`Frame`, one per agent process per tick: the true state of the vehicles it
  hosts, which the simulated sensors of every vehicle read (and which doubles as the process's
  "tick done" report to the clock); counted apart from V2X;
* V2X — :class:`V2X`, one message per vehicle-to-vehicle transmission, counted by kind;
* recovery — :class:`Checkpoint` (agent process → clock, per tick: its agents' full state, never
  read by the recorder) and :class:`Takeover` (clock → all, when an agent process has failed);
  simulation control, never counted as V2X.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable
from typing import Any, Final, NamedTuple

import msgpack

from shared.model.geometry import INBOUND_LANES, MOVEMENTS
from shared.model.records import VehicleEvent, VehicleRecord, record_fields
from shared.protocol import fields as f
from shared.protocol.fields import MessageError

SCHEMA_VERSION: Final = 1


class ArrivalInfo(NamedTuple):
    vehicle_id: int
    lane_in: int
    movement: str
    arrival_s: float


class Spawn(NamedTuple):
    """A vehicle inserted from the point queue at the end of this tick (s = 0), hosted by ``host``."""

    vehicle_id: int
    host: str
    lane_in: int
    movement: str
    arrival_s: float
    speed_mps: float


class Tick(NamedTuple):
    """Start of tick ``tick``: the interval (t_s - dt, t_s]."""

    tick: int
    t_s: float
    hosts: tuple[str, ...]  # live agent processes, each sends one Frame for this tick
    arrivals: tuple[ArrivalInfo, ...]  # joined the point queues during this tick
    spawns: tuple[Spawn, ...]  # leave the point queue at the end of this tick
    expect_frames: int  # Frames of tick-1 each receiver must hold before stepping
    expect_v2x: int  # V2X messages sent during tick-1


class Frame(NamedTuple):
    """One agent process's report of tick ``tick``: states after it, events in it."""

    tick: int
    host: str
    records: tuple[VehicleRecord, ...]
    events: tuple[VehicleEvent, ...]
    v2x_sent: int  # V2X messages this process published during the tick


class V2X(NamedTuple):
    """A vehicle-to-vehicle transmission (one-to-one when ``receivers`` has one entry)."""

    kind: str
    tick: int
    sender: int
    receivers: tuple[int, ...]
    seq: int  # per sender and tick, for a total order of a receiver's inbox
    body: tuple


class RunInfo(NamedTuple):
    """Published by the clock before tick 1: what the run is, so that a watcher can follow it."""

    config_json: str  # RunConfig.to_dict() as JSON
    expect_hosts: int
    #: who announced the run: a random token the clock draws per run (hex), so that a watcher
    #: tells apart two announcements of one run id (services/metrics_api keys a run by both);
    #: "" when the sender is older than this field (then decoded from two fields)
    origin: str = ""


class End(NamedTuple):
    """The run is over after tick ``last_tick``."""

    last_tick: int
    drained: bool  # every vehicle that arrived has exited
    queued: tuple[int, ...]  # vehicles still in a point queue


class Checkpoint(NamedTuple):
    """The full state of the agents behind ``host``'s frame of ``tick``, after it (see
    :mod:`shared.protocol.statecodec`); published by ``sender``, which holds them from then on."""

    tick: int
    host: str  # the frame this checkpoint goes with (a failed process's, when redone by another)
    sender: str  # the process that published it
    agents: bytes  # shared.protocol.statecodec.pack_states of the agents' states, opaque to the clock


class Takeover(NamedTuple):
    """``failed`` has stopped taking part: ``adopter`` redoes ``host``'s part of ``tick`` from the
    agents' states after tick-1 — publishing the V2X messages, frame and checkpoint ``host`` would
    have published — and hosts those vehicles from then on."""

    tick: int
    host: str  # whose frame of ``tick`` is to be redone
    failed: str  # the process declared failed (its later output, if any, is ignored)
    adopter: str
    agents: tuple[bytes, ...]  # Checkpoint.agents blobs of tick-1 behind ``host``'s part


_CODES: Final[dict[type[Message], int]] = {Tick: 1, Frame: 2, V2X: 3, End: 4, RunInfo: 5, Checkpoint: 6, Takeover: 7}
_TYPES: Final[dict[int, type[Message]]] = {v: k for k, v in _CODES.items()}
#: the type code of a part's envelope (:mod:`shared.protocol.parts`: messages of the codes above inside)
PART_CODE: Final = 8
#: the type code of the clock's relay envelope around a ``Tick`` or ``End`` (:mod:`shared.protocol.parts`)
RELAY_CODE: Final = 9
#: trailing fields added later, with defaults: a message without them still decodes
_OPTIONAL: Final[dict[type[Message], int]] = {RunInfo: 1}
_MOVEMENTS: Final = MOVEMENTS
_LANES: Final = INBOUND_LANES
#: the movements as a set: a record's movement looked up by hash, not compared one by one
_MOVEMENT_SET: Final = frozenset(MOVEMENTS)
_new_tuple: Final = tuple.__new__
#: the largest vehicle id a record's fast path takes: an unboxed int of mypyc's, so that the bound
#: is a machine comparison (a larger id, up to int64's largest, takes the checked path)
_FAST_ID_MAX: Final = 1 << 61
#: whether each number up to the largest inbound lane is one: a record's lane checked by an
#: index, not by a hash
_IS_INBOUND: Final = tuple([n in INBOUND_LANES for n in range(max(INBOUND_LANES) + 1)])


def packb(obj: object) -> bytes:
    """``obj`` packed as the bus packs it. A fresh packer each call, so safe from any thread (the
    metrics service's); a node keeps one of its own (:class:`Encoder`)."""
    return msgpack.packb(obj, use_bin_type=True, default=record_fields)


def _envelope_of(msg: Tick | Frame | V2X | End | RunInfo | Checkpoint | Takeover) -> tuple:
    """What a message is packed as: the version, its type code, its fields in order."""
    code = _CODES.get(type(msg))
    if code is None:
        raise MessageError(f"not a message type: {type(msg).__name__}")
    return (SCHEMA_VERSION, code) + msg  # a tuple packs as the array a list does: the same bytes


def encode(msg: Tick | Frame | V2X | End | RunInfo | Checkpoint | Takeover) -> bytes:
    """Bytes of a message, as sent on the bus: its fields in order after the version and type code."""
    return packb(_envelope_of(msg))


class Encoder:
    """:func:`encode` with a msgpack packer of its own, kept: ``packb`` builds one per call (about
    2 k instructions, more than packing a small message). For one node, which encodes from one
    thread; the bytes are the same as :func:`encode`'s."""

    def __init__(self) -> None:
        # autoreset: each pack returns its bytes
        self._packer = msgpack.Packer(use_bin_type=True, default=record_fields)

    def encode(self, msg: Tick | Frame | V2X | End | RunInfo | Checkpoint | Takeover) -> bytes:
        return self._packer.pack(_envelope_of(msg))  # (a failed pack leaves it empty)

    def pack(self, obj: object) -> bytes:
        """:func:`packb`, with the kept packer."""
        return self._packer.pack(obj)


def _plain_record(r: Any) -> VehicleRecord | None:
    """The record ``r`` stands for where it is one as agents send it, valid as it is: a plain
    7-tuple of exact types (an id of at most 2⁶¹, an inbound lane, a movement, finite floats: NaN
    and ±inf fail x - x == 0); else None. Checked and built in one pass, each field read once."""
    if type(r) is tuple and len(r) == 7:
        vid, lane, mv, s, v, a, st = r
        if (
            type(vid) is int
            and vid <= _FAST_ID_MAX
            and type(lane) is int
            and 0 <= lane < len(_IS_INBOUND)
            and _IS_INBOUND[lane]
            and type(mv) is str
            and mv in _MOVEMENT_SET
            and type(s) is float
            and type(v) is float
            and type(a) is float
            and (s + v + a) - (s + v + a) == 0.0
            and (st is None or (type(st) is float and st - st == 0.0))
        ):
            return VehicleRecord(vid, lane, mv, s, v, a, st)
    return None


def _record(r) -> VehicleRecord:
    fast = _plain_record(r)
    if fast is not None:  # the fast path, for what agents send: its fields are valid as they are
        return fast
    f.array(r, "vehicle record", 7)
    vid, lane, mv, s, v, a, stopped = r
    if type(lane) is not int or lane not in _LANES or mv not in _MOVEMENTS:
        raise MessageError(f"vehicle record has a bad lane or movement: {r!r}")
    return VehicleRecord(
        f.integer(vid, "vehicle_id"),
        lane,
        mv,
        f.number(s, "s_m"),
        f.number(v, "speed_mps"),
        f.number(a, "accel_mps2"),
        None if stopped is None else f.number(stopped, "stopped_since_s"),
    )


def _event(e) -> VehicleEvent:
    f.array(e, "vehicle event", 5)
    fields = (
        f.integer(e[0], "vehicle_id"),
        f.string(e[1], "kind"),
        f.number(e[2], "t_s"),
        f.string(e[3], "detail"),
        f.number(e[4], "value"),
    )
    return _new_tuple(VehicleEvent, fields)  # VehicleEvent(*fields), without its Python-level __new__


def _arrival(a) -> ArrivalInfo:
    f.array(a, "arrival", 4)
    if a[1] not in _LANES or a[2] not in _MOVEMENTS:
        raise MessageError(f"arrival has a bad lane or movement: {a!r}")
    fields = (f.integer(a[0], "vehicle_id"), a[1], a[2], f.number(a[3], "arrival_s"))
    return _new_tuple(ArrivalInfo, fields)  # ArrivalInfo(*fields), without its Python-level __new__


def _spawn(s) -> Spawn:
    f.array(s, "spawn", 6)
    if s[2] not in _LANES or s[3] not in _MOVEMENTS:
        raise MessageError(f"spawn has a bad lane or movement: {s!r}")
    fields = (
        f.integer(s[0], "vehicle_id"),
        f.string(s[1], "host"),
        s[2],
        s[3],
        f.number(s[4], "arrival_s"),
        f.number(s[5], "speed_mps"),
    )
    return _new_tuple(Spawn, fields)  # Spawn(*fields), without its Python-level __new__


Message = Tick | Frame | V2X | End | RunInfo | Checkpoint | Takeover


def decode(payload: bytes) -> Message:
    """Message from bytes; raises :class:`MessageError` on anything that is not one."""
    cls, fields = _envelope(payload)
    return _DECODERS[cls](*fields)


def _envelope(payload: bytes) -> tuple[type[Message], list]:
    """The message type and its raw fields, as many as the type has."""
    try:
        obj = msgpack.unpackb(payload, raw=False, use_list=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several unrelated types
        raise MessageError(f"not msgpack: {exc}") from None
    if not isinstance(obj, tuple) or len(obj) < 2:
        raise MessageError("not a message envelope")
    version, code, *fields = obj
    if version != SCHEMA_VERSION:
        raise MessageError(f"schema version {version!r}, this build reads {SCHEMA_VERSION}")
    cls = _TYPES.get(code) if isinstance(code, int) else None
    if cls is None:
        raise MessageError(f"unknown message type code {code!r}")
    n = len(cls._fields)
    if not n - _OPTIONAL.get(cls, 0) <= len(fields) <= n:
        raise MessageError(f"{cls.__name__} needs {n} fields, got {len(fields)}")
    return cls, fields


def _tick(tick, t, hosts, arrivals, spawns, ef, ev) -> Tick:
    fields = (
        f.integer(tick, "tick"),
        f.number(t, "t_s"),
        tuple([f.string(h, "host") for h in f.array(hosts, "hosts")]),
        tuple([_arrival(a) for a in f.array(arrivals, "arrivals")]),
        tuple([_spawn(s) for s in f.array(spawns, "spawns")]),
        f.integer(ef, "expect_frames"),
        f.integer(ev, "expect_v2x"),
    )
    return _new_tuple(Tick, fields)  # Tick(*fields), without its Python-level __new__


def _frame(tick, host, records, events, sent) -> Frame:
    fields = (
        f.integer(tick, "tick"),
        f.string(host, "host"),
        tuple([_record(r) for r in f.array(records, "records")]),
        tuple([_event(e) for e in f.array(events, "events")]),
        f.integer(sent, "v2x_sent"),
    )
    return _new_tuple(Frame, fields)  # Frame(*fields), cheaper


def _v2x(kind, tick, sender, receivers, seq, body) -> V2X:
    fields = (
        f.string(kind, "kind"),
        f.integer(tick, "tick"),
        f.integer(sender, "sender"),
        tuple([f.integer(r, "receiver") for r in f.array(receivers, "receivers")]),
        f.integer(seq, "seq"),
        f.array(body, "body"),
    )
    return _new_tuple(V2X, fields)  # V2X(*fields), cheaper


def _checkpoint(tick, host, sender, agents) -> Checkpoint:
    fields = (f.integer(tick, "tick"), f.string(host, "host"), f.string(sender, "sender"), f.binary(agents, "agents"))
    return _new_tuple(Checkpoint, fields)  # Checkpoint(*fields), cheaper


def _takeover(tick, host, failed, adopter, agents) -> Takeover:
    return Takeover(
        f.integer(tick, "tick"),
        f.string(host, "host"),
        f.string(failed, "failed"),
        f.string(adopter, "adopter"),
        tuple([f.binary(a, "agents") for a in f.array(agents, "agents")]),
    )


def _run_info(cfg, n, origin="") -> RunInfo:
    return RunInfo(f.string(cfg, "config_json"), f.integer(n, "expect_hosts"), f.string(origin, "origin"))


def _end(last, drained, queued) -> End:
    if not isinstance(drained, bool):
        raise MessageError(f"drained must be a boolean, got {drained!r}")
    return End(
        f.integer(last, "last_tick"),
        drained,
        tuple([f.integer(q, "queued vehicle") for q in f.array(queued, "queued")]),
    )


#: Each message type's decoder, called with the type's fields in order (the envelope counted them).
_DECODERS: Final[dict[type, Callable[..., Message]]] = {
    Tick: _tick,
    Frame: _frame,
    V2X: _v2x,
    Checkpoint: _checkpoint,
    Takeover: _takeover,
    RunInfo: _run_info,
    End: _end,
}


class _NotWire(Exception):
    """A value :func:`_as_wire` cannot tell the decoded form of (its message is then decoded)."""


def _as_wire(x: Any) -> Any:
    """What ``unpackb(packb(x))`` gives with this module's options (arrays as tuples, maps as
    dicts), built without bytes, for a value already packed once; raises :class:`_NotWire` for
    anything but exact scalars, tuples and lists (NamedTuples too) and dicts keyed by strings or
    bytes — a subclass of a scalar (numpy's float64, an enum of strings) packs as its base type, so
    it is refused rather than guessed at."""
    t = type(x)
    if t is float or t is int or t is str or t is bool or x is None or t is bytes:
        return x
    if t is tuple:
        for item in x:
            ti = type(item)
            if not (ti is float or ti is int or ti is str or ti is bool or item is None or ti is bytes):
                break
        else:
            return x  # a tuple of scalars decodes to an equal tuple: this one
        return tuple([_as_wire(item) for item in x])
    if isinstance(x, (tuple, list)):
        return tuple([_as_wire(item) for item in x])
    if t is VehicleRecord:  # packs as its fields (record_fields)
        return _as_wire(x.fields())
    if t is dict:
        out = {}
        for k, v in x.items():
            if type(k) is not str and type(k) is not bytes:
                raise _NotWire  # strict_map_key: decoding refuses the map
            out[k] = _as_wire(v)
        return out
    raise _NotWire


def as_decoded(msg: Message) -> Message | None:
    """What ``decode(encode(msg))`` gives, built without packing or unpacking: the same decoder
    over the fields as msgpack would give them back (:func:`_as_wire`); None where that cannot be
    told (a field of another type) or where decoding would refuse the message. For a node's own
    messages in an in-process run (:meth:`DecodeMemo.encode`); tests check it against
    :func:`decode` on every message of whole runs (``DecodeMemo(verify=True)``)."""
    decoder = _DECODERS.get(type(msg))
    if decoder is None:
        return None
    try:
        if isinstance(msg, Frame) and type(msg.records) is tuple:
            return _known_frame(msg)
        if type(msg) is Tick:  # every tick: its decoder called natively, not through a list of fields
            return _tick(
                _as_wire(msg.tick),
                _as_wire(msg.t_s),
                _as_wire(msg.hosts),
                _as_wire(msg.arrivals),
                _as_wire(msg.spawns),
                _as_wire(msg.expect_frames),
                _as_wire(msg.expect_v2x),
            )
        return decoder(*[_as_wire(x) for x in msg])
    except (MessageError, _NotWire):
        return None


def _known_frame(m: Frame) -> Frame:
    """:func:`as_decoded` of a frame, its records built straight from their fields where they are
    plain (a tuple of exact types decodes to an equal tuple, whose fields :func:`_record` takes as
    they are: :func:`_plain_record`): every agent process's frame, every tick."""
    records = []
    sent: Any = m.records  # plain tuples as the host builds them (RecordFields), not yet VehicleRecords
    for r in sent:
        record = _plain_record(r)
        if record is None:
            return _frame(*[_as_wire(x) for x in m])
        records.append(record)
    # the other fields, checked as decoding checks them
    rest = _frame(_as_wire(m.tick), _as_wire(m.host), (), _as_wire(m.events), _as_wire(m.v2x_sent))
    return _new_tuple(Frame, (rest.tick, rest.host, tuple(records), rest.events, rest.v2x_sent))


def same_message(a: Any, b: Any) -> bool:
    """Whether ``a`` and ``b`` are equal and of the same types all the way down (``==`` takes
    ``1 == 1.0``, ``0.0 == -0.0`` and a tuple for its NamedTuple; this does not)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, tuple):
        return len(a) == len(b) and all(same_message(x, y) for x, y in zip(a, b))
    if isinstance(a, dict):
        return list(a) == list(b) and all(same_message(a[k], b[k]) for k in a)
    if isinstance(a, float):
        return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)
    if isinstance(a, VehicleRecord):
        return same_message(a.fields(), b.fields())
    return a == b


def decode_or_log(payload: bytes, topic: str, log) -> Message | None:
    """:func:`decode`, or None after logging why the payload on ``topic`` is not a message."""
    try:
        return decode(payload)
    except MessageError as exc:
        log.warning("dropped a malformed message on %s: %s", topic, exc)
        return None


class DecodeMemo:
    """:func:`decode_or_log` for several nodes of one process that receive the same payloads (an
    in-process run: every node is handed the same bytes): each payload is decoded once and the
    others get the same message object — decoding is a pure function of the bytes and messages
    are immutable, so what a node sees is unchanged. Each node still receives and counts the bytes.

    Keeps the last ``capacity`` payloads (all nodes of a run read a payload within one round of
    the in-memory pump). A malformed payload is not kept: each node logs and counts it itself.
    """

    def __init__(self, capacity: int = 8192, known: bool = True, verify: bool = False):
        """``known``: keep what :meth:`encode`'s messages decode to (False: decode them like any
        other payload; tests compare the two). ``verify``: check every message :meth:`encode` keeps
        against :func:`decode` of its bytes (tests; raises AssertionError on a difference)."""
        if capacity < 1:
            raise ValueError(f"capacity must be at least 1, got {capacity}")
        self.capacity = capacity
        self.known = known
        self.verify = verify
        self._encoder = Encoder()
        #: oldest first; an OrderedDict lets the oldest go in O(1), where a dict's first key is
        #: found by skipping the slots its earlier deletions left (measured: 35 k instructions a
        #: time once the memo was full, 3 % of an MCTS run)
        self._decoded: OrderedDict[bytes, Message] = OrderedDict()

    def decode_or_log(self, payload: bytes, topic: str, log) -> Message | None:
        """The message of ``payload``, decoded once (see :func:`decode_or_log`)."""
        decoded = self._decoded
        msg = decoded.get(payload)
        if msg is None:
            msg = decode_or_log(payload, topic, log)
            if msg is not None:
                self._keep(payload, msg)
        return msg

    def encode(self, msg: Tick | Frame | V2X | End | RunInfo | Checkpoint | Takeover) -> bytes:
        """:func:`encode`, for a node of this process that publishes ``msg``: what the bytes decode
        to is known already (:func:`as_decoded`), so the nodes that receive them decode nothing.
        The bytes are the same, and so is the message every node is handed."""
        payload = self._encoder.encode(msg)
        if self.known and payload not in self._decoded:
            known = as_decoded(msg)
            if known is not None:
                if self.verify:
                    real = decode(payload)
                    if not same_message(real, known):
                        raise AssertionError(f"as_decoded gave {known!r}, decoding gives {real!r}")
                self._keep(payload, known)
        return payload

    def _keep(self, payload: bytes, msg: Message) -> None:
        decoded = self._decoded
        if len(decoded) >= self.capacity:
            decoded.popitem(last=False)  # the oldest
        decoded[payload] = msg
