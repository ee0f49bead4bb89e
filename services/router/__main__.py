"""``python -m services.router --listen tcp/127.0.0.1:7447 --access FILE``: a Zenoh router until
SIGTERM, SIGINT or SIGHUP, admitting only the users of its access (:mod:`shared.bus.access`) and enforcing
their access control.

``--access FILE``: an access file (0600) written by ``rowsim run`` or ``rowsim up``. Without it the
router reads compose's ``ROWSIM_BUS_PW_*`` variables (``python -m shared.bus.access --write``) and
``ROWSIM_RUN_ID``; with neither it refuses to start (exit 2): an open bus is never a default.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading

from shared.bus.access import Access, AccessError, from_compose_env
from shared.bus.zenoh_bus import router_config


def main(listen: list[str], access: Access, stop: threading.Event) -> None:
    import zenoh

    with router_config(listen, access) as config:
        router = zenoh.open(config)
    # Zenoh has read the dictionary by now (measured: sessions still authenticate once it is gone),
    # so no password is left on disk, whatever ends this process
    with router:
        print(f"router listening on {', '.join(listen)}", flush=True)
        # never an untimed wait: the kernel may hand SIGTERM to one of Zenoh's threads, and then
        # Python runs the handler only once the main thread wakes (seen: a router that never did)
        while not stop.wait(0.2):
            pass


def load_access(path: str | None) -> Access:
    """The access of ``--access``, else compose's from the environment."""
    if path:
        return Access.read(path)
    return from_compose_env(os.environ.get("ROWSIM_RUN_ID") or "demo")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(prog="python -m services.router", description=__doc__)
    ap.add_argument("--listen", action="append", required=True, help="endpoint, e.g. tcp/0.0.0.0:7447 (repeatable)")
    ap.add_argument(
        "--access", default=None, metavar="FILE", help="access file of the run (0600); default: compose's variables"
    )
    args = ap.parse_args()
    try:
        access = load_access(args.access)
    except AccessError as exc:
        print(f"{ap.prog}: error: {exc}", file=sys.stderr)
        sys.exit(2)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        signal.signal(sig, lambda *_: stop.set())
    main(args.listen, access, stop)
