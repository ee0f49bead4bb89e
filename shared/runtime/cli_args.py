"""What a service process resolves at start: its arguments, each falling back to a ``ROWSIM_*``
variable (``shared.runtime.settings``), and its logging."""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from typing import NoReturn

from shared.bus.access import AccessError, Credentials
from shared.config import RunConfig
from shared.model.params import ConfigError
from shared.runtime.settings import VARIABLES, check_endpoint, check_log_level, check_run_id, run_config_from_env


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
        Credentials.from_env()  # both ROWSIM_BUS_USER and ROWSIM_BUS_PASSWORD, or neither: known now
    except (ConfigError, AccessError) as exc:
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
    return config, connect, run_id


def config_from_json(text: str) -> RunConfig:
    try:
        return RunConfig.from_dict(json.loads(text))
    except (ValueError, TypeError) as exc:  # ConfigError is a ValueError
        raise ConfigError(f"bad --config-json: {exc}") from None


def log_level(args: argparse.Namespace, parser: argparse.ArgumentParser | None = None) -> str:
    """The level of ``--log-level``, else of ``ROWSIM_LOG_LEVEL``; a bad one exits with code 2
    naming where it came from."""
    name, value = ("--log-level", args.log_level) if args.log_level else ("ROWSIM_LOG_LEVEL", None)
    value = value or os.environ.get("ROWSIM_LOG_LEVEL", "").strip() or VARIABLES["ROWSIM_LOG_LEVEL"][0]
    try:
        return check_log_level(name, value)
    except ConfigError as exc:
        _exit_2(parser, str(exc))


def setup_logging(level: str) -> None:
    """Log to stderr at ``level``; a level that is not one exits with code 2 (a service's
    ``--log-level``, which defaults to ``ROWSIM_LOG_LEVEL``) rather than a traceback."""
    try:
        level = check_log_level("--log-level (default $ROWSIM_LOG_LEVEL)", level)
    except ConfigError as exc:
        _exit_2(None, str(exc))
    logging.basicConfig(level=level, stream=sys.stderr, format="%(asctime)s %(name)s %(levelname)s %(message)s")


def _exit_2(parser: argparse.ArgumentParser | None, message: str) -> NoReturn:
    if parser is not None:
        parser.exit(2, f"{parser.prog}: error: {message}\n")
    print(f"{os.path.basename(sys.argv[0])}: error: {message}", file=sys.stderr)
    sys.exit(2)
