"""An explicit, versioned codec for agent state carried in checkpoints (never pickle off the bus).

A checkpoint holds what a vehicle agent needs to go on elsewhere: its kinematic state, its
strategy's ``memory`` and its random stream's state. Memories are built from plain values —
``None``, booleans, integers (of any size), floats, strings, bytes — and the containers tuple,
list, dict, frozenset and set, plus the frozen dataclasses, NamedTuples and Enums a strategy
*registers* by name with :func:`register`. Anything else refuses to encode (``TypeError``), so a
strategy that adds a memory type without registering it fails loudly in the first checkpoint,
not silently after a takeover.

The wire form is msgpack with exact types (``strict_types``): None, booleans, 64-bit integers,
floats, strings, bytes, lists and dicts are msgpack's own; everything else is an extension value
whose code says what it is — a tuple, a frozenset or set (items in a canonical order where they
sort), an integer beyond 64 bits, or a registered type as ``[name, version, *fields]``. Decoding
accepts only these codes and only registered names at the registered version, and raises
:class:`StateError` on anything else. (msgpack's C packer walks the native containers, which keeps
a checkpoint of a whole process to a few microseconds per vehicle.)
"""

from __future__ import annotations

import dataclasses
import enum
import operator
import threading
from collections.abc import Callable, Iterable, Sequence
from typing import Any, Final, NamedTuple

import msgpack

CODEC_VERSION = 1
_CODEC_VERSION_WIRE = msgpack.packb(CODEC_VERSION)

# extension codes
_TUPLE, _FROZENSET, _SET, _BIGINT, _OBJECT = 1, 2, 3, 4, 5


class StateError(ValueError):
    """A state tree that this build cannot decode."""


class _Entry(NamedTuple):
    cls: type
    name: str
    version: int
    to_wire: Callable[[Any], tuple]
    from_wire: Callable[[tuple], Any]


_BY_TYPE: dict[type, _Entry] = {}
_BY_NAME: dict[str, _Entry] = {}


def register(
    cls: type,
    name: str,
    version: int = 1,
    to_wire: Callable[[Any], tuple] | None = None,
    from_wire: Callable[[tuple], Any] | None = None,
) -> type:
    """Allow ``cls`` in checkpoints under ``name`` (stable across builds) at ``version``.

    Frozen dataclasses, NamedTuples and Enums need no functions: their fields (or value) are
    encoded in declaration order. Other types give ``to_wire`` (object → tuple of encodable
    values) and ``from_wire`` (that tuple → object). Bump ``version`` whenever the fields change:
    a checkpoint of another version is refused rather than misread.
    """
    if to_wire is None or from_wire is None:
        if isinstance(cls, type) and issubclass(cls, enum.Enum):
            to_wire, from_wire = (lambda o: (o.value,)), (lambda f: cls(*f))
        elif dataclasses.is_dataclass(cls):
            if not cls.__dataclass_params__.frozen:  # type: ignore[attr-defined]  # set by @dataclass, not in typeshed
                raise TypeError(f"{cls.__name__}: only frozen dataclasses can be registered without functions")
            names = [f.name for f in dataclasses.fields(cls)]
            get = operator.attrgetter(*names)
            to_wire = get if len(names) > 1 else (lambda o: (get(o),))  # noqa: E731
            from_wire = lambda f: cls(*f)  # noqa: E731
        elif isinstance(cls, type) and issubclass(cls, tuple) and hasattr(cls, "_fields") and hasattr(cls, "_make"):
            to_wire, from_wire = tuple, (lambda f: cls._make(f))
        else:
            raise TypeError(f"{cls.__name__}: give to_wire and from_wire to register this type")
    old = _BY_NAME.get(name)
    if old is not None and old.cls is not cls:
        raise ValueError(f"state type name {name!r} is already taken by {old.cls.__qualname__}")
    entry = _Entry(cls, name, version, to_wire, from_wire)
    _BY_TYPE[cls] = entry
    _BY_NAME[name] = entry
    return cls


