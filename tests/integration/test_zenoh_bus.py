"""The Zenoh adapter between real processes on 127.0.0.1 (multicast scouting off), each
authenticated as a user of the router's access: the child as agent process ``agent-0``, this one as
the clock, on keys of run ``bus`` each may publish on (an agent process puts on its ``part`` key
only: the access rules drop anything else it puts)."""

import os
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
    from shared.bus.access import Credentials
    from shared.bus.zenoh_bus import ZenohBus, zenoh_config
    endpoint, n = sys.argv[1], int(sys.argv[2])
    with ZenohBus(zenoh_config("client", connect=[endpoint], credentials=Credentials.from_env())) as bus:
        bus.subscribe("rowsim/bus/tick")
        bus.declare_alive("rowsim/bus/alive/agent-0")
        assert bus.receive(timeout_s=20) is not None, "no go signal"
        for i in range(n):
            bus.publish("rowsim/bus/part/agent-0", i.to_bytes(4, "little") * (1 + i % 50))
        bus.publish("rowsim/bus/part/agent-0", b"")  # the end marker
        bus.receive(timeout_s=20)  # wait for the ack, so that nothing is cut off by closing
    """
)


def test_messages_cross_processes_reliably_with_liveliness(router, router_access):
    n = 5000
    alive = "rowsim/bus/alive/agent-0"
    with ZenohBus(zenoh_config("client", connect=[router], credentials=router_access.credentials("clock"))) as bus:
        bus.subscribe("rowsim/bus/part/agent-0")
        bus.watch_alive("rowsim/bus/alive")
        env = dict(os.environ, **router_access.credentials("agent-0").env())
        child = subprocess.Popen([sys.executable, "-c", PUBLISHER, router, str(n)], env=env)
        try:
            d = bus.receive(timeout_s=20)
            assert d == Liveliness(alive, alive=True)
            bus.publish("rowsim/bus/tick", b"")
            got = []
            while True:
                d = bus.receive(timeout_s=20)
                assert d is not None, f"time-out after {len(got)} of {n} messages: messages lost {got[:3]}"
                if d.payload == b"":  # the end marker: one publisher on one key keeps its order
                    break
                got.append(d)
            # BLOCK congestion control: nothing dropped, nothing reordered
            assert len(got) == n
            assert [int.from_bytes(d.payload[:4], "little") for d in got] == list(range(n))
            assert all(len(d.payload) == 4 * (1 + int.from_bytes(d.payload[:4], "little") % 50) for d in got)
            bus.publish("rowsim/bus/tick", b"")  # releases the child's final wait
            assert child.wait(timeout=20) == 0
            gone = bus.receive(timeout_s=20)
            assert gone == Liveliness(alive, alive=False)
        finally:
            if child.poll() is None:
                child.kill()
