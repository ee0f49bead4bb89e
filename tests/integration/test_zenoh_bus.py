"""The Zenoh adapter between real processes on 127.0.0.1 (multicast scouting off), each
authenticated as a user of the router's access: the child as agent process ``agent-0``, this one as
the clock, on keys of run ``bus`` each may publish on (an agent process puts on its ``part`` key
only: the access rules drop anything else it puts)."""

import os
import subprocess
import sys
import textwrap

import pytest

from rowsim.launcher import free_port
from shared.bus import Liveliness
from shared.bus.zenoh_bus import ZenohBus, router_config, zenoh_config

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


ALIVE = "rowsim/bus/alive/agent-0"


def _token_comes_and_goes(watcher: ZenohBus, endpoint: str, router_access, monkeypatch) -> list[float]:
    """An agent process's session declares its token and leaves; ``watcher`` sees both. Returns
    the sleeps ``watcher.receive`` took while telling the token's end (``time.sleep`` recorded)."""
    watcher.watch_alive("rowsim/bus/alive")
    creds = router_access.credentials("agent-0")
    with ZenohBus(zenoh_config("client", connect=[endpoint], credentials=creds)) as agent:
        agent.declare_alive(ALIVE)
        assert watcher.receive(timeout_s=20) == Liveliness(ALIVE, alive=True)
    sleeps: list[float] = []
    monkeypatch.setattr("shared.bus.zenoh_bus.time.sleep", sleeps.append)
    assert watcher.receive(timeout_s=20) == Liveliness(ALIVE, alive=False)
    return sleeps


def test_a_client_waits_before_telling_a_vanished_token(router, router_access, monkeypatch):
    """A client tells a token's end only once the router-loss check has settled: tokens vanish
    with a lost router too, and may be told before the link is seen down."""
    creds = router_access.credentials("clock")
    with ZenohBus(zenoh_config("client", connect=[router], credentials=creds)) as clock:
        assert _token_comes_and_goes(clock, router, router_access, monkeypatch) == [ZenohBus.ROUTER_SETTLE_S]


def test_the_router_tells_a_vanished_token_at_once(router_access, monkeypatch):
    """A session that is the router (the clock hosting it) has no router to lose: it tells a
    token's end without the settling wait (at a run's end it waited 0.1 s per agent process)."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with router_config([endpoint], router_access) as config:
        host = ZenohBus(config)
    with host:
        assert _token_comes_and_goes(host, endpoint, router_access, monkeypatch) == []


def test_a_router_opens_without_a_scouting_delay():
    """A router or peer with nothing to connect to does not spend scouting/delay (500 ms by
    default) scouting for others: multicast is off, so there are none. A client keeps Zenoh's."""
    assert zenoh_config("router", listen=["tcp/127.0.0.1:7447"]).get_json("scouting/delay") == "0"
    assert zenoh_config("peer").get_json("scouting/delay") == "0"
    assert zenoh_config("client", connect=["tcp/127.0.0.1:7447"]).get_json("scouting/delay") == "null"
