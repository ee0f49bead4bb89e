"""The Eclipse Zenoh adapter of the :class:`~shared.bus.port.Bus` port.

Facts it is built on (measured on these machines, see ``docs/architecture.md``): multicast
scouting is off and endpoints are explicit ``tcp/127.0.0.1:PORT``; every put uses
``CongestionControl.BLOCK`` and one priority, because the default DROP loses messages under load
and different priorities overtake each other; callbacks only enqueue (a blocking callback stalls
every subscriber of the session); the session is closed in ``close()``, since a subscriber still
open at interpreter exit hangs the process. Never ``fork`` after opening a session.

The waiting thread and Zenoh's (issue 16, fifteenth step): a callback subscriber's callback runs
in a Python thread of zenoh-python's (``indirect``), so every sample crosses two thread handoffs
before :meth:`ZenohBus.receive` has it — Zenoh's network thread to that thread, that thread to the
waiting one. A node's *main* subscription (``subscribe(prefix, main=True)``: what arrives every
tick) is a FIFO channel instead, and the waiting thread blocks on it directly (the GIL released):
one handoff, and Python never runs in Zenoh's threads (measured: a round trip between two
processes 290 → 235 µs, 137 → 108 µs of CPU each side; ``docs/benchmarks.md``). Everything else —
other subscriptions, liveliness — still comes through callbacks; each then rings the *doorbell*, a
put only this session sees (``Locality.SESSION_LOCAL``) on a key under the main prefix, carrying
this bus's own token, which wakes the wait. An *alarm* thread rings it too once a wait is due to
end (its timeout, or the next look at the router), so timeouts hold to within ``ALARM_S``.

Every session authenticates to the router with its run's credentials (:mod:`shared.bus.access`);
a client session that loses the router it opened with raises :class:`RouterLost` from
``receive``: a run cannot resume on a restarted router (docs/architecture.md, "Security").
"""

from __future__ import annotations

import json
import os
import queue
import tempfile
import threading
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
    #: how often the alarm looks whether a wait on the main channel is due to end, s
    ALARM_S = 0.02
    #: what the main channel holds before Zenoh's thread waits for the node to take some: a
    #: lockstep node has a few samples a tick in flight (its process's parts, a tick)
    MAIN_CAPACITY = 4096
    #: the last key chunk of the doorbell, under the main prefix
    DOORBELL = "_doorbell"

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
        #: the main subscription (a FIFO channel) and its doorbell, once declared
        self._main: zenoh.Subscriber | None = None
        self._doorbell = ""
        self._ring_token = os.urandom(16)  # what tells this bus's rings from a sample on the doorbell key
        #: the wait on the main channel: whether one is under way, and when it is due to end
        #: (time.monotonic()); written by the waiting thread, read by the alarm
        self._waiting = False
        self._wake_at = 0.0
        self._stop_alarm = threading.Event()

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self._inbox.put(Sample(str(sample.key_expr), sample.payload.to_bytes()))
        self._ring()

    def _ring(self) -> None:
        """Wake a wait on the main channel (a callback's delivery is in the inbox; the alarm; or
        the bus closing)."""
        if self._main is not None:
            try:
                self.session.put(self._doorbell, self._ring_token, allowed_destination=zenoh.Locality.SESSION_LOCAL)
            except zenoh.ZError:
                pass  # closed meanwhile: no wait left to wake

    def _alarm(self) -> None:
        while not self._stop_alarm.wait(self.ALARM_S):
            if self._waiting and time.monotonic() >= self._wake_at:
                self._ring()

    def _router_lost(self) -> bool:
        return bool(self._routers) and not self._routers & set(map(str, self.session.info.routers_zid()))

    def _on_alive(self, sample: zenoh.Sample) -> None:
        if sample.kind != zenoh.SampleKind.PUT and self._router_lost():
            return  # every token vanishes with the router: not a process that failed
        self._inbox.put(Liveliness(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))
        self._ring()

    def subscribe(self, prefix: str, main: bool = False) -> None:
        """As :meth:`Bus.subscribe`; ``main``: the prefix of what arrives every tick, which the wait
        takes from a FIFO channel directly (at most one per bus; see the module's docstring)."""
        # "a/**" matches "a" itself too
        if not main:
            self._subscribers.append(self.session.declare_subscriber(prefix + "/**", self._on_sample))
            return
        if self._main is not None:
            raise ValueError(f"this bus has a main subscription already ({self._main.key_expr}): not {prefix} too")
        self._doorbell = f"{prefix}/{self.DOORBELL}"
        self._main = self.session.declare_subscriber(prefix + "/**", zenoh.handlers.FifoChannel(self.MAIN_CAPACITY))
        self._subscribers.append(self._main)
        threading.Thread(target=self._alarm, name="zenoh-bus-alarm", daemon=True).start()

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
        d = self._ready()
        if isinstance(d, Sample):
            return d  # a lockstep's common case: no call into Zenoh for its routers (about 4 µs)
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            if d is None:
                if self._closed:
                    return None  # closed by another thread meanwhile: nothing more comes
                if self._router_lost():
                    raise RouterLost(
                        "lost the Zenoh router mid-run (it exited or restarted): the run cannot resume — the "
                        "messages in flight and every process's liveliness went with it, and the lockstep has "
                        "no way to replay them"
                    )
                left = (
                    self.ROUTER_CHECK_S if deadline is None else min(self.ROUTER_CHECK_S, deadline - time.monotonic())
                )
                d = self._wait(max(0.0, left))
                if d is None:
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

    def _ready(self) -> Delivery | None:
        """A delivery that is in already (the callbacks' inbox first), without waiting; else None."""
        if not self._inbox.empty():
            return self._inbox.get_nowait()
        main = self._main
        while main is not None:
            s = main.try_recv()
            if s is None:
                return None
            d = self._sample(s)
            if d is not None:
                return d
            if not self._inbox.empty():  # a ring: what it rang for
                return self._inbox.get_nowait()
        return None

    def _wait(self, left: float) -> Delivery | None:
        """The next delivery, waiting at most ``left`` seconds (to within ``ALARM_S`` on the main
        channel); None if none came."""
        main = self._main
        if main is None:
            try:
                return self._inbox.get(timeout=left)
            except queue.Empty:
                return None
        # (what was in already, ``receive`` took: anything since comes with a ring, or is the sample)
        self._wake_at = time.monotonic() + left
        while True:
            self._waiting = True
            try:
                s = main.recv()  # the GIL released; a ring wakes it (a callback's delivery, the alarm)
            finally:
                self._waiting = False
            if self._closed:
                return None
            d = self._sample(s)
            if d is not None:
                return d
            if not self._inbox.empty():
                return self._inbox.get_nowait()
            if time.monotonic() >= self._wake_at:
                return None

    def _sample(self, s: zenoh.Sample) -> Sample | None:
        """The delivery of a sample of the main channel; None for this bus's own ring."""
        topic, payload = str(s.key_expr), s.payload.to_bytes()
        if topic == self._doorbell and payload == self._ring_token:
            return None
        return Sample(topic, payload)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._stop_alarm.set()
        self._ring()  # a wait under way in another thread ends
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
