"""The transport port the services are written against.

A node (clock, agent host, recorder) publishes payloads on topics and pulls what reaches it from
one inbox, in whatever order the transport delivers; nodes never depend on that order. Liveliness
of agent processes is delivered through the same inbox, as a delivery of its own type.
"""

from __future__ import annotations

from typing import ClassVar, Literal, Protocol, TypeAlias, final


@final
class Sample:
    """A payload published on ``topic``.

    A plain class compiled by mypyc (setup.py), not a dataclass: one is built for every sample
    published, and a dataclass's generated ``__init__`` stays interpreted even compiled (a frozen
    one's, about 3 k instructions). Immutable by convention; ``==`` compares both fields.
    """

    __slots__ = ("topic", "payload")
    kind: ClassVar[Literal["sample"]] = "sample"

    def __init__(self, topic: str, payload: bytes) -> None:
        self.topic = topic
        self.payload = payload

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Sample) and self.topic == other.topic and self.payload == other.payload

    def __hash__(self) -> int:
        return hash((self.topic, self.payload))

    def __repr__(self) -> str:
        return f"Sample(topic={self.topic!r}, payload={self.payload!r})"


@final
class Liveliness:
    """A liveliness token under ``topic`` appeared (``alive``) or vanished (not ``alive``).
    A plain compiled class, as :class:`Sample` is."""

    __slots__ = ("topic", "alive")
    kind: ClassVar[Literal["liveliness"]] = "liveliness"

    def __init__(self, topic: str, alive: bool) -> None:
        self.topic = topic
        self.alive = alive

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Liveliness) and self.topic == other.topic and self.alive == other.alive

    def __hash__(self) -> int:
        return hash((self.topic, self.alive))

    def __repr__(self) -> str:
        return f"Liveliness(topic={self.topic!r}, alive={self.alive!r})"


#: What a node receives. Tell the two apart by type (``isinstance``, ``match``) or by ``kind``
#: (``"sample"`` | ``"liveliness"``), which type checkers narrow on just the same.
Delivery: TypeAlias = Sample | Liveliness


class Bus(Protocol):
    def subscribe(self, prefix: str, main: bool = False) -> None:
        """Deliver every payload published under ``prefix/`` (or on ``prefix`` itself). ``main``:
        this prefix carries what the node receives every tick, and a transport may wait on it
        more cheaply than on the others (the Zenoh adapter: a channel the waiting thread blocks on).
        At most one per bus; it changes nothing of what is delivered."""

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
