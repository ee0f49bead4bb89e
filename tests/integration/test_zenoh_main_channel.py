"""The Zenoh adapter's main channel (``subscribe(prefix, main=True)``): the wait blocks on a FIFO
channel of that prefix, and what comes any other way — other subscriptions, liveliness — wakes it
through the session-local doorbell; the alarm ends a wait at its timeout. Sessions authenticated
as the run's users, under the router's access control (an agent process may not publish ticks:
its doorbell, under the tick prefix, never leaves its session)."""

import threading

import pytest

from shared.bus import Liveliness, Sample
from shared.bus.zenoh_bus import ZenohBus, zenoh_config

pytestmark = pytest.mark.integration

TICK, END, ALIVE = "rowsim/bus/tick", "rowsim/bus/end", "rowsim/bus/alive"


def _bus(router: str, router_access, user: str) -> ZenohBus:
    return ZenohBus(zenoh_config("client", connect=[router], credentials=router_access.credentials(user)))


PING = b"ping"


def _handshake(publisher: ZenohBus, subscriber: ZenohBus, *topics: str) -> None:
    """Publish a ping on each of ``topics`` until ``subscriber`` hears it (the router knows its
    subscriptions then: what is published before may reach nobody), then drain what is left."""
    for topic in topics:
        for _ in range(200):
            publisher.publish(topic, PING)
            d = subscriber.receive(timeout_s=0.1)
            if isinstance(d, Sample) and d.topic == topic and d.payload == PING:
                break
        else:
            raise AssertionError(f"{topic}: the subscriber never heard a ping")
    while subscriber.receive(timeout_s=0.3) is not None:
        pass


def _receive_in_thread(bus: ZenohBus, timeout_s: float, bound_s: float) -> list:
    """``bus.receive(timeout_s)`` in a thread, joined for at most ``bound_s``: [its result], or []
    if it was still waiting (a hang detector, ``bound_s`` far beyond what a wake takes)."""
    out: list = []
    t = threading.Thread(target=lambda: out.append(bus.receive(timeout_s=timeout_s)), daemon=True)
    t.start()
    t.join(timeout=bound_s)
    return out


def test_a_delivery_of_another_subscription_wakes_a_wait_on_the_main_channel(router, router_access, monkeypatch):
    """Nothing comes on the main channel; a sample on another prefix is handed over by the
    doorbell. The router check and the wait's own timeout are pushed out of reach (an hour), so
    that only the ring can end the wait before the bound."""
    monkeypatch.setattr(ZenohBus, "ROUTER_CHECK_S", 3600.0)
    with _bus(router, router_access, "agent-0") as agent, _bus(router, router_access, "clock") as clock:
        agent.subscribe(TICK, main=True)
        agent.subscribe(END)
        _handshake(clock, agent, TICK, END)
        threading.Timer(0.5, lambda: clock.publish(END, b"the end")).start()
        assert _receive_in_thread(agent, 3600.0, bound_s=20.0) == [Sample(END, b"the end")]


def test_a_liveliness_change_wakes_a_wait_on_the_main_channel(router, router_access, monkeypatch):
    monkeypatch.setattr(ZenohBus, "ROUTER_CHECK_S", 3600.0)
    with _bus(router, router_access, "clock") as clock:
        clock.subscribe("rowsim/bus/part", main=True)
        clock.watch_alive(ALIVE)
        agent = _bus(router, router_access, "agent-0")
        threading.Timer(0.5, lambda: agent.declare_alive(f"{ALIVE}/agent-0")).start()
        try:
            assert _receive_in_thread(clock, 3600.0, bound_s=20.0) == [Liveliness(f"{ALIVE}/agent-0", alive=True)]
        finally:
            agent.close()


def test_a_wait_on_the_main_channel_ends_at_its_timeout(router, router_access, monkeypatch):
    """The alarm rings once the wait is due: None comes back, the wait does not hang."""
    monkeypatch.setattr(ZenohBus, "ROUTER_CHECK_S", 3600.0)
    with _bus(router, router_access, "agent-0") as agent:
        agent.subscribe(TICK, main=True)
        assert _receive_in_thread(agent, 0.3, bound_s=30.0) == [None]
        assert agent.receive(timeout_s=0) is None


def test_the_main_channel_and_the_others_lose_nothing(router, router_access):
    """A burst on the main prefix with samples on another prefix among it: every sample comes,
    each publisher's own in the order it published them; no ring is ever handed over."""
    n = 3000
    with _bus(router, router_access, "agent-0") as agent, _bus(router, router_access, "clock") as clock:
        agent.subscribe(TICK, main=True)
        agent.subscribe(END)
        _handshake(clock, agent, TICK, END)
        for i in range(n):
            clock.publish(TICK, i.to_bytes(4, "little"))
            if i % 100 == 0:
                clock.publish(END, i.to_bytes(4, "little"))
        ticks, ends = [], []
        while len(ticks) < n or len(ends) < n // 100:
            d = agent.receive(timeout_s=20)
            assert d is not None, f"time-out after {len(ticks)} ticks and {len(ends)} ends"
            assert isinstance(d, Sample) and d.topic in (TICK, END), d
            (ticks if d.topic == TICK else ends).append(int.from_bytes(d.payload, "little"))
        assert ticks == list(range(n))
        assert ends == list(range(0, n, 100))
        assert agent.receive(timeout_s=0.2) is None  # and nothing after: no ring delivered


def test_a_sample_on_the_doorbell_key_from_elsewhere_is_a_sample(open_router, router_access):
    """Only this bus's own rings (session-local, its token) are rings: anything else published on
    that key is delivered, for the acceptance rules to judge (a router without access control:
    the run's lets nobody put there)."""
    with _bus(open_router, router_access, "agent-0") as agent, _bus(open_router, router_access, "clock") as clock:
        agent.subscribe(TICK, main=True)
        _handshake(clock, agent, TICK)
        doorbell = f"{TICK}/{ZenohBus.DOORBELL}"
        clock.publish(doorbell, b"not a ring")
        assert agent.receive(timeout_s=20) == Sample(doorbell, b"not a ring")


def test_one_main_subscription_per_bus(router, router_access):
    with _bus(router, router_access, "agent-0") as agent:
        agent.subscribe(TICK, main=True)
        with pytest.raises(ValueError, match="a main subscription already"):
            agent.subscribe(END, main=True)
