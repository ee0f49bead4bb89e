"""The in-memory bus keeps the Bus contract: samples and liveliness as two delivery types, and a
receive that never blocks (nothing can arrive while its single thread waits)."""

import time

from shared.bus import Liveliness, MemoryNetwork, Sample


def test_samples_and_liveliness_are_told_apart():
    net = MemoryNetwork()
    a, b = net.bus(), net.bus()
    a.declare_alive("r/alive/a")
    b.subscribe("r/data")
    b.watch_alive("r/alive")  # history: the token already there
    a.publish("r/data/1", b"x")
    a.publish("r/other", b"not subscribed")
    got = [b.receive(), b.receive()]
    assert got == [Liveliness("r/alive/a", True), Sample("r/data/1", b"x")]
    assert [d.kind for d in got] == ["liveliness", "sample"]
    a.close()
    assert b.receive(timeout_s=0) == Liveliness("r/alive/a", False)


def test_receive_on_an_empty_inbox_returns_none_at_once():
    bus = MemoryNetwork().bus()
    t0 = time.monotonic()
    assert bus.receive() is None  # "wait for ever" would hang a single-threaded network
    assert bus.receive(timeout_s=5.0) is None
    assert time.monotonic() - t0 < 1.0


def test_who_receives_follows_subscriptions_and_closes_made_after_a_topic_was_used():
    """The network keeps each topic's receivers; a later subscription, a new endpoint or a closed
    one must change them at once (the memo forgets), in attachment order."""
    net = MemoryNetwork()
    a, b = net.bus(), net.bus()
    b.subscribe("r/data")
    a.publish("r/data/1", b"1")  # the route of r/data/1 is now kept: [b]
    a.subscribe("r")
    a.publish("r/data/1", b"2")
    c = net.bus()
    c.subscribe("r/data/1")
    a.publish("r/data/1", b"3")
    b.close()
    a.publish("r/data/1", b"4")

    def drain(bus):
        out = []
        while (d := bus.receive()) is not None:
            out.append(d.payload)
        return out

    assert drain(a) == [b"2", b"3", b"4"]
    assert drain(b) == [b"1", b"2", b"3"]  # nothing after its close
    assert drain(c) == [b"3", b"4"]


def test_the_route_memo_never_grows_past_its_bound():
    net = MemoryNetwork()
    a, b = net.bus(), net.bus()
    b.subscribe("r")
    for i in range(3 * net.ROUTES_KEPT):
        a.publish(f"r/{i}", b"x")
    assert len(net._routes) <= net.ROUTES_KEPT
    assert sum(1 for _ in iter(b.receive, None)) == 3 * net.ROUTES_KEPT
