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
