"""The authenticated bus over real Zenoh on 127.0.0.1 (issue 17): the router admits only the
users of its access file, and its access control drops what a user may not publish — a router
process and a clock hosting the router alike.

A dropped put is shown without a sleep where the order of one session's messages allows: a
session's messages reach the router, and the router's reach one subscriber, in the order sent;
so a forbidden put followed by an allowed one from the same session would have arrived first.
"""

from __future__ import annotations

import json
import sys
import threading

import pytest
from same_run import comparable

from rowsim.inprocess import run_inprocess
from rowsim.launcher import (
    RunFailed,
    free_port,
    run_distributed,
    service_env,
    start_listening,
    start_router,
    stop_processes,
)
from shared.bus import Liveliness, Sample
from shared.bus.access import Access, Credentials
from shared.bus.zenoh_bus import BusUnreachable, ZenohBus, zenoh_config
from shared.config import RunConfig
from shared.protocol.messages import Tick, encode
from shared.protocol.topics import MANAGER_HOST, Topics
from shared.results.outputs import build_summary

pytestmark = pytest.mark.integration

RUN = "sec"


def session(
    router: str, credentials: Credentials | None, timeout_ms: int = 30000, retry_ms: int | None = None
) -> ZenohBus:
    """A client session of ``credentials``; ``retry_ms``: try to connect that often while no router
    listens (Zenoh's default backs off from 1 s to 4 s between tries)."""
    cfg = zenoh_config("client", connect=[router], credentials=credentials)
    cfg.insert_json5("connect/timeout_ms", str(timeout_ms))
    if retry_ms is not None:
        retry = {"period_init_ms": retry_ms, "period_max_ms": retry_ms, "period_increase_factor": 1}
        cfg.insert_json5("connect/retry", json.dumps(retry))
    return ZenohBus(cfg)


def samples_until(bus: ZenohBus, last: str) -> list[str]:
    """The topics of every sample and token received up to (and with) ``last``."""
    seen: list[str] = []
    while True:
        d = bus.receive(timeout_s=20)
        assert d is not None, f"{last} never arrived; seen {seen}"
        if isinstance(d, Sample) or (isinstance(d, Liveliness) and d.alive):
            seen.append(d.topic)
        if d.topic == last:
            return seen


def routed(publisher: ZenohBus, watcher: ZenohBus, key: str) -> None:
    """Return once ``watcher``'s subscription is known along the way from ``publisher``: a
    declaration travels apart from the puts, so a put sent before it arrives is not delivered
    (and a test could not tell that from the router refusing it). ``publisher`` puts ``key`` until
    one arrives; the copies still on their way are drained."""
    while True:
        publisher.publish(key, b"ready")
        d = watcher.receive(timeout_s=0.2)
        if d is not None and d.topic == key:
            break
    while (d := watcher.receive(timeout_s=0.5)) is not None:
        assert d.topic == key, f"only {key} was published, got {d.topic}"


def test_no_credentials_cannot_connect(any_router):
    with pytest.raises(BusUnreachable, match="refused this session's credentials"):
        session(any_router, None, timeout_ms=2000)


def test_wrong_password_and_unknown_user_cannot_connect(any_router, router_access: Access):
    real = router_access.credentials("clock")
    with pytest.raises(BusUnreachable):
        session(any_router, Credentials("clock", real.password + "x"), timeout_ms=2000)
    with pytest.raises(BusUnreachable):
        session(any_router, Credentials("mallory", real.password), timeout_ms=2000)
    session(any_router, real).close()  # the control: the right password connects


def test_an_agent_cannot_publish_a_tick_or_another_agents_keys(any_router, router_access: Access):
    t = Topics(RUN)
    with (
        session(any_router, router_access.credentials("recorder")) as watcher,
        session(any_router, router_access.credentials("agent-0")) as agent,
        session(any_router, router_access.credentials("clock")) as clock,
    ):
        watcher.subscribe(t.root)
        watcher.watch_alive(t.alive)
        routed(agent, watcher, t.part("agent-0"))
        for forged in (t.tick, t.info, t.end, t.takeover, t.part("agent-1"), t.part(MANAGER_HOST)):
            agent.publish(forged, b"forged")
        # a part's messages alone, even under its own name: only ever inside a part
        for alone in (t.frame("agent-0"), f"{t.v2x}/agent-0/rwa/3", t.checkpoint("agent-0"), t.frame("agent-1")):
            agent.publish(alone, b"alone")
        agent.declare_alive(t.alive_of("agent-1"))
        agent.declare_alive(t.alive_of("agent-0"))
        agent.publish(t.part("agent-0"), b"own")
        seen = samples_until(watcher, t.part("agent-0"))
        if t.alive_of("agent-0") not in seen:  # a token travels apart from the puts: no order between them
            seen += samples_until(watcher, t.alive_of("agent-0"))
        assert sorted(seen) == sorted([t.alive_of("agent-0"), t.part("agent-0")])
        clock.publish(t.part("agent-0"), b"forged by the clock")
        clock.publish(t.tick, b"the clock's")
        assert samples_until(watcher, t.tick) == [t.tick]


