"""The distributed run: a Zenoh router, the clock service, ``config.agents`` vehicle-agent
processes and, for a strategy with one (``StrategySpec.manager``: AIM), the intersection manager
(``python -m services.intersection_manager``), each a fresh interpreter talking over loopback TCP;
this process is the recorder.

The router is a process of its own because a router session that also runs Python callbacks
would hold up forwarding whenever the interpreter is busy (a callback needs the GIL).

An agent process that dies or freezes does not fail the run: the clock has its vehicles taken over
by the others (docs/architecture.md, "Failure handling"), and this process, their parent, kills a
process declared failed that is still there ``fence_after_s`` later (a frozen subscriber would
hold up the router). The run fails if the router, the clock or the intersection manager dies, if
no agent process is left,
or if no tick completes for ``stall_timeout_s``.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable
from pathlib import Path

from services.clock.core import DEFAULT_HOST_TIMEOUT_S
from shared.bus import access as bus_access
from shared.bus.access import Access, Credentials
from shared.bus.zenoh_bus import BusUnreachable, RouterLost, ZenohBus, zenoh_config
from shared.config import RunConfig
from shared.protocol.topics import MANAGER_HOST
from shared.results.recording import Recorder
from shared.results.result import RunResult
from shared.runtime.collector import fewer_collections
from shared.runtime.readiness import wait_for_ready
from shared.strategies import REGISTRY

from .inprocess import host_ids
from .progress import Progress


class RunFailed(RuntimeError):
    """A service process died or the run stopped making progress."""


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


#: Called after every tick the recorder completes, with the recorder and the agent processes by
#: host id (tests use it to kill or freeze one mid-run).
Watch = Callable[[Recorder, dict[str, subprocess.Popen]], None]


def service_commands(
    config: RunConfig,
    endpoint: str,
    run_id: str,
    log_level: str = "WARNING",
    host_timeout_s: float = DEFAULT_HOST_TIMEOUT_S,
) -> list[list[str]]:
    cfg = json.dumps(config.to_dict())
    common = ["--connect", endpoint, "--run-id", run_id, "--config-json", cfg, "--log-level", log_level]
    cmds = [
        [
            sys.executable,
            "-m",
            "services.clock",
            *common,
            "--hosts",
            str(config.agents),
            "--host-timeout-s",
            repr(host_timeout_s),
        ]
    ]
    for hid in host_ids(config.agents):
        cmds.append([sys.executable, "-m", "services.vehicle_agent", *common, "--host-id", hid])
    if REGISTRY[config.strategy].manager is not None:  # last: procs[1 : 1 + agents] are the agents
        cmds.append([sys.executable, "-m", "services.intersection_manager", *common])
    return cmds


def service_users(config: RunConfig) -> list[str]:
    """The bus user of each of :func:`service_commands`, in their order."""
    manager = [MANAGER_HOST] if REGISTRY[config.strategy].manager is not None else []
    return [bus_access.CLOCK, *host_ids(config.agents), *manager]


def run_access(config: RunConfig, run_id: str) -> Access:
    """Fresh credentials for one run: its clock, recorder, metrics service and publishing processes."""
    return bus_access.generate(run_id, service_users(config)[1:])


def shared_access(max_agents: int = 8) -> Access:
    """Fresh credentials for a router that several runs take turns on (tests, benchmarks): the
    rules name every run (``*``), agent processes ``agent-0`` … up to ``max_agents`` and the manager."""
    return bus_access.generate("*", [*host_ids(max_agents), MANAGER_HOST])


def run_distributed(
    config: RunConfig,
    keep_trace: bool = False,
    progress: bool = False,
    stall_timeout_s: float = 60.0,
    port: int | None = None,
    router_endpoint: str | None = None,
    run_id: str | None = None,
    host_timeout_s: float = DEFAULT_HOST_TIMEOUT_S,
    fence_after_s: float = 2.0,
    watch: Watch | None = None,
    clock_router: bool = False,
    access: Access | None = None,
) -> RunResult:
    """Play a run over Zenoh between separate processes; what this process, its recorder, saw.

    With ``router_endpoint`` the run joins a router that is already up (where a metrics service
    may be watching), with the ``access`` that router was started with (users of this run's
    processes); otherwise it starts its own on ``port`` (default: a free one), with fresh per-run
    credentials. Each child process gets only its own credentials, in its environment.
    ``host_timeout_s`` is the clock's time-out for an agent process that stops answering;
    ``fence_after_s`` how long a process declared failed may linger before it is killed.
    ``clock_router``: the clock process hosts the run's router (``services.clock --listen``)
    instead of a router process of its own: each tick's two trips take one link each, not two
    (docs/architecture.md, "Processes"); the same messages, users and access
    control, so the same results. Not with ``router_endpoint``.
    """
    config.validate()
    run_id = run_id or uuid.uuid4().hex[:12]
    endpoint = router_endpoint or f"tcp/127.0.0.1:{port or free_port()}"
    if router_endpoint is not None and access is None:
        raise ValueError("joining a router takes the access it was started with")
    if router_endpoint is not None and clock_router:
        raise ValueError("a run that joins a router cannot have its clock host one")
    access = access or run_access(config, run_id)
    rec = Recorder(config, run_id, keep_trace=keep_trace)
    env = service_env()
    router: list[subprocess.Popen] = []  # what hosts the router: stopped last, once its clients have left
    procs: list[subprocess.Popen] = []
    cmds = service_commands(config, endpoint, run_id, host_timeout_s=host_timeout_s)
    creds = [access.credentials(u) for u in service_users(config)]
    try:  # whatever stops the run (its end, a failure, a signal: Stopped), the finally stops its processes
        if clock_router:  # the clock first: it waits for the agent processes before tick 1
            clock_env = dict(env, **creds[0].env())
            what = "the clock (hosting the Zenoh router)"
            router.append(start_listening([*cmds[0], "--listen", endpoint], endpoint, what, clock_env, False, access))
            cmds, creds = cmds[1:], creds[1:]
        elif router_endpoint is None:
            router.append(start_router(endpoint, env, access=access))
        with _recorder_bus(endpoint, access.credentials(bus_access.RECORDER)) as bus:
            rec.subscribe(bus)
            procs = spawn(cmds, env, credentials=creds)
            clock, rest = (router[0], procs) if clock_router else (procs[0], procs[1:])
            agents = dict(zip(host_ids(config.agents), rest[: config.agents]))
            with fewer_collections():
                _record(
                    bus,
                    rec,
                    [clock, *rest[config.agents :]],
                    agents,
                    progress,
                    stall_timeout_s,
                    watch,
                    fence_after_s,
                )
    except RouterLost as exc:
        raise RunFailed(str(exc)) from None
    finally:
        stop_processes(procs)
        stop_processes(router)  # the router last, once its clients have left
    return rec.result()


def _recorder_bus(endpoint: str, credentials: Credentials) -> ZenohBus:
    """The recorder's session; a refused connection is a :class:`RunFailed`."""
    try:
        return ZenohBus(zenoh_config("client", connect=[endpoint], credentials=credentials))
    except BusUnreachable as exc:
        raise RunFailed(str(exc)) from None


