"""Every service ends at once on SIGINT or SIGTERM, even delivered to a whole process group at
the same moment (a terminal's Ctrl-C, ``docker compose stop``) while its Zenoh peers close too."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from rowsim.launcher import free_port, shared_access, start_router, stop_processes
from shared.bus.zenoh_bus import ZenohBus, zenoh_config
from shared.config import RunConfig
from shared.protocol.topics import Topics

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_router_and_agents_exit_at_once_on_a_signal_to_their_group(sig):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    access = shared_access()
    router = start_router(endpoint, own_group=True, access=access)  # leads a new process group
    cfg = json.dumps(RunConfig(agents=3).to_dict())
    agents = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "services.vehicle_agent",
                "--connect",
                endpoint,
                "--run-id",
                "stop",
                "--config-json",
                cfg,
                "--host-id",
                f"agent-{i}",
            ],
            env=dict(os.environ, **access.credentials(f"agent-{i}").env()),
            process_group=router.pid,
        )
        for i in range(3)
    ]
    procs = [router, *agents]
    try:
        with ZenohBus(zenoh_config("client", connect=[endpoint], credentials=access.credentials("clock"))) as bus:
            bus.watch_alive(Topics("stop").alive)
            seen = set()
            while len(seen) < 3:
                d = bus.receive(timeout_s=20)
                assert d is not None, f"agents alive: {seen}"
                seen.add(d.topic)
            t0 = time.monotonic()
            os.killpg(router.pid, sig)
            for p in procs:
                assert p.wait(timeout=max(0.1, 3 - (time.monotonic() - t0))) == 0, p.args
    finally:
        stop_processes(procs)
