"""``python -m services.router --listen tcp/127.0.0.1:7447``: a Zenoh router until SIGTERM, SIGINT or SIGHUP."""

from __future__ import annotations

import argparse
import signal
import threading

from shared.bus.zenoh_bus import zenoh_config


def main(listen: list[str], stop: threading.Event) -> None:
    import zenoh

    with zenoh.open(zenoh_config("router", listen=listen)):
        print(f"router listening on {', '.join(listen)}", flush=True)
        # never an untimed wait: the kernel may hand SIGTERM to one of Zenoh's threads, and then
        # Python runs the handler only once the main thread wakes (seen: a router that never did)
        while not stop.wait(0.2):
            pass


if __name__ == "__main__":
    ap = argparse.ArgumentParser(prog="python -m services.router", description=__doc__)
    ap.add_argument("--listen", action="append", required=True, help="endpoint, e.g. tcp/0.0.0.0:7447 (repeatable)")
    args = ap.parse_args()
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        signal.signal(sig, lambda *_: stop.set())
    main(args.listen, stop)
