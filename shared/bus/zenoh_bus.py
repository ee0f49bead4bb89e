"""The Eclipse Zenoh adapter of the :class:`~shared.bus.port.Bus` port.

Facts it is built on (measured on these machines, see ``docs/architecture.md``): multicast
scouting is off and endpoints are explicit ``tcp/127.0.0.1:PORT``; every put uses
``CongestionControl.BLOCK`` and one priority, because the default DROP loses messages under load
and different priorities overtake each other; callbacks only enqueue (a blocking callback stalls
every subscriber of the session); the session is closed in ``close()``, since a subscriber still
open at interpreter exit hangs the process. Never ``fork`` after opening a session.

Every session authenticates to the router with its run's credentials (:mod:`shared.bus.access`);
a client session that loses the router it opened with raises :class:`RouterLost` from
``receive``: a run cannot resume on a restarted router (docs/architecture.md, "Security").
"""

from __future__ import annotations

import json
import queue
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import zenoh

from shared.bus.access import PASSWORD_VAR, USER_VAR, Access, Credentials, write_private
from shared.bus.port import Delivery, Liveliness, Sample


class RouterLost(ConnectionError):
    """The session's router went away (died, or restarted: a new router is not the same bus)."""


class BusUnreachable(ConnectionError):
    """The session could not connect: no router there, or it refused these credentials."""


def zenoh_config(
    mode: str = "client",
    listen: list[str] | None = None,
    connect: list[str] | None = None,
    credentials: Credentials | None = None,
    dictionary_file: str | None = None,
    acl: dict | None = None,
) -> zenoh.Config:
    """A Zenoh configuration for loopback use: no multicast scouting, explicit endpoints.

    ``credentials``: the session's user and password (``transport/auth/usrpwd``); a router takes
    instead the ``dictionary_file`` of every user's password and its ``access_control`` (``acl``).
    """
    if mode not in ("client", "peer", "router"):
        raise ValueError(f"zenoh mode must be client, peer or router, got {mode!r}")
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps(mode))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    if listen:
        cfg.insert_json5("listen/endpoints", json.dumps(listen))
    if mode != "client" and not connect:
        # a router or peer first spends scouting/delay (500 ms) looking for others before its open
        # returns; with multicast off and nothing to connect to there are none (measured: open in
        # 3 ms, not 504 ms — each run over Zenoh starts half a second sooner)
        cfg.insert_json5("scouting/delay", "0")
    if connect:
        cfg.insert_json5("connect/endpoints", json.dumps(connect))
        # keep retrying while the router starts rather than failing at once
        cfg.insert_json5("connect/timeout_ms", "30000")
    if credentials is not None:
        cfg.insert_json5(
            "transport/auth/usrpwd", json.dumps({"user": credentials.user, "password": credentials.password})
        )
    if dictionary_file is not None:
        cfg.insert_json5("transport/auth/usrpwd", json.dumps({"dictionary_file": dictionary_file}))
    if acl is not None:
        cfg.insert_json5("access_control", json.dumps(acl))
    return cfg


@contextmanager
def router_config(listen: list[str], access: Access) -> Iterator[zenoh.Config]:
    """The configuration of a router session listening on ``listen`` for the users of ``access``,
    enforcing their access control. Open the session inside the block: the password dictionary it
    reads lives in a private directory (0700) that is gone once the block is left (measured:
    sessions still authenticate once the file is gone)."""
    with tempfile.TemporaryDirectory(prefix="rowsim-router-") as private:  # 0700
        dictionary = write_private(Path(private) / "users", access.dictionary())
        yield zenoh_config("router", listen=listen, dictionary_file=str(dictionary), acl=access.acl())


class ZenohBus:
    """A :class:`Bus` over one Zenoh session."""

    #: Topics published often (ticks, frames) get a declared publisher; the rest use session.put.
    MAX_PUBLISHERS = 32
    #: how often a wait for a delivery looks whether the router is still the one it opened with, s
    ROUTER_CHECK_S = 0.5
    #: how long a vanished token waits to be told apart from a lost router, s (seen: < 0.05 s)
    ROUTER_SETTLE_S = 0.1

    def __init__(self, config: zenoh.Config):
        try:
            self.session = zenoh.open(config)
        except zenoh.ZError as exc:
            why = str(exc).split(" at ")[0]
            if json.loads(config.get_json("mode")) == "router":  # the clock hosting the run's router
                raise BusUnreachable(f"could not listen as the run's Zenoh router — {why}") from None
            raise BusUnreachable(
                f"could not connect to the Zenoh router: it is not there, or it refused this session's "
                f"credentials ({USER_VAR}, {PASSWORD_VAR}) — {why}"
            ) from None
        #: the router this session opened with (client mode); losing it ends the session's run
        self._routers = set(map(str, self.session.info.routers_zid()))
        self._inbox: queue.SimpleQueue[Delivery] = queue.SimpleQueue()
        self._subscribers: list = []
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._tokens: list = []
        self._closed = False

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self._inbox.put(Sample(str(sample.key_expr), sample.payload.to_bytes()))

    def _router_lost(self) -> bool:
        return bool(self._routers) and not self._routers & set(map(str, self.session.info.routers_zid()))

    def _on_alive(self, sample: zenoh.Sample) -> None:
        if sample.kind != zenoh.SampleKind.PUT and self._router_lost():
            return  # every token vanishes with the router: not a process that failed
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
        """As :meth:`Bus.receive`; raises :class:`RouterLost` once the router has gone — found out
        before waiting: a delivery already in the inbox came before the loss and is handed over."""
        try:
            d: Delivery | None = self._inbox.get_nowait()
        except queue.Empty:
            d = None
        if isinstance(d, Sample):
            return d  # a lockstep's common case: no call into Zenoh for its routers (about 4 µs)
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            if d is None:
                if self._router_lost():
                    raise RouterLost(
                        "lost the Zenoh router mid-run (it exited or restarted): the run cannot resume — the "
                        "messages in flight and every process's liveliness went with it, and the lockstep has "
                        "no way to replay them"
                    )
                left = (
                    self.ROUTER_CHECK_S if deadline is None else min(self.ROUTER_CHECK_S, deadline - time.monotonic())
                )
                try:
                    d = self._inbox.get(timeout=max(0.0, left))
                except queue.Empty:
                    if deadline is not None and time.monotonic() >= deadline:
                        return None
                    continue
            if isinstance(d, Liveliness) and not d.alive and self._routers:
                # a token that vanishes with the router may be told before the link is seen down
                # (a session that is the router has none to lose: at a run's end its clock saw each
                # agent process leave a settling time after the last, 0.1 s each, for nothing)
                time.sleep(self.ROUTER_SETTLE_S)
                if self._router_lost():
                    d = None
                    continue  # raised at the top
            return d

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
