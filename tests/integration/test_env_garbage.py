"""``ROWSIM_*`` garbage is exit 2 naming the variable, never a traceback (issue 17; README: "a bad
argument ... exit 2"), for every entry point that reads the variables: each service's ``python -m``,
``rowsim up``, ``rowsim metrics-api`` and ``rowsim run`` (which reads ``ROWSIM_DB``). One process
per (entry point, variable): each exits before it connects or computes anything."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from shared.runtime.settings import VARIABLES

pytestmark = pytest.mark.integration

#: a value of each variable that no entry point may accept ("{notes}": a file that is not SQLite)
GARBAGE = {
    "ROWSIM_ROUTER": "nowhere",
    "ROWSIM_ZENOH": "nowhere",
    "ROWSIM_RUN_ID": "a/b",
    "ROWSIM_AGENTS": "0",
    "ROWSIM_STRATEGY": "teleport",
    "ROWSIM_RATE": "1e999",
    "ROWSIM_DURATION": "-5",
    "ROWSIM_SEED": "1.5",
    "ROWSIM_MAX_DRAIN": "1e300",
    "ROWSIM_DB": "{notes}",
    "ROWSIM_PORT": "eighty",
    "ROWSIM_LOG_LEVEL": "LOUD",
    "ROWSIM_WAIT_FOR": "not a url",
    "ROWSIM_API_TOKEN": "short",
    # credentials half given: a user without its password, or the reverse
    "ROWSIM_BUS_USER": "clock",
    "ROWSIM_BUS_PASSWORD": "secret-without-a-user",
}
#: compose's router reads every user's password (ROWSIM_BUS_PW_<USER>): one alone is refused,
#: naming the others (test_the_router_refuses_compose_passwords_half_given)
ROUTER_PASSWORDS = {"ROWSIM_BUS_PW_CLOCK", "ROWSIM_BUS_PW_INTERSECTION_MANAGER", "ROWSIM_BUS_PW_METRICS"}
#: variables no value of which is garbage: any path is a cache directory, and one that cannot be
#: used only means no cache (shared.model.table_cache; tests/unit/test_table_cache.py)
NO_GARBAGE = {"ROWSIM_CACHE_DIR"}
RUN = ["ROWSIM_ROUTER", "ROWSIM_RUN_ID", "ROWSIM_LOG_LEVEL", "ROWSIM_STRATEGY", "ROWSIM_RATE", "ROWSIM_DURATION"]
RUN += ["ROWSIM_SEED", "ROWSIM_AGENTS", "ROWSIM_MAX_DRAIN"]
#: entry point → the variables it reads (grep ROWSIM_ in rowsim/, shared/, services/)
CREDENTIALS = ["ROWSIM_BUS_USER", "ROWSIM_BUS_PASSWORD"]
READS = {
    "services.clock": [*RUN, "ROWSIM_WAIT_FOR", *CREDENTIALS],
    "services.vehicle_agent": [*RUN, *CREDENTIALS],
    "services.intersection_manager": [*RUN, *CREDENTIALS],
    "services.metrics_api": ["ROWSIM_PORT", "ROWSIM_ROUTER", "ROWSIM_ZENOH", "ROWSIM_LOG_LEVEL", "ROWSIM_DB"]
    + ["ROWSIM_API_TOKEN"],
    "rowsim up": list(VARIABLES),
    "rowsim metrics-api": ["ROWSIM_DB", "ROWSIM_ROUTER", "ROWSIM_ZENOH", "ROWSIM_API_TOKEN"],
    "rowsim run": ["ROWSIM_DB"],
}
#: the credentials are read only by a metrics service that watches a bus: garbage with --connect
WITH_CONNECT = {("services.metrics_api", v) for v in CREDENTIALS}


def command(entry: str) -> list[str]:
    if entry.startswith("services."):
        return [sys.executable, "-m", *entry.split()]
    return [sys.executable, "-m", "rowsim.cli", *entry.split()[1:], *(["--quiet"] if entry == "rowsim run" else [])]


CASES = [
    *(pytest.param(entry, var, id=f"{entry}-{var}") for entry, names in READS.items() for var in names),
    *(pytest.param("services.metrics_api --connect tcp/127.0.0.1:9", v, id=f"metrics_api-{v}") for v in CREDENTIALS),
]


def test_every_variable_read_anywhere_is_covered():
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    read = {
        m
        for pkg in ("rowsim", "shared", "services")
        for p in (root / pkg).rglob("*.py")
        for m in re.findall(r"\bROWSIM_[A-Z_]+\b", p.read_text())
    }
    read = {v for v in read if not v.endswith("_")}  # prefixes (ROWSIM_BUS_PW_ + a user's name)
    missing = read - set(GARBAGE) - ROUTER_PASSWORDS - NO_GARBAGE
    assert not missing, f"a variable without a garbage value here: {sorted(missing)}"


def test_the_router_refuses_compose_passwords_half_given(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROWSIM_")}
    env["ROWSIM_BUS_PW_CLOCK"] = "a-password-for-the-clock"
    cmd = [sys.executable, "-m", "services.router", "--listen", "tcp/127.0.0.1:9"]
    res = subprocess.run(cmd, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    assert all(v in res.stderr for v in ROUTER_PASSWORDS - {"ROWSIM_BUS_PW_CLOCK"}), res.stderr


@pytest.mark.parametrize("entry, var", CASES)
def test_garbage_in_a_variable_is_exit_2_naming_it(tmp_path, entry, var):
    (tmp_path / "notes.sqlite").write_text("a text file, not a database")
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROWSIM_")}
    env[var] = GARBAGE[var].format(notes=tmp_path / "notes.sqlite")
    res = subprocess.run(command(entry), env=env, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert "Traceback" not in res.stderr, res.stderr
    assert res.returncode == 2, res.stderr
    assert var in res.stderr, res.stderr
    assert not (tmp_path / "runs").exists()  # nothing written: it stopped before the run


#: more garbage per variable, for the settings the stack reads in one place (checked in-process)
MORE = {
    "ROWSIM_ROUTER": ["tcp/", "tcp/host", "tcp/host:port", "http://router:7447", "tcp/a b:7447"],
    "ROWSIM_RUN_ID": ["a b", "x" * 65, "run*", "é"],
    "ROWSIM_AGENTS": ["x", "1.5", "-1", "65", "1e3"],
    "ROWSIM_STRATEGY": ["RSS", "sumo_priority", "rss,rwa"],
    "ROWSIM_RATE": ["fast", "nan", "inf", "-1", "3601"],
    "ROWSIM_DURATION": ["0", "-1", "nan", "86401", "1e308"],
    "ROWSIM_SEED": ["x", "-1", "1e3", str(2**63)],
    "ROWSIM_MAX_DRAIN": ["-1", "inf", "86401"],
    "ROWSIM_PORT": ["0", "65536", "-1", "80.5", "eighty"],
    "ROWSIM_LOG_LEVEL": ["LOUD", "5", "warn ing"],
}


@pytest.mark.parametrize("var, value", [(v, x) for v, xs in MORE.items() for x in xs])
def test_settings_refuse_garbage_naming_the_variable(var, value):
    from shared.model.params import ConfigError
    from shared.runtime.settings import settings_from_env

    with pytest.raises(ConfigError, match=var):
        settings_from_env({var: value})
