import pytest

from rowsim.launcher import free_port, shared_access, start_router, stop_processes
from shared.bus.access import Access


@pytest.fixture
def router_access() -> Access:
    """The credentials of :func:`router`'s users (every run id; agent-0 … agent-7, the manager)."""
    return shared_access()


@pytest.fixture
def router(router_access):
    """A Zenoh router process on a free loopback port, admitting the users of ``router_access``;
    yields its endpoint."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = start_router(endpoint, access=router_access)
    try:
        yield endpoint
    finally:
        stop_processes([proc], timeout_s=10)