def service_env() -> dict[str, str]:
    """This process's environment for a child, without any bus credentials (each child is given
    only its own, by :func:`spawn`)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROWSIM_BUS_")}
    return dict(env, PYTHONUNBUFFERED="1")


def spawn(
    cmds: list[list[str]],
    env: dict[str, str],
    own_group: bool = False,
    credentials: list[Credentials] | None = None,
) -> list[subprocess.Popen]:
    """Start each command; ``own_group``: each in a process group of its own, so that a terminal's
    Ctrl-C reaches only this process, which then stops them in order (:func:`stop_processes`);
    ``credentials``: each command's bus credentials, added to its environment."""
    envs = [env] * len(cmds) if credentials is None else [dict(env, **c.env()) for c in credentials]
    # subprocess execs a fresh interpreter at once: no Python-level fork of a session
    procs: list[subprocess.Popen] = []
    try:
        for cmd, e in zip(cmds, envs):
            procs.append(subprocess.Popen(cmd, env=e, process_group=0 if own_group else None))
    except BaseException:  # a signal (or a failed start) half-way: none of them is left behind
        stop_processes(procs)
        raise
    return procs


def start_router(
    endpoint: str, env: dict[str, str] | None = None, own_group: bool = False, *, access: Access
) -> subprocess.Popen:
    """A Zenoh router process listening on ``endpoint`` for the users of ``access``; returns once it
    says it listens. The access file it reads (0600, in a private directory) is gone by then."""
    cmd = [sys.executable, "-m", "services.router", "--listen", endpoint]
    return start_listening(cmd, endpoint, "the Zenoh router", env or service_env(), own_group, access)


def start_listening(
    cmd: list[str], endpoint: str, what: str, env: dict[str, str], own_group: bool, access: Access
) -> subprocess.Popen:
    """``cmd --access FILE`` started, returned once it says on stdout that it listens on
    ``endpoint`` (a handshake, not a sleep); the access file (0600, in a private directory) is
    gone by then. A router (``services.router``), or the clock hosting one (``--listen``)."""
    private = Path(tempfile.mkdtemp(prefix="rowsim-access-"))  # 0700
    try:
        path = access.write(private / "access.json")
        proc = subprocess.Popen(
            [*cmd, "--access", str(path)],
            env=env,
            stdout=subprocess.PIPE,
            text=True,
            process_group=0 if own_group else None,
        )
        assert proc.stdout is not None  # stdout=PIPE
        try:
            line = proc.stdout.readline()
        except BaseException:  # a signal while waiting: the process is not left behind
            stop_processes([proc])
            raise
    finally:
        shutil.rmtree(private, ignore_errors=True)
    if "listening" not in line:
        stop_processes([proc])
        raise RunFailed(f"{what} did not start on {endpoint} (exit code {proc.poll()})")
    return proc


