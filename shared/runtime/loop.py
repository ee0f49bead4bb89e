"""The service loop: a node fed from its bus until it is done, and how a service is stopped."""

from __future__ import annotations

import contextlib
import signal
import time
from collections.abc import Iterator
from typing import Protocol

from shared.bus import Bus, Delivery
from shared.runtime.collector import fewer_collections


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
    with fewer_collections():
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
    """SIGTERM, SIGHUP or SIGINT arrived: unwind (closing the Zenoh session and stopping child
    processes on the way) and exit."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def exit_code(self) -> int:
        """The shell's convention for a process ended by the signal: 128 + its number."""
        return 128 + self.signum


def stop_on_signals(signals: tuple[int, ...] = (signal.SIGTERM, signal.SIGHUP, signal.SIGINT)) -> None:
    """Turn ``signals`` into :class:`Stopped` in the main thread, so that ``with`` blocks close
    their sessions and ``finally`` blocks stop their child processes (a container's ``docker
    stop``, ``rowsim up``'s Ctrl-C, a closed terminal's SIGHUP). Raised once: the same signals
    arriving again while the process unwinds are ignored, so that its clean-up runs to the end."""

    def stop(signum, _frame):
        for sig in signals:
            signal.signal(sig, signal.SIG_IGN)
        raise Stopped(signum)

    for sig in signals:
        signal.signal(sig, stop)


@contextlib.contextmanager
def stopped_by(signals: tuple[int, ...] = (signal.SIGTERM, signal.SIGHUP)) -> Iterator[None]:
    """:func:`stop_on_signals` for the duration of a ``with`` block (a command of the CLI, which
    may run inside a test's process), then the handlers that were there before."""
    previous = {sig: signal.getsignal(sig) for sig in signals}
    stop_on_signals(signals)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
