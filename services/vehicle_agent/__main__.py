"""``python -m services.vehicle_agent``: one vehicle-agent process over Zenoh."""

from __future__ import annotations

import argparse
import os
import socket

from shared.bus.zenoh_bus import ZenohBus, zenoh_config
from shared.params import RunConfig
from shared.service import common_arguments, parse_config, serve, setup_logging

from .host import AgentHost


def main(config: RunConfig, connect: str, run_id: str, host_id: str) -> None:
    with ZenohBus(zenoh_config("client", connect=[connect])) as bus:
        serve(bus, AgentHost(config, bus, run_id, host_id))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(prog="python -m services.vehicle_agent", description=__doc__)
    common_arguments(ap)
    ap.add_argument("--host-id", default=None, help="this process's name (default: hostname-pid)")
    args = ap.parse_args()
    setup_logging(args.log_level)
    host_id = args.host_id or f"{socket.gethostname()}-{os.getpid()}"
    main(parse_config(ap, args.config_json), args.connect, args.run_id, host_id)
