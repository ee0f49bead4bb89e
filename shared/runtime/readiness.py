"""Waiting for another service before starting: an HTTP readiness URL, a router's TCP port.

Start order that does not rest on the orchestrator honouring health checks (podman 4.3 ignores
``service_healthy``)."""

from __future__ import annotations

import json
import socket
import time
import urllib.request


def wait_for_ready(url: str, timeout_s: float = 120.0, alive=lambda: True) -> None:
    """Poll ``url`` until it answers 200 with ``"status": "ready"``; raise :class:`TimeoutError` after
    ``timeout_s``, or :class:`RuntimeError` as soon as ``alive()`` turns false."""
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
