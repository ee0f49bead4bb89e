"""``compose.yaml`` for real: the image built, the stack up under podman-compose with three
vehicle-agent replicas, its demo run over Zenoh between containers, and its REST metrics equal
to the same run played in-process. Skipped where podman is not set up (``.ci/podman-setup``
sets it up, and ``.ci/run`` runs it with ``ROWSIM_REQUIRE_PODMAN=1``, which turns the skip into
a failure)."""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from same_run import get_json, inprocess_views, rest_views

from rowsim.launcher import free_port
from shared.bus.access import write_compose_env
from shared.config import RunConfig

pytestmark = [pytest.mark.integration, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[2]
IMAGE = "localhost/rowsim:e2e"
STAND_IN = "docker.io/library/python:3.11-slim"


def tool(name: str) -> str | None:
    here = Path(sys.executable).parent / name  # installed with the test extra, beside this interpreter
    return str(here) if here.exists() else shutil.which(name)


def podman_missing() -> str | None:
    if shutil.which("podman") is None:
        return "podman is not installed (.ci/podman-setup installs and configures it)"
    if tool("podman-compose") is None:
        return "podman-compose is not installed (pip install -e '.[test]')"
    if subprocess.run(["podman", "image", "exists", STAND_IN], capture_output=True).returncode != 0:
        return f"no local {STAND_IN} image and no registry to pull from (.ci/podman-setup builds the stand-in)"
    return None


MISSING = podman_missing()
REQUIRED = os.environ.get("ROWSIM_REQUIRE_PODMAN") == "1"  # .ci/run: a CI machine without podman is a failure


def test_compose_file_passes_the_compose_spec_schema():
    res = subprocess.run(
        [tool("check-jsonschema"), "--builtin-schema", "vendor.compose-spec", str(ROOT / "compose.yaml")],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stdout + res.stderr


@pytest.mark.skipif(MISSING is not None and not REQUIRED, reason=str(MISSING))
@pytest.mark.parametrize("strategy", ["rwa", "aim", "zsr"])  # aim: the intersection manager's container takes part
def test_compose_stack_runs_a_demo_whose_rest_metrics_equal_an_inprocess_run(strategy, tmp_path):
    assert MISSING is None, MISSING
    project = f"rowsime2e{strategy}{os.getpid()}"
    port = free_port()
    cfg = RunConfig(strategy=strategy, rate_veh_per_lane_h=500, duration_s=60, seed=7, agents=3, max_drain_s=60)
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROWSIM_")}
    env.update(
        ROWSIM_IMAGE=IMAGE,
        ROWSIM_PORT=str(port),
        ROWSIM_RUN_ID="compose-e2e",
        ROWSIM_STRATEGY=cfg.strategy,
        ROWSIM_RATE="500",
        ROWSIM_DURATION="60",
        ROWSIM_SEED="7",
        ROWSIM_AGENTS="3",
        ROWSIM_MAX_DRAIN="60",
    )
    secrets = write_compose_env(tmp_path / ".secrets" / "bus.env")  # as the compose file's header says
    compose = [tool("podman-compose"), "--env-file", str(secrets), "-p", project, "-f", str(ROOT / "compose.yaml")]

    def run(*args, timeout=300):
        res = subprocess.run(args, env=env, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
        assert res.returncode == 0, (
            f"{' '.join(args[:4])}… failed ({res.returncode}):\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
        )
        return res.stdout

    def containers() -> list[dict]:
        out = run("podman", "ps", "-a", "--filter", f"label=io.podman.compose.project={project}", "--format", "json")
        return json.loads(out or "[]")

    run("podman", "build", "-q", "-t", IMAGE, str(ROOT), timeout=600)  # cached layers: seconds
    base = f"http://127.0.0.1:{port}/api/v1"
    try:
        run(*compose, "up", "-d", "--scale", "vehicle_agent=3")
        deadline = time.monotonic() + 600  # a guard against a hang, not a speed check: a loaded CI machine is slow
        status = None
        while status != "finished":
            assert time.monotonic() < deadline, f"the demo run did not finish (status {status})"
            time.sleep(0.5)
            try:
                status = get_json(f"{base}/runs/compose-e2e")["status"]
            except OSError:
                pass
        by_service: dict[str, list[dict]] = {}
        for c in containers():
            by_service.setdefault(c["Labels"]["com.docker.compose.service"], []).append(c)
        assert len(by_service["vehicle_agent"]) == 3
        # the run's services end when it ends; the manager at once when the strategy has none
        for c in [*by_service["clock"], *by_service["vehicle_agent"], *by_service["intersection_manager"]]:
            name = c["Names"][0]
            for _ in range(40):
                state = json.loads(run("podman", "inspect", name))[0]["State"]
                if state["Status"] == "exited":
                    break
                time.sleep(0.5)
            assert (state["Status"], state["ExitCode"]) == ("exited", 0), name

        seen = rest_views(lambda path: get_json(base + path), "compose-e2e")
        assert seen["summary"]["safe"]["safe"] and seen["summary"]["generated"] > 20
        assert seen["summary"]["v2x_messages"] > 50
        assert seen == inprocess_views(cfg, "compose-e2e")

        # SIGTERM: each service exits with 0 — one that ignored it would be killed after 10 s and
        # exit with 137 (SIGKILL), so the exit codes prove it without timing the stop
        run(*compose, "stop", "-t", "10")
        for c in [*by_service["router"], *by_service["metrics_api"]]:
            state = json.loads(run("podman", "inspect", c["Names"][0]))[0]["State"]
            assert state["ExitCode"] == 0, c["Names"][0]
    except BaseException:
        logs = subprocess.run([*compose, "logs"], env=env, cwd=ROOT, capture_output=True, text=True)
        print(logs.stdout[-6000:], logs.stderr[-2000:], sep="\n")
        raise
    finally:
        subprocess.run([*compose, "down", "-t", "5"], env=env, cwd=ROOT, capture_output=True, timeout=120)


@pytest.mark.skipif(tool("podman-compose") is None, reason="podman-compose is not installed")
def test_compose_refuses_to_start_without_bus_credentials():
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROWSIM_BUS_")}
    res = subprocess.run(
        [tool("podman-compose"), "-f", str(ROOT / "compose.yaml"), "config"], env=env, capture_output=True, text=True
    )
    assert res.returncode != 0
    assert "python -m shared.bus.access --write .secrets/bus.env" in res.stdout + res.stderr
