"""``rowsim up`` as a user runs it: the stack as local processes, its demo run served over REST
(the same run as in-process), and Ctrl-C (SIGINT) that leaves no process and no open port."""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from same_run import get_json, inprocess_views, rest_views

from rowsim.launcher import free_port
from shared.config import RunConfig

pytestmark = pytest.mark.integration


def children(pid: int) -> set[int]:
    """Every descendant of ``pid`` (Linux /proc)."""
    out: set[int] = set()
    todo = [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = {int(x) for x in (task / "children").read_text().split()}
            except OSError:
                continue
            todo.extend(kids - out)
            out |= kids
    return out


def gone(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return True
    return state == "Z"  # a zombie holds nothing; its parent (init, after us) reaps it


def port_open(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", port)) == 0


@pytest.mark.parametrize("strategy", ["rwa", "aim", "zsr"])  # aim: with its intersection manager
def test_rowsim_up_serves_its_demo_run_and_stops_cleanly_on_sigint(tmp_path, strategy):
    api_port, router_port = free_port(), free_port()
    cfg = RunConfig(strategy=strategy, rate_veh_per_lane_h=500, duration_s=60, seed=4, agents=3, max_drain_s=60)
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROWSIM_") or k == "ROWSIM_CACHE_DIR"}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "rowsim.cli",
            "up",
            "--strategy",
            cfg.strategy,
            "--rate",
            "500",
            "--duration",
            "60",
            "--seed",
            "4",
            "--agents",
            "3",
            "--max-drain",
            "60",
            "--run-id",
            "up1",
            "--port",
            str(api_port),
            "--router-port",
            str(router_port),
            "--db",
            str(tmp_path / "up.sqlite"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    pids: set[int] = set()
    try:
        first = proc.stdout.readline()
        assert f"http://127.0.0.1:{api_port}/api/v1/runs" in first, first
        base = f"http://127.0.0.1:{api_port}/api/v1"
        deadline = time.monotonic() + 120
        while True:
            pids |= children(proc.pid)
            try:
                if get_json(f"{base}/runs/up1")["status"] == "finished":
                    break
            except OSError:
                pass
            assert proc.poll() is None, proc.stdout.read()
            assert time.monotonic() < deadline, "the demo run did not finish"
            time.sleep(0.2)
        assert len(pids) >= 2 + 1 + 3 + (strategy == "aim")  # router, metrics API, clock, three agents, manager
        seen = rest_views(lambda path: get_json(base + path), "up1")
        assert seen["summary"]["safe"]["safe"] and seen["summary"]["generated"] > 20
        assert seen == inprocess_views(cfg, "up1")
        time.sleep(0.5)
        assert proc.poll() is None, "rowsim up must keep serving after its demo run"
        assert get_json(f"{base}/health")["status"] == "ok"
        pids |= children(proc.pid)

        proc.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        assert proc.wait(timeout=10) == 0
        while not all(gone(p) for p in pids) or port_open(api_port) or port_open(router_port):
            assert time.monotonic() - t0 < 5, f"left behind: {[p for p in pids if not gone(p)]}"
            time.sleep(0.1)
        assert "stopping" in proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for p in pids:
            if not gone(p):
                os.kill(p, signal.SIGKILL)
