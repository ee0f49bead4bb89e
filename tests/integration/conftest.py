import dataclasses
import sys

import pytest

from rowsim.launcher import free_port, service_env, shared_access, start_listening, start_router, stop_processes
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


@pytest.fixture
def clock_router(router_access):
    """A clock hosting the router (``services.clock --listen``, as ``rowsim run --transport zenoh``
    starts it), admitting the users of ``router_access``, for a run of its own that no agent process
    joins (its keys are not the tests'); yields its endpoint."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    cmd = [sys.executable, "-m", "services.clock", "--run-id", "nobody-joins", "--hosts", "1", "--listen", endpoint]
    proc = start_listening(cmd, endpoint, "the clock", service_env(), False, router_access)
    try:
        yield endpoint
    finally:
        stop_processes([proc], timeout_s=10)


@pytest.fixture(params=["router", "clock_router"])
def any_router(request):
    """The endpoint of each kind of router in turn: a router process, and a clock hosting one."""
    return request.getfixturevalue(request.param)