def test_the_metrics_and_recorder_users_cannot_publish(any_router, router_access: Access):
    t = Topics(RUN)
    with (
        session(any_router, router_access.credentials("agent-0")) as watcher,
        session(any_router, router_access.credentials("metrics")) as metrics,
        session(any_router, router_access.credentials("recorder")) as recorder,
        session(any_router, router_access.credentials("clock")) as clock,
    ):
        watcher.subscribe(t.root)
        routed(clock, watcher, t.info)
        for user in (metrics, recorder):
            for forged in (t.info, t.end, t.tick, t.part("agent-0"), t.frame("agent-0")):
                user.publish(forged, b"forged")
        # another session's marker: no order across sessions, so wait a little past it as well
        clock.publish(t.end, b"marker")
        assert samples_until(watcher, t.end) == [t.end]
        assert watcher.receive(timeout_s=0.5) is None


def forged_ticks(router: str, credentials: Credentials, run_id: str, stop: threading.Event) -> int:
    """Publish ``Tick`` k+3 listing one host, for k = 1, 2, …, until ``stop``; how many were sent."""
    t = Topics(run_id)
    sent = 0
    # it tries to connect every 20 ms: with the clock hosting the router, the router listens only
    # once the run starts, and a short run can end between two of Zenoh's default tries (1 s, 2 s, 4 s
    # apart), the rogue never connected (seen in CI once runs got faster)
    with session(router, credentials, retry_ms=20) as rogue:
        while not stop.is_set():
            sent += 1
            rogue.publish(t.tick, encode(Tick(sent + 3, (sent + 3) * 0.1, ("agent-1",), (), (), 1, 0)))
            stop.wait(0.005)
    return sent


@pytest.mark.parametrize("layout", ["router process", "the clock hosts the router"])
def test_a_rogue_agent_publishing_ticks_changes_nothing(router_access: Access, layout):
    cfg = RunConfig(strategy="rwa", rate_veh_per_lane_h=600, duration_s=20, seed=5, max_drain_s=30, agents=2)
    ref = build_summary(run_inprocess(cfg), wall_s=0.0, transport="inprocess")
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    routers = [] if layout != "router process" else [start_router(endpoint, access=router_access)]
    stop = threading.Event()
    sent: list[int] = []
    rogue = threading.Thread(  # its session retries until the router listens
        target=lambda: sent.append(forged_ticks(endpoint, router_access.credentials("agent-0"), "rogue", stop))
    )
    rogue.start()
    try:
        if routers:
            rec = run_distributed(
                cfg, router_endpoint=endpoint, run_id="rogue", access=router_access, stall_timeout_s=60
            )
        else:
            rec = run_distributed(
                cfg, port=port, clock_router=True, run_id="rogue", access=router_access, stall_timeout_s=60
            )
    finally:
        stop_processes(routers)
        stop.set()
        rogue.join(timeout=10)
    assert sent and sent[0] > 10, "the rogue did not publish during the run"
    assert comparable(build_summary(rec, wall_s=0.0, transport="zenoh")) == comparable(ref)


def test_a_router_restart_mid_run_fails_the_run_at_once_saying_why(router_access: Access):
    """A run cannot resume on a restarted router (docs/architecture.md, "Security"): the recorder
    and every service see the router they opened with go, and the run fails naming the cause."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    routers = [start_router(endpoint, access=router_access)]
    cfg = RunConfig(strategy="rss", rate_veh_per_lane_h=400, duration_s=20, seed=5, max_drain_s=30, agents=2)
    restarted: list[int] = []

    def watch(rec, agents):
        if rec.last_tick >= 50 and not restarted:
            restarted.append(rec.last_tick)
            routers[0].kill()
            routers[0].wait()
            routers.append(start_router(endpoint, access=router_access))  # the same port, a new router

    try:
        with pytest.raises(RunFailed, match="lost the Zenoh router mid-run"):
            run_distributed(cfg, router_endpoint=endpoint, run_id="restart", access=router_access, watch=watch)
    finally:
        stop_processes(routers)
    assert restarted


def test_a_clock_that_cannot_listen_fails_the_run_saying_so(router, router_access: Access, capfd):
    """The clock hosting the router on an endpoint that is taken (here by a router process): the
    run fails before it starts, the launcher naming the clock and the endpoint, the clock the cause."""
    cmd = [sys.executable, "-m", "services.clock", "--run-id", "taken", "--hosts", "1", "--listen", router]
    with pytest.raises(RunFailed, match=r"the clock did not start on tcp/127\.0\.0\.1:\d+ \(exit code 1\)"):
        start_listening(cmd, router, "the clock", service_env(), False, router_access)
    err = capfd.readouterr().err
    assert "could not listen as the run's Zenoh router" in err and "Address already in use" in err, err
