"""The service loop: a node fed from its bus until it is done, and how a service is stopped."""

from __future__ import annotations

import signal
import time
from typing import Protocol

from shared.bus import Bus, Delivery


class Node(Protocol):
    done: bool

    def start(self) -> None: ...

    def handle(self, d: Delivery) -> None: ...


def serve(bus: Bus, node: Node, idle_timeout_s: float = 120.0) -> None:
    """Feed ``node`` from ``bus`` until it is done; give up after ``idle_timeout_s`` of silence.

    A node with a ``poll()`` method (the clock's host time-out) has it called whenever nothing
    has arrived for a second — only once the inbox is drained, so that a node that was itself held
    up never blames others for messages still waiting in its own inbox.
    """
    node.start()
    poll = getattr(node, "poll", None)
    last = time.monotonic()
    while not node.done:
        d = bus.receive(timeout_s=1.0)
        if d is None:
            if poll is not None:
                poll()
            if time.monotonic() - last > idle_timeout_s:
                raise TimeoutError(f"nothing received for {idle_timeout_s:.0f} s")
            continue
        last = time.monotonic()
        node.handle(d)


class Stopped(Exception):
    """SIGTERM or SIGINT arrived: unwind (closing the Zenoh session on the way) and exit 0."""


def stop_on_signals() -> None:
    """Turn SIGTERM and SIGINT into :class:`Stopped` in the main thread, so that ``with`` blocks
    close their sessions (a container's ``docker stop``, ``rowsim up``'s Ctrl-C)."""

    def stop(signum, _frame):
        raise Stopped(signal.Signals(signum).name)

    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, stop)
