"""The Eclipse Zenoh adapter of the :class:`~shared.bus.port.Bus` port.

Facts it is built on (measured on these machines, see ``docs/architecture.md``): multicast
scouting is off and endpoints are explicit ``tcp/127.0.0.1:PORT``; every put uses
``CongestionControl.BLOCK`` and one priority, because the default DROP loses messages under load
and different priorities overtake each other; callbacks only enqueue (a blocking callback stalls
every subscriber of the session); the session is closed in ``close()``, since a subscriber still
open at interpreter exit hangs the process. Never ``fork`` after opening a session.
"""

from __future__ import annotations

import json
import queue

import zenoh

from shared.bus.port import Delivery, Liveliness, Sample


def zenoh_config(
    mode: str = "client", listen: list[str] | None = None, connect: list[str] | None = None
) -> zenoh.Config:
    """A Zenoh configuration for loopback use: no multicast scouting, explicit endpoints."""
    if mode not in ("client", "peer", "router"):
        raise ValueError(f"zenoh mode must be client, peer or router, got {mode!r}")
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps(mode))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    if listen:
        cfg.insert_json5("listen/endpoints", json.dumps(listen))
    if connect:
        cfg.insert_json5("connect/endpoints", json.dumps(connect))
        # keep retrying while the router starts rather than failing at once
        cfg.insert_json5("connect/timeout_ms", "30000")
    return cfg


class ZenohBus:
    """A :class:`Bus` over one Zenoh session."""

    #: Topics published often (ticks, frames) get a declared publisher; the rest use session.put.
    MAX_PUBLISHERS = 32

    def __init__(self, config: zenoh.Config):
        self.session = zenoh.open(config)
        self._inbox: queue.SimpleQueue[Delivery] = queue.SimpleQueue()
        self._subscribers: list = []
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._tokens: list = []
        self._closed = False

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self._inbox.put(Sample(str(sample.key_expr), sample.payload.to_bytes()))

    def _on_alive(self, sample: zenoh.Sample) -> None:
        self._inbox.put(Liveliness(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

    def subscribe(self, prefix: str) -> None:
        # "a/**" matches "a" itself too
        self._subscribers.append(self.session.declare_subscriber(prefix + "/**", self._on_sample))

    def watch_alive(self, prefix: str) -> None:
        self._subscribers.append(
            self.session.liveliness().declare_subscriber(prefix + "/**", self._on_alive, history=True)
        )

    def declare_alive(self, topic: str) -> None:
        self._tokens.append(self.session.liveliness().declare_token(topic))

    def publish(self, topic: str, payload: bytes) -> None:
        pub = self._publishers.get(topic)
        if pub is None and len(self._publishers) >= self.MAX_PUBLISHERS:
            self.session.put(
                topic, payload, congestion_control=zenoh.CongestionControl.BLOCK, priority=zenoh.Priority.DATA
            )
            return
        if pub is None:
            pub = self.session.declare_publisher(
                topic, congestion_control=zenoh.CongestionControl.BLOCK, priority=zenoh.Priority.DATA
            )
            self._publishers[topic] = pub
        pub.put(payload)

    def receive(self, timeout_s: float | None = None) -> Delivery | None:
        try:
            return self._inbox.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for tok in self._tokens:
            tok.undeclare()
        for sub in self._subscribers:
            sub.undeclare()
        for pub in self._publishers.values():
            pub.undeclare()
        self.session.close()

    def __enter__(self) -> ZenohBus:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
