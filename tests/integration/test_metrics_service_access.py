"""The metrics service as a process (issue 17): started without ``--host`` it listens on 127.0.0.1
only (read from the kernel's table of listening sockets); with ``ROWSIM_API_TOKEN`` it needs the
token everywhere but health and readiness; a bad token setting is exit 2 naming the variable."""

from __future__ import annotations

import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from rowsim.launcher import free_port, service_env, stop_processes
from services.metrics_api.access import TOKEN_ENV
from shared.runtime.readiness import wait_for_ready

pytestmark = pytest.mark.integration

TOKEN = "integration-token-0123456789"


def listening(port: int) -> set[str]:
    """The local addresses (hex, as /proc/net/tcp* has them) of sockets listening on ``port``."""
    out = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        path = Path(table)
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            fields = line.split()
            addr, hex_port = fields[1].rsplit(":", 1)
            if int(hex_port, 16) == port and fields[3] == "0A":  # 0A: LISTEN
                out.add(addr)
    return out


def status(url: str, headers: dict[str, str] | None = None) -> int:
    try:
        with urllib.request.urlopen(urllib.request.Request(url, headers=headers or {}), timeout=5) as r:
            return r.status
    except urllib.error.HTTPError as exc:
        return exc.code


def test_default_bind_is_loopback_and_the_token_is_required(tmp_path):
    if not Path("/proc/net/tcp").exists():
        pytest.skip("no /proc/net/tcp to read the listening sockets from")
    port = free_port()
    env = service_env() | {TOKEN_ENV: TOKEN}
    cmd = [sys.executable, "-m", "services.metrics_api", "--port", str(port), "--db", str(tmp_path / "a.sqlite")]
    proc = subprocess.Popen(cmd, env=env)
    try:
        base = f"http://127.0.0.1:{port}"
        wait_for_ready(f"{base}/api/v1/ready", 60, alive=lambda: proc.poll() is None)  # readiness needs no token
        assert listening(port) == {"0100007F"}  # 127.0.0.1, and nothing else
        assert status(f"{base}/api/v1/runs") == 401
        assert status(f"{base}/api/v1/runs", {"Authorization": f"Bearer {TOKEN}"}) == 200
        assert status(f"{base}/metrics", {"Cookie": f"rowsim_token={TOKEN}"}) == 200
        assert status(f"{base}/api/v1/health") == 200 and status(f"{base}/") == 200
    finally:
        stop_processes([proc])


@pytest.mark.parametrize(
    "cmd",
    [["-m", "services.metrics_api"], ["-m", "rowsim.cli", "metrics-api"]],
    ids=["python -m services.metrics_api", "rowsim metrics-api"],
)
def test_a_bad_token_setting_is_exit_2_naming_it(tmp_path, cmd):
    env = service_env() | {TOKEN_ENV: "short"}
    res = subprocess.run(
        [sys.executable, *cmd, "--port", str(free_port()), "--db", str(tmp_path / "b.sqlite")],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 2, res.stderr
    assert TOKEN_ENV in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "b.sqlite").exists()  # refused before the store was opened
