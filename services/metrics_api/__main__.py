"""``python -m services.metrics_api``: the metrics service — watches the bus, serves REST."""

from __future__ import annotations

import argparse
import os
import sys
import threading
from pathlib import Path

from shared.bus.access import AccessError, Credentials
from shared.model.params import ConfigError
from shared.results.files import BadDestination, check_db
from shared.runtime.cli_args import setup_logging
from shared.runtime.loop import Stopped, stop_on_signals
from shared.runtime.readiness import wait_for_endpoint
from shared.runtime.settings import check_endpoint

from .access import TOKEN_ENV, api_token
from .early import MAX_EARLY_BYTES, MAX_EARLY_MESSAGES
from .watcher import WatcherLimits


def main(
    port: int,
    db: str,
    connect: str | None,
    host: str = "127.0.0.1",
    log_level: str = "WARNING",
    token: str | None = None,
    limits: WatcherLimits | None = None,
) -> None:
    """Serve the store on ``host``:``port`` (127.0.0.1 by default: only this machine), watching
    ``connect``'s bus if given; ``token``: what the API requires (``access``); ``limits``: what the
    watcher holds at most."""
    import uvicorn

    from .app import create_app
    from .store import Store
    from .watcher import Watcher

    store = Store(db)
    watcher = None
    bus = None
    thread = None
    try:
        if connect:
            from shared.bus.access import Credentials
            from shared.bus.zenoh_bus import ZenohBus, zenoh_config

            wait_for_endpoint(connect, timeout_s=30.0)  # as long as Zenoh's own connect timeout
            bus = ZenohBus(zenoh_config("client", connect=[connect], credentials=Credentials.from_env()))
            watcher = Watcher(bus, store, limits=limits)
            watcher.start()
            thread = threading.Thread(target=watcher.serve, name="watcher", daemon=True)
            thread.start()
        app = create_app(store, watcher, token=token)
        # the junction the page draws takes a second to derive: do it now, not on the first visit
        threading.Thread(target=warm_geometry, name="geometry", daemon=True).start()
        print(page_line(host, port, db, connect), file=sys.stderr, flush=True)
        # uvicorn shuts down gracefully on SIGTERM/SIGINT, then raises the signal again to the
        # handler it found: make that one unwind through the finally below and exit 0
        stop_on_signals()
        try:
            uvicorn.run(app, host=host, port=port, log_level=log_level.lower())
        except Stopped:
            pass
    finally:
        if watcher is not None and thread is not None:
            watcher.stopped.set()
            thread.join(timeout=5)
        if bus is not None:
            bus.close()
        store.close()


#: where the service listens unless told: this machine only (compose passes --host 0.0.0.0)
DEFAULT_HOST = "127.0.0.1"


def warm_geometry() -> None:
    from shared.model.params import ModelParams

    from .replay import geometry

    geometry(ModelParams())


def page_line(host: str, port: int, db: str, connect: str | None) -> str:
    """What the service says when it starts: where its web page and its API are."""
    shown = "127.0.0.1" if host in ("0.0.0.0", "::", "") else host
    base = f"http://{shown}:{port}"
    watching = f", watching {connect}" if connect else ""
    return f"rowsim metrics service: web view {base}/ · API {base}/api/v1/runs (store {db}{watching})"


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="rowsim metrics-api", description=__doc__)
    ap.add_argument("--port", default=None, help="(default $ROWSIM_PORT or 8000)")
    ap.add_argument(
        "--host", default=DEFAULT_HOST, help="address to listen on (default: this machine only; 0.0.0.0 in a container)"
    )
    ap.add_argument(
        "--db", default=os.environ.get("ROWSIM_DB") or "runs/rowsim.sqlite", help="SQLite file (env ROWSIM_DB)"
    )
    ap.add_argument(
        "--connect",
        default=os.environ.get("ROWSIM_ROUTER") or os.environ.get("ROWSIM_ZENOH") or None,
        help="Zenoh router endpoint to watch (env ROWSIM_ROUTER, or ROWSIM_ZENOH); none: serve the store only",
    )
    ap.add_argument(
        "--log-level", default=os.environ.get("ROWSIM_LOG_LEVEL") or "WARNING", help="(env ROWSIM_LOG_LEVEL)"
    )
    ap.add_argument(
        "--early-messages",
        type=count,
        default=MAX_EARLY_MESSAGES,
        help="messages held, all run ids together, before their run's RunInfo (oldest dropped first)",
    )
    ap.add_argument("--early-mib", type=count, default=MAX_EARLY_BYTES // 2**20, help="the same buffer's limit in MiB")
    ap.epilog = f"env {TOKEN_ENV}: a token every route but health and readiness then requires (Bearer)"
    return ap


def count(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if not 0 <= n <= 2**31:
        raise argparse.ArgumentTypeError(f"a count is 0–{2**31}, got {n}")
    return n


def port_number(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 0 < port < 65536:
        raise argparse.ArgumentTypeError(f"a port is 1–65535, got {port}")
    return port


def source(variables: tuple[str, ...], value: str | None, option: str) -> str:
    """What to call a setting in an error: the variable it came from if one holds it, else the option."""
    return next((v for v in variables if value is not None and os.environ.get(v) == value), option)


def check_settings(ap: argparse.ArgumentParser, args: argparse.Namespace) -> str | None:
    """Every setting checked before anything starts, each error naming the option or variable it
    came from (exit 2); the API token (None: an open API)."""
    try:
        port_text = args.port or os.environ.get("ROWSIM_PORT") or "8000"
        try:
            args.port = port_number(port_text)
        except argparse.ArgumentTypeError as exc:
            raise ConfigError(f"{source(('ROWSIM_PORT',), port_text, '--port')}: {exc}") from None
        check_db(Path(args.db), source(("ROWSIM_DB",), args.db, "--db"))
        if args.connect:
            check_endpoint(source(("ROWSIM_ROUTER", "ROWSIM_ZENOH"), args.connect, "--connect"), args.connect)
            Credentials.from_env()  # both ROWSIM_BUS_USER and ROWSIM_BUS_PASSWORD, or neither
        return api_token(os.environ)
    except (ConfigError, BadDestination, AccessError) as exc:
        ap.exit(2, f"{ap.prog}: error: {exc}\n")


if __name__ == "__main__":
    ap = build_parser()
    args = ap.parse_args()
    token = check_settings(ap, args)
    setup_logging(args.log_level)
    limits = WatcherLimits(max_early_messages=args.early_messages, max_early_bytes=args.early_mib * 2**20)
    try:
        main(args.port, args.db, args.connect, args.host, args.log_level, token, limits)
    except ConnectionError as exc:  # the router refused the credentials, or is not there
        ap.exit(1, f"{ap.prog}: error: {exc}\n")
