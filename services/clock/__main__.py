"""``python -m services.clock``: the clock service over Zenoh.

Every argument falls back to its ``ROWSIM_*`` variable (``shared/settings.py``): in a container
the clock is configured by the environment alone, and waits for ``--hosts`` (default: the
configuration's ``agents``, ``ROWSIM_AGENTS``) agent processes before tick 1.

``--listen ENDPOINT --access FILE``: the clock hosts the run's Zenoh router itself (what ``rowsim
run --transport zenoh`` does on one machine): the other processes connect to it, and each tick's
two trips go over one link each instead of two through a router process. It admits only the users
of the access file (0600, written by the launcher; gone once read) and enforces their access
control, as ``services.router`` does; it says ``router listening on …`` on stdout once it does.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time

from shared.bus.access import Access, AccessError, Credentials
from shared.bus.zenoh_bus import ZenohBus, router_config, zenoh_config
from shared.config import RunConfig
from shared.model.params import ConfigError
from shared.runtime.cli_args import common_arguments, log_level, resolve_common, setup_logging
from shared.runtime.loop import Stopped, serve, stop_on_signals
from shared.runtime.readiness import wait_for_endpoint, wait_for_ready
from shared.runtime.settings import check_url

from .core import DEFAULT_HOST_TIMEOUT_S, ClockCore, RunAborted


def main(
    config: RunConfig,
    connect: str,
    run_id: str,
    hosts: int,
    linger_s: float = 10.0,
    host_timeout_s: float = DEFAULT_HOST_TIMEOUT_S,
    listen: list[str] | None = None,
    access: Access | None = None,
) -> None:
    """Play the run as its clock; with ``listen`` (and ``access``) as the router of its bus too."""
    if listen:
        assert access is not None, "a hosted router needs its access"
        with router_config(listen, access) as router:
            bus = ZenohBus(router)
        print(f"router listening on {', '.join(listen)}", flush=True)  # the launcher's handshake
    else:
        bus = ZenohBus(zenoh_config("client", connect=[connect], credentials=Credentials.from_env()))
    with bus:
        clock = ClockCore(config, bus, run_id, expect_hosts=hosts, host_timeout_s=host_timeout_s)
        serve(bus, clock)
        # stay until every agent process has seen End and left, so that End is not lost
        deadline = time.monotonic() + linger_s
        while clock.members_alive and time.monotonic() < deadline:
            d = bus.receive(timeout_s=0.2)
            if d is not None:
                clock.handle(d)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(prog="python -m services.clock", description=__doc__)
    common_arguments(ap)
    ap.add_argument(
        "--wait-for",
        default=None,
        metavar="URL",
        help="before the run, wait until this URL answers ready, e.g. the metrics API's "
        "http://metrics_api:8000/api/v1/ready, so that it sees the whole run (env ROWSIM_WAIT_FOR)",
    )
    ap.add_argument(
        "--hosts",
        type=int,
        default=None,
        help="agent processes to wait for before tick 1 (default: the configuration's agents, $ROWSIM_AGENTS)",
    )
    ap.add_argument(
        "--host-timeout-s",
        type=float,
        default=DEFAULT_HOST_TIMEOUT_S,
        help="declare an agent process failed when its part of a tick takes longer than this (s)",
    )
    ap.add_argument(
        "--listen",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help="host the run's Zenoh router in this process, listening here (repeatable; needs --access)",
    )
    ap.add_argument("--access", default=None, metavar="FILE", help="the hosted router's access file (0600)")
    args = ap.parse_args()
    if bool(args.listen) != bool(args.access):
        ap.error("--listen and --access go together")
    access = None
    if args.access:
        try:
            access = Access.read(args.access)
        except AccessError as exc:
            ap.exit(2, f"{ap.prog}: error: {exc}\n")
    if not args.host_timeout_s > 0:
        ap.error("--host-timeout-s must be > 0")
    setup_logging(log_level(args, ap))
    config, connect, run_id = resolve_common(ap, args)
    wait_for = args.wait_for or os.environ.get("ROWSIM_WAIT_FOR", "").strip() or None
    if wait_for:
        try:
            check_url("--wait-for" if args.wait_for else "ROWSIM_WAIT_FOR", wait_for)
        except ConfigError as exc:
            ap.exit(2, f"{ap.prog}: error: {exc}\n")
    hosts = config.agents if args.hosts is None else args.hosts
    if hosts < 1:
        ap.exit(2, f"{ap.prog}: error: --hosts must be at least 1, got {hosts}\n")
    stop_on_signals()
    log = logging.getLogger("rowsim.clock")
    try:
        if wait_for:
            log.info("waiting for %s", wait_for)
            wait_for_ready(wait_for)
        if not args.listen:
            wait_for_endpoint(connect)
        where = ", ".join(args.listen) if args.listen else connect
        log.info("run %s: %s, waiting for %d agent processes on %s", run_id, config.strategy, hosts, where)
        main(config, connect, run_id, hosts, host_timeout_s=args.host_timeout_s, listen=args.listen, access=access)
    except Stopped as why:
        log.warning("stopped by %s", why)
    except (TimeoutError, RunAborted, ConnectionError) as exc:  # ConnectionError: wrong credentials, router lost
        log.error("%s", exc)
        sys.exit(1)
