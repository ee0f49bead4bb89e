"""What every service process shares: arguments, logging, the receive loop."""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import socket
import sys
import time
import urllib.request
from typing import Protocol

from shared.bus import Bus, Delivery
from shared.config import RunConfig
from shared.model.params import ConfigError
from shared.runtime.settings import VARIABLES, check_endpoint, check_run_id, run_config_from_env


class Node(Protocol):
    done: bool

    def start(self) -> None: ...

    def handle(self, d: Delivery) -> None: ...


def serve(bus: Bus, node: Node, idle_timeout_s: float = 120.0) -> None:
    """Feed ``node`` from ``bus`` until it is done; give up after ``idle_timeout_s`` of silence.

    A node with a ``poll()`` method (the clock's host time-out) has it called whenever nothing
    has arrived for a second — only once the inbox is drained, so that a node that was itself held
    up never blames others for messages still waiting in its own inbox.
    """
    node.start()
    poll = getattr(node, "poll", None)
    last = time.monotonic()
    while not node.done:
        d = bus.receive(timeout_s=1.0)
        if d is None:
            if poll is not None:
                poll()
            if time.monotonic() - last > idle_timeout_s:
                raise TimeoutError(f"nothing received for {idle_timeout_s:.0f} s")
            continue
        last = time.monotonic()
        node.handle(d)


def common_arguments(parser: argparse.ArgumentParser) -> None:
    """The arguments every run service takes; each falls back to its ``ROWSIM_*`` variable."""
    parser.add_argument(
        "--connect",
        default=None,
        help=f"Zenoh endpoint of the router (default $ROWSIM_ROUTER or {VARIABLES['ROWSIM_ROUTER'][0]})",
    )
    parser.add_argument(
        "--run-id", default=None, help="key-expression chunk naming the run (default $ROWSIM_RUN_ID or demo)"
    )
    parser.add_argument(
        "--config-json",
        default=None,
        help="the run configuration as JSON (RunConfig.to_dict); default: from the ROWSIM_* variables",
    )
    parser.add_argument("--log-level", default=None, help="default $ROWSIM_LOG_LEVEL or WARNING")


def resolve_common(parser: argparse.ArgumentParser, args: argparse.Namespace) -> tuple[RunConfig, str, str]:
    """(configuration, router endpoint, run id) from the arguments, else from the environment;
    a bad value exits with code 2 and a message naming it."""
    try:
        config = config_from_json(args.config_json) if args.config_json is not None else run_config_from_env()
        connect = args.connect or check_endpoint(
            "ROWSIM_ROUTER", os.environ.get("ROWSIM_ROUTER") or VARIABLES["ROWSIM_ROUTER"][0]
        )
        run_id = args.run_id or check_run_id(
            "ROWSIM_RUN_ID", os.environ.get("ROWSIM_RUN_ID") or VARIABLES["ROWSIM_RUN_ID"][0]
        )
    except ConfigError as exc:
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
    return config, connect, run_id


def config_from_json(text: str) -> RunConfig:
    try:
        return RunConfig.from_dict(json.loads(text))
    except (ValueError, TypeError) as exc:  # ConfigError is a ValueError
        raise ConfigError(f"bad --config-json: {exc}") from None


def parse_config(parser: argparse.ArgumentParser, text: str) -> RunConfig:
    try:
        return config_from_json(text)
    except ConfigError as exc:
        parser.error(str(exc))
        raise  # unreachable: parser.error exits


class Stopped(Exception):
    """SIGTERM or SIGINT arrived: unwind (closing the Zenoh session on the way) and exit 0."""


def stop_on_signals() -> None:
    """Turn SIGTERM and SIGINT into :class:`Stopped` in the main thread, so that ``with`` blocks
    close their sessions (a container's ``docker stop``, ``rowsim up``'s Ctrl-C)."""

    def stop(signum, _frame):
        raise Stopped(signal.Signals(signum).name)

    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, stop)


def wait_for_ready(url: str, timeout_s: float = 120.0, alive=lambda: True) -> None:
    """Poll ``url`` until it answers 200 with ``"status": "ready"``; raise :class:`TimeoutError` after
    ``timeout_s``, or :class:`RuntimeError` as soon as ``alive()`` turns false. Start order that does not
    depend on the orchestrator honouring health checks (podman 4.3 ignores ``service_healthy``)."""
    deadline = time.monotonic() + timeout_s
    while True:
        if not alive():
            raise RuntimeError(f"gave up waiting for {url}: the service exited")
        try:
            with urllib.request.urlopen(url, timeout=2.0) as r:
                if json.loads(r.read()).get("status") == "ready":
                    return
        except (OSError, ValueError):
            pass
        if time.monotonic() > deadline:
            raise TimeoutError(f"{url} was not ready within {timeout_s:.0f} s")
        time.sleep(0.2)


def wait_for_endpoint(endpoint: str, timeout_s: float = 120.0) -> None:
    """Until a TCP endpoint (``tcp/host:port``) accepts connections: opening a Zenoh session before
    the router listens costs its connect retries' back-off (seconds), polling here costs 0.1 s.
    Other protocols are left to Zenoh's own retries."""
    proto, _, address = endpoint.partition("/")
    host, _, port = address.rpartition(":")
    if proto != "tcp" or not port.isdigit():
        return
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            socket.create_connection((host.strip("[]"), int(port)), timeout=1.0).close()
            return
        except OSError:
            if time.monotonic() > deadline:
                raise TimeoutError(
                    f"the router {endpoint} did not accept connections within {timeout_s:.0f} s"
                ) from None
            time.sleep(0.1)


def log_level(args: argparse.Namespace) -> str:
    return args.log_level or os.environ.get("ROWSIM_LOG_LEVEL") or VARIABLES["ROWSIM_LOG_LEVEL"][0]


def setup_logging(level: str) -> None:
    logging.basicConfig(level=level.upper(), stream=sys.stderr, format="%(asctime)s %(name)s %(levelname)s %(message)s")


__all__ = [
    "serve",
    "common_arguments",
    "resolve_common",
    "parse_config",
    "config_from_json",
    "setup_logging",
    "log_level",
    "stop_on_signals",
    "Stopped",
    "wait_for_ready",
    "wait_for_endpoint",
    "ConfigError",
]
