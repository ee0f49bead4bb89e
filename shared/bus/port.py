"""The transport port the services are written against.

A node (clock, agent host, recorder) publishes payloads on topics and pulls what reaches it from
one inbox, in whatever order the transport delivers; nodes never depend on that order. Liveliness
of agent processes is delivered through the same inbox, as a delivery of its own type.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal, Protocol, TypeAlias


@dataclass(frozen=True)
class Sample:
    """A payload published on ``topic``."""

    topic: str
    payload: bytes
    kind: ClassVar[Literal["sample"]] = "sample"


@dataclass(frozen=True)
class Liveliness:
    """A liveliness token under ``topic`` appeared (``alive``) or vanished (not ``alive``)."""

    topic: str
    alive: bool
    kind: ClassVar[Literal["liveliness"]] = "liveliness"


#: What a node receives. Tell the two apart by type (``isinstance``, ``match``) or by ``kind``
#: (``"sample"`` | ``"liveliness"``), which type checkers narrow on just the same.
Delivery: TypeAlias = Sample | Liveliness


class Bus(Protocol):
    def subscribe(self, prefix: str) -> None:
        """Deliver every payload published under ``prefix/`` (or on ``prefix`` itself)."""

    def watch_alive(self, prefix: str) -> None:
        """Deliver appearance and disappearance of liveliness tokens under ``prefix/``."""

    def declare_alive(self, topic: str) -> None:
        """Announce this node as alive under ``topic`` until the bus is closed."""

    def publish(self, topic: str, payload: bytes) -> None:
        """Send ``payload``; delivery is reliable (nothing is dropped under load)."""

    def receive(self, timeout_s: float | None = None) -> Delivery | None:
        """Next delivery, waiting at most ``timeout_s`` (None: as long as something may still come);
        None when nothing arrived in that time. It never blocks for ever on a transport where
        nothing can arrive while the caller waits (the in-memory bus returns None at once)."""

    def close(self) -> None:
        """Release the transport; liveliness tokens disappear."""
