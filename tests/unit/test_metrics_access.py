"""Who can reach the metrics API (issue 17): it listens on 127.0.0.1 unless told otherwise (compose
says 0.0.0.0 inside its container), and with ``ROWSIM_API_TOKEN`` every route but health,
readiness and the static page needs the token, as a Bearer header or the page's cookie."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest
import yaml  # type: ignore[import-untyped]  # (PyYAML comes with podman-compose, of the test extra)
from fastapi.testclient import TestClient

from rowsim import cli, launcher, stack
from services.metrics_api import __main__ as service
from services.metrics_api.access import COOKIE, TOKEN_ENV, api_token
from services.metrics_api.app import create_app
from services.metrics_api.store import Store
from shared.model.params import ConfigError

TOKEN = "s3cret-token-0123456789"
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def store():
    s = Store(":memory:")
    s.save("r1", "running", "watched", {"strategy": "rss"}, None, None, [], None)
    yield s
    s.close()


def test_without_a_token_the_api_is_open(store):
    with TestClient(create_app(store)) as c:
        assert c.get("/api/v1/runs").status_code == 200
        assert "securitySchemes" not in c.get("/openapi.json").json().get("components", {})


def test_with_a_token_every_route_but_health_ready_and_the_page_needs_it(store):
    with TestClient(create_app(store, token=TOKEN)) as c:
        guarded = [
            "/api/v1/runs",
            "/api/v1/runs/r1",
            "/api/v1/runs/r1/metrics",
            "/api/v1/runs/r1/vehicles",
            "/api/v1/runs/r1/messages",
            "/api/v1/runs/r1/stream?max_events=1",
            "/api/v1/runs/r1/view",
            "/api/v1/runs/r1/replay",
            "/api/v1/runs/r1/live",
            "/api/v1/compare?run=r1&run=r1",
            "/metrics",
        ]
        for path in guarded:
            res = c.get(path)
            assert res.status_code == 401, path
            assert res.headers["www-authenticate"] == "Bearer" and TOKEN_ENV in res.json()["detail"]
            for wrong in ({"Authorization": "Bearer nope"}, {"Authorization": f"Basic {TOKEN}"}):
                assert c.get(path, headers=wrong).status_code == 401, (path, wrong)
        for path in ("/api/v1/health", "/api/v1/ready", "/", "/web/app.js", "/openapi.json"):
            assert c.get(path).status_code == 200, path
        auth = {"Authorization": f"Bearer {TOKEN}"}
        assert c.get("/api/v1/runs", headers=auth).json()["total"] == 1
        assert c.get("/api/v1/runs/r1", headers=auth).json()["run_id"] == "r1"
        assert "rowsim_runs" in c.get("/metrics", headers=auth).text
        assert c.get("/api/v1/runs/r1", headers={"Authorization": f"Bearer {TOKEN}x"}).status_code == 401
        # the page's way: the cookie it sets from its #token= fragment
        c.cookies.set(COOKIE, TOKEN)
        assert c.get("/api/v1/runs/r1").status_code == 200
        c.cookies.set(COOKIE, "wrong-wrong-wrong-wrong")
        assert c.get("/api/v1/runs/r1").status_code == 401
        schemes = c.get("/openapi.json").json()["components"]["securitySchemes"]
        assert schemes == {
            "HTTPBearer": {"type": "http", "scheme": "bearer", "description": schemes["HTTPBearer"]["description"]}
        }


def test_the_token_setting():
    assert api_token({}) is None and api_token({TOKEN_ENV: ""}) is None  # compose's ${ROWSIM_API_TOKEN:-}
    assert api_token({TOKEN_ENV: TOKEN}) == TOKEN
    for bad in ("short", "has spaces in it, long enough", "semi;colon;0123456789", "ünïcode-0123456789"):
        with pytest.raises(ConfigError, match=TOKEN_ENV):
            api_token({TOKEN_ENV: bad})


def test_every_way_to_start_the_service_binds_to_this_machine_by_default():
    assert service.build_parser().parse_args([]).host == "127.0.0.1"
    assert inspect.signature(service.main).parameters["host"].default == "127.0.0.1"
    assert cli.build_parser().parse_args(["metrics-api"]).host == "127.0.0.1"
    assert inspect.signature(launcher.start_metrics_service).parameters["host"].default == "127.0.0.1"
    assert inspect.signature(stack.up).parameters["host"].default == "127.0.0.1"


def test_compose_says_0000_inside_the_container_and_publishes_on_loopback():
    compose = yaml.safe_load((ROOT / "compose.yaml").read_text())
    api = compose["services"]["metrics_api"]
    assert api["environment"][TOKEN_ENV] == "${ROWSIM_API_TOKEN:-}"  # passed on when given
    cmd = api["command"]
    assert cmd[cmd.index("--host") + 1] == "0.0.0.0"  # the container's own interfaces
    assert all(str(p).startswith("127.0.0.1:") for p in api["ports"])  # the host's loopback only
