"""``python -m services.intersection_manager``: a run's intersection manager over Zenoh.

Every argument falls back to its ``ROWSIM_*`` variable (``shared/settings.py``), as the clock's
do. For a strategy without a manager (``StrategySpec.manager`` is None: rss, rwa, mcts, overpass)
it has nothing to do and exits 0 at once, so that a stack (``compose.yaml``) may always start it
whatever ``ROWSIM_STRATEGY`` says.
"""

from __future__ import annotations

import argparse
import logging
import sys

from shared.bus.access import Credentials
from shared.bus.zenoh_bus import ZenohBus, zenoh_config
from shared.config import RunConfig
from shared.runtime.cli_args import common_arguments, log_level, resolve_common, setup_logging
from shared.runtime.loop import Stopped, serve, stop_on_signals
from shared.runtime.readiness import wait_for_endpoint
from shared.strategies import REGISTRY

from .core import ManagerNode


def main(config: RunConfig, connect: str, run_id: str) -> None:
    with ZenohBus(zenoh_config("client", connect=[connect], credentials=Credentials.from_env())) as bus:
        serve(bus, ManagerNode(config, bus, run_id))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(prog="python -m services.intersection_manager", description=__doc__)
    common_arguments(ap)
    args = ap.parse_args()
    setup_logging(log_level(args, ap))
    config, connect, run_id = resolve_common(ap, args)
    log = logging.getLogger("rowsim.intersection_manager")
    if REGISTRY[config.strategy].manager is None:
        log.info("strategy %s has no intersection manager: nothing to do", config.strategy)
        sys.exit(0)
    stop_on_signals()
    try:
        wait_for_endpoint(connect)
        log.info("run %s: intersection manager (%s) on %s", run_id, config.strategy, connect)
        main(config, connect, run_id)
    except Stopped as why:
        log.warning("stopped by %s", why)
    except (TimeoutError, ConnectionError) as exc:  # ConnectionError: wrong credentials, router lost
        log.error("%s", exc)
        sys.exit(1)
