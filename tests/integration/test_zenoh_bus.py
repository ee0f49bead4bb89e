"""The Zenoh adapter between real processes on 127.0.0.1 (multicast scouting off)."""

import subprocess
import sys
import textwrap

import pytest

from shared.bus import Liveliness
from shared.bus.zenoh_bus import ZenohBus, zenoh_config

pytestmark = pytest.mark.integration

PUBLISHER = textwrap.dedent(
    """
    import sys
    from shared.bus.zenoh_bus import ZenohBus, zenoh_config
    endpoint, n = sys.argv[1], int(sys.argv[2])
    with ZenohBus(zenoh_config("client", connect=[endpoint])) as bus:
        bus.subscribe("test/go")
        bus.declare_alive("test/alive/pub")
        assert bus.receive(timeout_s=20) is not None, "no go signal"
        for i in range(n):
            bus.publish("test/data/" + str(i % 3), i.to_bytes(4, "little") * (1 + i % 50))
        bus.publish("test/done", b"")
        bus.receive(timeout_s=20)  # wait for the ack, so that nothing is cut off by closing
    """
)


def test_messages_cross_processes_reliably_with_liveliness(router):
    n = 5000
    with ZenohBus(zenoh_config("client", connect=[router])) as bus:
        bus.subscribe("test/data")
        bus.subscribe("test/done")
        bus.watch_alive("test/alive")
        child = subprocess.Popen([sys.executable, "-c", PUBLISHER, router, str(n)])
        try:
            d = bus.receive(timeout_s=20)
            assert d == Liveliness("test/alive/pub", alive=True)
            bus.publish("test/go", b"")
            got, done = [], False
            # no order across keys (the done marker may overtake data): count, as the tick barrier does
            while len(got) < n or not done:
                d = bus.receive(timeout_s=20)
                assert d is not None, f"time-out after {len(got)} of {n} messages: messages lost"
                if d.topic == "test/done":
                    done = True
                else:
                    got.append(d)
            # BLOCK congestion control: nothing dropped; one publisher per key keeps its order
            assert len(got) == n
            for key in range(3):
                seq = [int.from_bytes(d.payload[:4], "little") for d in got if d.topic == f"test/data/{key}"]
                assert seq == list(range(key, n, 3))
            assert all(len(d.payload) == 4 * (1 + int.from_bytes(d.payload[:4], "little") % 50) for d in got)
            bus.publish("test/go", b"")  # releases the child's final wait
            assert child.wait(timeout=20) == 0
            gone = bus.receive(timeout_s=20)
            assert gone == Liveliness("test/alive/pub", alive=False)
        finally:
            if child.poll() is None:
                child.kill()
