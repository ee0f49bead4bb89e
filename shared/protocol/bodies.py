"""Typed V2X message bodies: one frozen dataclass per kind, decoded in one place.

On the wire a V2X body is a plain msgpack array inside the :class:`~shared.protocol.messages.V2X`
envelope. A strategy declares one :class:`Body` subclass per kind it sends (in its folder's
``bodies.py``), each field checked by a :mod:`.fields` checker given with :func:`checked`::

    @dataclass(frozen=True)
    class RowReply(Body):
        kind: ClassVar[str] = "row_reply"
        granted: bool = checked(fields.boolean)

``to_wire()`` is the tuple sent (the fields in order); ``from_wire(raw)`` is the only way back and
accepts exactly that shape — the right length, every field of its exact type and range — raising
:class:`~shared.protocol.fields.MessageError` on anything else. :func:`decode_body` picks the
class by kind from a strategy's table (:func:`kinds`); a kind that is not in it is an error too.

A retransmission is sent under its kind with :data:`RETRANSMISSION_SUFFIX` (``row_request.retx``),
so that it is counted as its own kind; it decodes as the kind it repeats.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, ClassVar, Self

from shared.protocol.fields import Checker, MessageError, show


def checked(check: Checker) -> Any:
    """A body field decoded by ``check`` (a :mod:`.fields` checker)."""
    return dataclasses.field(metadata={"check": check})


_CHECKS: dict[type, tuple[tuple[str, Checker], ...]] = {}


def _checks(cls: type) -> tuple[tuple[str, Checker], ...]:
    got = _CHECKS.get(cls)
    if got is None:
        if not dataclasses.is_dataclass(cls) or not cls.__dataclass_params__.frozen:  # type: ignore[attr-defined]  # set by @dataclass, not in typeshed
            raise TypeError(f"{cls.__name__}: a V2X body must be a frozen dataclass")
        fs = dataclasses.fields(cls)
        missing = [f.name for f in fs if "check" not in f.metadata]
        if missing:
            raise TypeError(f"{cls.__name__}: fields {missing} have no checker (declare them with checked())")
        got = _CHECKS[cls] = tuple((f.name, f.metadata["check"]) for f in fs)
    return got


@dataclasses.dataclass(frozen=True)
class Body:
    """Base of the V2X bodies of a strategy: a frozen dataclass whose fields are the wire tuple."""

    kind: ClassVar[str] = ""

    def to_wire(self) -> tuple:
        """The body as sent: its fields in order (override when a field needs converting)."""
        return tuple(getattr(self, name) for name, _ in _checks(type(self)))

    @classmethod
    def from_wire(cls, raw: Any) -> Self:
        """The body ``raw`` encodes; :class:`MessageError` unless it is exactly one of this kind."""
        checks = _checks(cls)
        if type(raw) is not tuple or len(raw) != len(checks):
            raise MessageError(f"a {cls.kind} body must be an array of {len(checks)}, got {show(raw)}")
        return cls(*(check(x, f"{cls.kind}.{name}") for (name, check), x in zip(checks, raw)))


def kinds(*classes: type[Body]) -> Mapping[str, type[Body]]:
    """A strategy's table of bodies by kind (checked now: unique kinds, every field checked)."""
    table: dict[str, type[Body]] = {}
    for cls in classes:
        _checks(cls)
        if not cls.kind or cls.kind in table:
            raise TypeError(f"{cls.__name__}: V2X kinds must be unique non-empty names, got {cls.kind!r}")
        table[cls.kind] = cls
    return MappingProxyType(table)


#: what a V2X kind ends with when the message repeats an earlier one (a retransmission)
RETRANSMISSION_SUFFIX = ".retx"


def is_retransmission(kind: str) -> bool:
    """Whether a V2X message of ``kind`` is marked as a retransmission."""
    return kind.endswith(RETRANSMISSION_SUFFIX)


def base_kind(kind: str) -> str:
    """The kind a retransmission repeats (``kind`` itself for any other message)."""
    return kind[: -len(RETRANSMISSION_SUFFIX)] if is_retransmission(kind) else kind


def decode_body(kind: str, raw: Any, table: Mapping[str, type[Body]]) -> Body:
    """The typed body of a V2X message of ``kind`` (a retransmission's: of the kind it repeats);
    :class:`MessageError` if the kind is not one of ``table``'s or the body is not exactly one
    of that kind."""
    cls = table.get(base_kind(kind))
    if cls is None:
        raise MessageError(f"unknown V2X kind {show(kind)} for this strategy")
    return cls.from_wire(raw)
