import dataclasses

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


@pytest.fixture
def open_router(router_access):
    """A router whose users authenticate (``router_access``) but whose access control is off: any
    user may publish under any key. Only for tests of what the receivers check themselves."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = start_router(endpoint, access=dataclasses.replace(router_access, enforce=False))
    try:
        yield endpoint
    finally:
        stop_processes([proc], timeout_s=10)