def start_metrics_service(
    port: int,
    db: str,
    router_endpoint: str | None = None,
    ready_timeout_s: float = 30.0,
    host: str = "127.0.0.1",
    log_level: str | None = None,
    env: dict[str, str] | None = None,
    own_group: bool = False,
    credentials: Credentials | None = None,
) -> subprocess.Popen:
    """The metrics service as a process (``python -m services.metrics_api``), watching the bus of
    ``router_endpoint`` if given, as the user of ``credentials``; returned once ``/api/v1/ready``
    says so, else stopped and :class:`RunFailed` raised."""
    cmd = [sys.executable, "-m", "services.metrics_api", "--port", str(port), "--host", host, "--db", str(db)]
    if router_endpoint:
        cmd += ["--connect", router_endpoint]
    if log_level:
        cmd += ["--log-level", log_level]
    (proc,) = spawn([cmd], env or service_env(), own_group, None if credentials is None else [credentials])
    try:
        wait_for_ready(f"http://{host}:{port}/api/v1/ready", ready_timeout_s, alive=lambda: proc.poll() is None)
    except RuntimeError:
        raise RunFailed(f"the metrics service exited with code {proc.wait()}") from None
    except TimeoutError:
        stop_processes([proc])
        raise RunFailed(f"the metrics service did not become ready in {ready_timeout_s:.0f} s") from None
    except BaseException:  # a signal while waiting: the service is not left behind
        stop_processes([proc])
        raise
    return proc


def process_name(p: subprocess.Popen) -> str:
    """The module a service process runs (``services.clock``), from its ``python -m`` command line."""
    args = p.args
    return str(args[2]) if isinstance(args, (list, tuple)) and len(args) > 2 else str(args)


def seen(rec: Recorder) -> str:
    """The protocol violations the recorder saw, for a failed run's message ("" if none)."""
    v = rec.violations()
    return (
        f"; the recorder saw {v['total']} protocol violation(s) {v['by_kind']}, first: {v['first'][:2]}"
        if v["total"]
        else ""
    )


def _record(
    bus,
    rec: Recorder,
    vital: list[subprocess.Popen],
    agents: dict[str, subprocess.Popen],
    progress: bool,
    stall_timeout_s: float,
    watch: Watch | None,
    fence_after_s: float,
) -> None:
    """Feed the recorder until the run ends; fail loudly if a ``vital`` process (the clock, the
    intersection manager) dies or the run stalls."""
    bar = Progress(rec, enabled=progress)
    last_tick, last_change = -1, time.monotonic()
    reported: set[str] = set()
    declared: dict[str, float] = {}  # failed host -> when this process first saw it declared
    fenced: set[str] = set()

    def fence() -> None:
        now = time.monotonic()
        for hid in rec.failed_hosts:
            since = declared.setdefault(hid, now)
            p = agents.get(hid)
            if p is not None and hid not in fenced and now - since >= fence_after_s and p.poll() is None:
                fenced.add(hid)
                print(f"rowsim: killing agent process {hid}, declared failed {now - since:.1f} s ago", file=sys.stderr)
                p.kill()

    while not rec.done:
        d = bus.receive(timeout_s=0.5)
        if d is not None:
            rec.handle(d)
            bar.update()
            if rec.last_tick != last_tick:
                last_tick, last_change = rec.last_tick, time.monotonic()
                if watch is not None:
                    watch(rec, agents)
                if rec.takeovers:
                    fence()
            continue
        fence()
        for p in vital:
            if p.poll() not in (None, 0):
                raise RunFailed(f"service {process_name(p)} exited with code {p.returncode}{seen(rec)}")
        for hid, p in agents.items():  # the clock has the others take over its vehicles
            if p.poll() not in (None, 0) and hid not in reported:
                reported.add(hid)
                print(f"rowsim: agent process {hid} exited with code {p.returncode}", file=sys.stderr)
        if time.monotonic() - last_change > stall_timeout_s:
            raise RunFailed(f"no tick completed for {stall_timeout_s:.0f} s (last: tick {rec.last_tick}){seen(rec)}")
    bar.close()
    # V2X messages of the last tick may still be on their way (no order across publishers)
    deadline = time.monotonic() + 5.0
    while not rec.settled and time.monotonic() < deadline:
        d = bus.receive(timeout_s=0.2)
        if d is not None:
            rec.handle(d)
    failed = set(rec.failed_hosts)
    for hid in failed:  # declared failed: dead, or frozen and never to be waited for
        proc = agents.get(hid)
        if proc is not None and proc.poll() is None:
            proc.kill()
    for p in [*vital, *(p for hid, p in agents.items() if hid not in failed)]:
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            raise RunFailed(f"service {process_name(p)} did not exit after the end of the run") from None
        if p.returncode != 0:
            raise RunFailed(f"service {process_name(p)} exited with code {p.returncode}")


def stop_processes(procs: list[subprocess.Popen], timeout_s: float = 5.0) -> None:
    """SIGTERM every process still running, then wait for each (SIGKILL after ``timeout_s``)."""
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + timeout_s
    for p in procs:
        try:
            p.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
