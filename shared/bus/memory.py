"""An in-process bus: every node's inbox is a deque, delivery is a loop over them.

It carries the same bytes as the Zenoh adapter, so counts of messages and bytes are the same.
:meth:`MemoryNetwork.pump` delivers until every inbox is empty; with the nodes of a run attached
that plays the whole run in one process, running the same node code as the distributed stack.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

from mypy_extensions import mypyc_attr

from shared.bus.port import Delivery, Liveliness, Sample


def _matches(prefix: str, topic: str) -> bool:
    return topic == prefix or topic.startswith(prefix + "/")


class MemoryNetwork:
    """The shared medium of a set of :class:`MemoryBus` endpoints."""

    #: topics whose receivers are kept (a run publishes on a handful of keys, again every tick)
    ROUTES_KEPT = 1024

    def __init__(self) -> None:
        self.endpoints: list[MemoryBus] = []
        self.tokens: dict[str, MemoryBus] = {}
        #: topic -> the endpoints subscribed to it, in attachment order; forgotten whenever a
        #: subscription or an endpoint changes
        self._routes: dict[str, list[MemoryBus]] = {}

    def bus(self) -> MemoryBus:
        b = MemoryBus(self)
        self.endpoints.append(b)
        self._routes.clear()
        return b

    def receivers(self, topic: str) -> list[MemoryBus]:
        """The open endpoints subscribed to ``topic``, in the order they were attached."""
        route = self._routes.get(topic)
        if route is None:
            route = [ep for ep in self.endpoints if not ep.closed and any(_matches(p, topic) for p in ep.prefixes)]
            if len(self._routes) >= self.ROUTES_KEPT:
                self._routes.clear()
            self._routes[topic] = route
        return route

    def _broadcast_alive(self, topic: str, alive: bool) -> None:
        for ep in self.endpoints:
            if any(_matches(p, topic) for p in ep.alive_prefixes):
                ep.inbox.append(Liveliness(topic, alive))

    def pump(self, handlers: dict[MemoryBus, Callable[[Delivery], None]], done: Callable[[], bool]) -> None:
        """Deliver to each endpoint's handler in turn until ``done()`` or nothing is left."""
        while not done():
            moved = False
            for ep, handle in handlers.items():
                while ep.inbox:
                    handle(ep.inbox.popleft())
                    moved = True
            if not moved:
                return


# compiled (setup.py) as a Python class: its methods stay attributes that tests can wrap (a bus that
# loses what it publishes)
@mypyc_attr(native_class=False)
class MemoryBus:
    def __init__(self, network: MemoryNetwork):
        self.network = network
        self.prefixes: list[str] = []
        self.alive_prefixes: list[str] = []
        self.inbox: deque[Delivery] = deque()
        self.closed = False

    def subscribe(self, prefix: str, main: bool = False) -> None:
        self.prefixes.append(prefix)  # (main: every endpoint's inbox is one deque already)
        self.network._routes.clear()

    def watch_alive(self, prefix: str) -> None:
        self.alive_prefixes.append(prefix)
        for topic in sorted(self.network.tokens):  # history, as Zenoh's liveliness subscriber gives
            if _matches(prefix, topic):
                self.inbox.append(Liveliness(topic, True))

    def declare_alive(self, topic: str) -> None:
        self.network.tokens[topic] = self
        self.network._broadcast_alive(topic, True)

    def publish(self, topic: str, payload: bytes) -> None:
        d = Sample(topic, bytes(payload))
        for ep in self.network.receivers(topic):
            ep.inbox.append(d)

    def receive(self, timeout_s: float | None = None) -> Delivery | None:
        """The next delivery, or None at once when the inbox is empty, whatever ``timeout_s``.

        The network is single-threaded: deliveries are appended by the publishers' calls, so
        nothing can arrive while this caller waits; waiting (for ``timeout_s`` or for ever) could
        only delay the same None, or hang. That is within the :class:`Bus` contract ("at most").
        """
        return self.inbox.popleft() if self.inbox else None

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self.network._routes.clear()
        for topic in [t for t, b in self.network.tokens.items() if b is self]:
            del self.network.tokens[topic]
            self.network._broadcast_alive(topic, False)
