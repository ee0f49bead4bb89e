"""``python -m services.clock``: the clock service over Zenoh."""

from __future__ import annotations

import argparse
import time

from shared.bus.zenoh_bus import ZenohBus, zenoh_config
from shared.params import RunConfig
from shared.service import common_arguments, parse_config, serve, setup_logging

from .core import ClockCore


def main(config: RunConfig, connect: str, run_id: str, hosts: int, linger_s: float = 10.0) -> None:
    with ZenohBus(zenoh_config("client", connect=[connect])) as bus:
        clock = ClockCore(config, bus, run_id, expect_hosts=hosts)
        serve(bus, clock)
        # stay until every agent process has seen End and left, so that End is not lost
        deadline = time.monotonic() + linger_s
        while clock.alive and time.monotonic() < deadline:
            d = bus.receive(timeout_s=0.2)
            if d is not None:
                clock.handle(d)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(prog="python -m services.clock", description=__doc__)
    common_arguments(ap)
    ap.add_argument("--hosts", type=int, required=True, help="agent processes to wait for before tick 1")
    args = ap.parse_args()
    setup_logging(args.log_level)
    main(parse_config(ap, args.config_json), args.connect, args.run_id, args.hosts)
