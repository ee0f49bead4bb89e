"""``python -m services.vehicle_agent``: one vehicle-agent process over Zenoh.

Every argument falls back to its ``ROWSIM_*`` variable (``shared/settings.py``). Its identity is
``hostname-pid`` unless given: a container's hostname is unique per replica, so
``docker compose up --scale vehicle_agent=N`` gives N distinct hosts with no numbering.
"""

from __future__ import annotations

import argparse
import logging
import os
import socket
import sys

from shared.bus.access import Credentials
from shared.bus.zenoh_bus import ZenohBus, zenoh_config
from shared.config import RunConfig
from shared.protocol.messages import DecodeMemo
from shared.runtime.cli_args import common_arguments, log_level, resolve_common, setup_logging
from shared.runtime.loop import Stopped, serve, stop_on_signals
from shared.runtime.readiness import wait_for_endpoint

from .host import AgentHost


def main(config: RunConfig, connect: str, run_id: str, host_id: str) -> None:
    with ZenohBus(zenoh_config("client", connect=[connect], credentials=Credentials.from_env())) as bus:
        host = AgentHost(config, bus, run_id, host_id)
        # this process hears its own frame and V2X messages back: what they decode to is known
        memo = DecodeMemo()
        host.decode, host.encode = memo.decode_or_log, memo.encode
        serve(bus, host)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(prog="python -m services.vehicle_agent", description=__doc__)
    common_arguments(ap)
    ap.add_argument("--host-id", default=None, help="this process's name (default: hostname-pid)")
    args = ap.parse_args()
    setup_logging(log_level(args, ap))
    config, connect, run_id = resolve_common(ap, args)
    host_id = args.host_id or f"{socket.gethostname()}-{os.getpid()}"
    stop_on_signals()
    log = logging.getLogger("rowsim.agent")
    try:
        wait_for_endpoint(connect)
        log.info("run %s: agent process %s on %s", run_id, host_id, connect)
        main(config, connect, run_id, host_id)
    except Stopped as why:
        log.warning("%s stopped by %s", host_id, why)
    except (TimeoutError, ConnectionError) as exc:  # ConnectionError: wrong credentials, router lost
        log.error("%s", exc)
        sys.exit(1)
