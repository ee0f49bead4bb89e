"""The stack's ROWSIM_* settings: defaults, and a bad value is refused by name, exit code 2."""

import subprocess
import sys

import pytest

from shared.model.params import ConfigError
from shared.runtime.settings import VARIABLES, settings_from_env


def test_defaults_are_the_documented_ones():
    s = settings_from_env({})
    assert (s.router, s.run_id, s.port, s.db) == ("tcp/127.0.0.1:7447", "demo", 8000, "runs/rowsim.sqlite")
    assert (s.run.strategy, s.run.rate_veh_per_lane_h, s.run.duration_s, s.run.seed, s.run.agents) == (
        "rss",
        400,
        120,
        1,
        2,
    )
    assert s.run.max_drain_s == 300 and s.log_level == "WARNING"
    assert all(name.startswith("ROWSIM_") and meaning for name, (_, meaning) in VARIABLES.items())


def test_settings_are_read_from_the_environment():
    s = settings_from_env(
        {
            "ROWSIM_STRATEGY": "rwa",
            "ROWSIM_RATE": "650.5",
            "ROWSIM_AGENTS": "4",
            "ROWSIM_ROUTER": "tcp/router:7447",
            "ROWSIM_RUN_ID": "run-7.a",
            "ROWSIM_PORT": "9000",
        }
    )
    assert (s.run.strategy, s.run.rate_veh_per_lane_h, s.run.agents, s.router, s.run_id, s.port) == (
        "rwa",
        650.5,
        4,
        "tcp/router:7447",
        "run-7.a",
        9000,
    )


@pytest.mark.parametrize(
    "name, value, message",
    [
        ("ROWSIM_RATE", "fast", "ROWSIM_RATE='fast': not a number"),
        ("ROWSIM_RATE", "nan", "not a number"),
        ("ROWSIM_RATE", "-1", "rate_veh_per_lane_h must be a number in"),
        ("ROWSIM_DURATION", "0", "duration_s must be"),
        ("ROWSIM_SEED", "1.5", "ROWSIM_SEED='1.5': not an integer"),
        ("ROWSIM_AGENTS", "0", "agents must be an integer"),
        ("ROWSIM_STRATEGY", "teleport", "unknown strategy"),
        ("ROWSIM_ROUTER", "router:7447", "not a Zenoh endpoint"),
        ("ROWSIM_RUN_ID", "a/b", "a run id is"),
        ("ROWSIM_PORT", "70000", "a port is 1–65535"),
        ("ROWSIM_LOG_LEVEL", "loud", "ROWSIM_LOG_LEVEL"),
    ],
)
def test_a_bad_value_is_refused_by_name(name, value, message):
    with pytest.raises(ConfigError, match=message):
        settings_from_env({name: value})


@pytest.mark.parametrize(
    "module, name, value",
    [
        ("services.clock", "ROWSIM_RATE", "fast"),
        ("services.vehicle_agent", "ROWSIM_ROUTER", "nowhere"),
        ("services.metrics_api", "ROWSIM_PORT", "eighty"),
    ],
)
def test_a_service_with_a_bad_setting_exits_2_with_the_reason(module, name, value):
    res = subprocess.run(
        [sys.executable, "-m", module],
        env={name: value, "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert res.returncode == 2
    assert value in res.stderr and "Traceback" not in res.stderr
