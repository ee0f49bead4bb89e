"""The transport port the services are written against.

A node (clock, agent host, recorder) publishes payloads on topics and pulls what reaches it from
one inbox, in whatever order the transport delivers; nodes never depend on that order. Liveliness
of agent processes is delivered through the same inbox.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True)
class Delivery:
    """A payload received on ``topic``; for liveliness changes ``alive`` is True or False."""

    topic: str
    payload: bytes = b""
    alive: bool | None = None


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
        """Next delivery, waiting at most ``timeout_s`` (None: wait for ever); None on time-out."""

    def close(self) -> None:
        """Release the transport; liveliness tokens disappear."""
