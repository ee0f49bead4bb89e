import subprocess
import sys

import pytest

from rowsim.launcher import free_port


@pytest.fixture
def router():
    """A Zenoh router process on a free loopback port; yields its endpoint."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = subprocess.Popen(
        [sys.executable, "-m", "services.router", "--listen", endpoint], stdout=subprocess.PIPE, text=True
    )
    try:
        assert "listening" in proc.stdout.readline()
        yield endpoint
    finally:
        proc.terminate()
        proc.wait(timeout=10)
