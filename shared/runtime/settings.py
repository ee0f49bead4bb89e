"""The stack's settings from the environment: one place that names every ``ROWSIM_*`` variable,
its default and its check, for the containers of ``compose.yaml`` and for ``rowsim up``.

Read once, in a service's ``__main__`` (never at import). A bad value raises
:class:`~shared.model.params.ConfigError` naming the variable; the services turn it into exit code 2,
and compose's default ``restart: "no"`` keeps a misconfigured container from looping.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import urllib.parse
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from shared.config import RunConfig
from shared.model.bounds import check_value
from shared.model.params import ConfigError
from shared.strategies import REGISTRY

RUN_ID_PATTERN = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")  # a key-expression chunk, and the REST path's pattern
ENDPOINT_PATTERN = re.compile(r"^(tcp|udp|tls|quic)/[^\s/:]+:\d{1,5}$")

#: name → (default, meaning); the README's table is this one
VARIABLES: dict[str, tuple[str, str]] = {
    "ROWSIM_ROUTER": ("tcp/127.0.0.1:7447", "Zenoh endpoint of the router every service connects to"),
    "ROWSIM_RUN_ID": ("demo", "the demo run's id (letters, digits, _ . -)"),
    "ROWSIM_AGENTS": ("2", "vehicle-agent processes the clock waits for before tick 1; equal to --scale"),
    "ROWSIM_STRATEGY": ("rss", "a strategy of shared.strategies.REGISTRY: rss, rwa, mcts, aim or overpass"),
    "ROWSIM_RATE": ("400", "arrival rate λ per inbound lane, veh/(lane·h)"),
    "ROWSIM_DURATION": ("120", "demand window, s"),
    "ROWSIM_SEED": ("1", "run seed"),
    "ROWSIM_MAX_DRAIN": ("300", "longest run-on after the window, s"),
    "ROWSIM_DB": ("runs/rowsim.sqlite", "the metrics service's SQLite file"),
    "ROWSIM_PORT": ("8000", "the metrics API's port"),
    "ROWSIM_LOG_LEVEL": ("WARNING", "DEBUG, INFO, WARNING or ERROR"),
}


def _get(env: Mapping[str, str], name: str) -> str:
    value = env.get(name, "").strip()
    return value if value else VARIABLES[name][0]


def _parse(env: Mapping[str, str], name: str, kind: Callable[[str], object], what: str, field: str = ""):
    """The value of variable ``name``; with ``field``, checked against that ``RunConfig`` field's
    range (``shared.model.bounds``), the error naming the variable."""
    raw = _get(env, name)
    try:
        value = kind(raw)
    except ValueError:
        raise ConfigError(f"{name}={raw!r}: not {what}") from None
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{name}={raw!r}: not {what}")
    if field:
        try:
            check_value(field, next(f for f in dataclasses.fields(RunConfig) if f.name == field), value)
        except ConfigError as exc:
            raise ConfigError(f"{name}={raw!r}: {exc}") from None
    return value


LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR")


def check_log_level(name: str, value: str) -> str:
    """``value`` as a logging level name (upper case); :class:`ConfigError` naming ``name``."""
    level = value.strip().upper()
    if level not in LOG_LEVELS:
        raise ConfigError(f"{name}={value!r}: one of {', '.join(LOG_LEVELS)}")
    return level


def check_url(name: str, value: str) -> str:
    """``value`` if it is an http(s) URL with a host; :class:`ConfigError` naming ``name``."""
    parts = urllib.parse.urlsplit(value)
    if parts.scheme not in ("http", "https") or not parts.hostname:
        raise ConfigError(f"{name}={value!r}: not an http(s) URL like http://metrics_api:8000/api/v1/ready")
    return value


@dataclass(frozen=True)
class Settings:
    router: str
    run_id: str
    port: int
    db: str
    log_level: str
    run: RunConfig


def check_endpoint(name: str, value: str) -> str:
    if not ENDPOINT_PATTERN.match(value):
        raise ConfigError(f"{name}={value!r}: not a Zenoh endpoint like tcp/router:7447")
    return value


def check_run_id(name: str, value: str) -> str:
    if not RUN_ID_PATTERN.match(value):
        raise ConfigError(f"{name}={value!r}: a run id is 1–64 letters, digits, '_', '.' or '-'")
    return value


def run_config_from_env(env: Mapping[str, str] | None = None) -> RunConfig:
    env = os.environ if env is None else env
    strategy = _get(env, "ROWSIM_STRATEGY")
    if strategy not in REGISTRY:
        raise ConfigError(f"ROWSIM_STRATEGY={strategy!r}: unknown strategy; choose one of {', '.join(REGISTRY)}")
    cfg = RunConfig(
        strategy=strategy,
        rate_veh_per_lane_h=_parse(env, "ROWSIM_RATE", float, "a number", "rate_veh_per_lane_h"),
        duration_s=_parse(env, "ROWSIM_DURATION", float, "a number of seconds", "duration_s"),
        seed=_parse(env, "ROWSIM_SEED", int, "an integer", "seed"),
        agents=_parse(env, "ROWSIM_AGENTS", int, "an integer", "agents"),
        max_drain_s=_parse(env, "ROWSIM_MAX_DRAIN", float, "a number of seconds", "max_drain_s"),
    )
    try:
        return check_stack_strategy("ROWSIM_STRATEGY", cfg.validate())
    except ConfigError as exc:
        raise ConfigError(f"ROWSIM_* settings: {exc}") from None


def check_stack_strategy(name: str, cfg: RunConfig) -> RunConfig:
    """``cfg``, if the stack (clock and vehicle agents) can play its strategy: SUMO's baselines
    run with ``rowsim run`` and ``rowsim sweep`` only."""
    if REGISTRY[cfg.strategy].engine != "agents":
        agents = ", ".join(REGISTRY.played_by("agents"))
        raise ConfigError(
            f"{name}={cfg.strategy!r}: SUMO plays it, not the stack; run it with rowsim run or rowsim sweep "
            f"(the stack plays {agents})"
        )
    return cfg


def settings_from_env(env: Mapping[str, str] | None = None) -> Settings:
    """Every setting, checked; raises :class:`ConfigError` naming the first bad variable."""
    env = os.environ if env is None else env
    port = _parse(env, "ROWSIM_PORT", int, "a port number")
    if not 0 < port < 65536:
        raise ConfigError(f"ROWSIM_PORT={port}: a port is 1–65535")
    level = check_log_level("ROWSIM_LOG_LEVEL", _get(env, "ROWSIM_LOG_LEVEL"))
    return Settings(
        router=check_endpoint("ROWSIM_ROUTER", _get(env, "ROWSIM_ROUTER")),
        run_id=check_run_id("ROWSIM_RUN_ID", _get(env, "ROWSIM_RUN_ID")),
        port=port,
        db=_get(env, "ROWSIM_DB"),
        log_level=level,
        run=run_config_from_env(env),
    )