def _default(obj: Any) -> msgpack.ExtType:
    t = type(obj)
    if t is tuple:
        return msgpack.ExtType(_TUPLE, _pack(list(obj)))
    entry = _BY_TYPE.get(t)
    if entry is not None:
        return msgpack.ExtType(_OBJECT, _pack([entry.name, entry.version, *entry.to_wire(obj)]))
    if t is frozenset or t is set:
        items = list(obj)
        try:  # a canonical order, so that equal states encode to equal bytes
            items.sort()
        except TypeError:
            pass
        return msgpack.ExtType(_FROZENSET if t is frozenset else _SET, _pack(items))
    if t is int:  # beyond 64 bits
        return msgpack.ExtType(_BIGINT, obj.to_bytes((obj.bit_length() + 8) // 8, "big", signed=True))
    raise TypeError(f"a {t.__qualname__} cannot go into a checkpoint: register it in shared.protocol.statecodec")


class _Packers(threading.local):
    """The packers a thread has made and is not using: a packer is not re-entrant (``_default``
    packs what it extends with another), and making one costs more than packing a small value, so
    each is kept for the next use. Per thread, so that threads never share one."""

    def __init__(self) -> None:
        self.free: list[msgpack.Packer] = []


_PACKERS: Final = _Packers()


def _pack(obj: Any) -> bytes:
    free = _PACKERS.free
    packer = free.pop() if free else msgpack.Packer(default=_default, strict_types=True, use_bin_type=True)
    try:
        return packer.pack(obj)
    except BaseException:
        packer.reset()
        raise
    finally:
        free.append(packer)


def _ext(code: int, data: bytes) -> Any:
    if code == _BIGINT:
        return int.from_bytes(data, "big", signed=True)
    items = _unpack(data)
    if not isinstance(items, list):
        raise StateError(f"extension {code} does not hold an array")
    if code == _TUPLE:
        return tuple(items)
    if code == _FROZENSET:
        return frozenset(items)
    if code == _SET:
        return set(items)
    if code == _OBJECT:
        if len(items) < 2:
            raise StateError("an object needs a name and a version")
        name, version, fields = items[0], items[1], items[2:]
        entry = _BY_NAME.get(name) if isinstance(name, str) else None
        if entry is None:
            raise StateError(f"state type {name!r} is not registered in this build")
        if version != entry.version:
            raise StateError(f"state type {name!r} is at version {version!r}, this build reads {entry.version}")
        try:
            return entry.from_wire(tuple(fields))
        except (TypeError, ValueError) as exc:
            raise StateError(f"state type {name!r}: {exc}") from None
    raise StateError(f"unknown state extension code {code}")


def _unpack(data: bytes) -> Any:
    try:
        return msgpack.unpackb(data, raw=False, use_list=True, strict_map_key=False, ext_hook=_ext)
    except StateError:
        raise
    except Exception as exc:  # msgpack raises several unrelated types; unhashable keys raise TypeError
        raise StateError(f"not a state: {exc}") from None


def to_wire(obj: Any) -> bytes:
    """The bytes of one value; ``TypeError`` on a value of a type not allowed."""
    return _pack(obj)


def from_wire(data: bytes) -> Any:
    """The value of :func:`to_wire`'s bytes; :class:`StateError` on anything else."""
    return _unpack(data)


def registered() -> dict[str, type]:
    """Names of the types allowed in checkpoints (for tests and docs)."""
    return {n: e.cls for n, e in sorted(_BY_NAME.items())}


def pack_states(states: Iterable[Any]) -> bytes:
    """Bytes of a sequence of states: ``msgpack([CODEC_VERSION, *states])``."""
    return _pack([CODEC_VERSION, *states])


def join_states(packed: Sequence[bytes]) -> bytes:
    """What :func:`pack_states` gives for the states whose bytes (:func:`to_wire` of each) are
    ``packed``, byte for byte: msgpack packs an array as its header and then its items one after
    another, so the bytes of a sequence of states can be assembled from those of each state (a
    vehicle agent keeps the bytes of the parts of its state that did not change: its checkpoint
    costs little per tick, see ``VehicleAgent.packed_state``)."""
    return _array_header(len(packed) + 1) + _CODEC_VERSION_WIRE + b"".join(packed)


def _array_header(n: int) -> bytes:
    """msgpack's header of an array of ``n`` items (fixarray, array 16 or array 32)."""
    if n < 16:
        return bytes((0x90 | n,))
    if n < 0x10000:
        return b"\xdc" + n.to_bytes(2, "big")
    return b"\xdd" + n.to_bytes(4, "big")


def unpack_states(blob: bytes) -> list[Any]:
    """The states of :func:`pack_states`; :class:`StateError` on anything else."""
    obj = _unpack(blob)
    if not isinstance(obj, list) or not obj or obj[0] != CODEC_VERSION:
        raise StateError(f"not a state sequence of codec version {CODEC_VERSION}")
    return obj[1:]
