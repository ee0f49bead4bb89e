"""``python -m services.metrics_api``: the metrics service — watches the bus, serves REST."""

from __future__ import annotations

import argparse
import os
import threading

from shared.service import setup_logging


def main(port: int, db: str, connect: str | None, host: str = "127.0.0.1", log_level: str = "WARNING") -> None:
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
            from shared.bus.zenoh_bus import ZenohBus, zenoh_config

            bus = ZenohBus(zenoh_config("client", connect=[connect]))
            watcher = Watcher(bus, store)
            watcher.start()
            thread = threading.Thread(target=watcher.serve, name="watcher", daemon=True)
            thread.start()
        app = create_app(store, watcher)
        uvicorn.run(app, host=host, port=port, log_level=log_level.lower())
    finally:
        if watcher is not None:
            watcher.stopped.set()
            thread.join(timeout=5)
        if bus is not None:
            bus.close()
        store.close()


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="rowsim metrics-api", description=__doc__)
    ap.add_argument("--port", type=int, default=8000)
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--db", default=os.environ.get("ROWSIM_DB", "runs/rowsim.sqlite"), help="SQLite file (env ROWSIM_DB)")
    ap.add_argument("--connect", default=os.environ.get("ROWSIM_ZENOH"), help="Zenoh router endpoint to watch; none: serve the store only")
    ap.add_argument("--log-level", default="WARNING")
    return ap


if __name__ == "__main__":
    args = build_parser().parse_args()
    setup_logging(args.log_level)
    main(args.port, args.db, args.connect, args.host, args.log_level)
