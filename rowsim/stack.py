"""``rowsim up``: the services of ``compose.yaml`` as local processes, wired the same way.

A Zenoh router, the metrics service watching it, then a demo run (the clock, the vehicle agents
and, for a strategy with one — AIM —, the intersection manager, started as ``rowsim run`` starts
them: ``launcher.service_commands``); the metrics service keeps serving after the run
until SIGINT (Ctrl-C), SIGTERM or SIGHUP, which stop every process and wait for it (exit 0). The services run in
process groups of their own, so that a terminal's Ctrl-C reaches only ``rowsim up``, which stops them
in order: the clients of the router first, the router last.
"""

from __future__ import annotations

import subprocess
import sys
import time
from typing import TextIO

from shared.config import RunConfig
from shared.runtime.loop import Stopped, stop_on_signals

from .launcher import (
    RunFailed,
    process_name,
    run_access,
    service_commands,
    service_env,
    service_users,
    spawn,
    start_metrics_service,
    start_router,
    stop_processes,
)


def up(
    config: RunConfig,
    run_id: str,
    router_port: int,
    api_port: int,
    db: str,
    host: str = "127.0.0.1",
    log_level: str = "WARNING",
    out: TextIO = sys.stdout,
) -> int:
    """Run the stack until a signal; returns the exit code (0 after a clean stop, 1 if a service failed)."""
    config.validate()
    stop_on_signals()
    env = service_env()
    access = run_access(config, run_id)  # fresh per-run credentials, each process given its own
    endpoint = f"tcp/127.0.0.1:{router_port}"
    base = f"http://{host}:{api_port}/api/v1"
    router: list[subprocess.Popen] = []
    procs: list[subprocess.Popen] = []  # the metrics service and the demo run's services

    def say(text: str) -> None:
        out.write(text + "\n")
        out.flush()

    try:
        router.append(start_router(endpoint, env, own_group=True, access=access))
        api = start_metrics_service(
            api_port,
            db,
            endpoint,
            host=host,
            log_level=log_level,
            env=env,
            own_group=True,
            credentials=access.credentials("metrics"),
        )
        procs.append(api)
        say(f"rowsim up: router {endpoint}, metrics API {base}/runs, web view http://{host}:{api_port}/ (store {db})")
        demo = spawn(
            service_commands(config, endpoint, run_id, log_level),
            env,
            own_group=True,
            credentials=[access.credentials(u) for u in service_users(config)],
        )
        procs.extend(demo)
        say(
            f"rowsim up: demo run {run_id} started ({config.strategy}, λ = {config.rate_veh_per_lane_h:g}, "
            f"{config.duration_s:g} s, {config.agents} agent processes): {base}/runs/{run_id}, "
            f"watch it at http://{host}:{api_port}/?run={run_id}"
        )
        while True:
            for p in (*router, api):
                if p.poll() is not None:
                    raise RunFailed(f"{process_name(p)} exited with code {p.returncode}")
            if demo and all(p.poll() is not None for p in demo):
                failed = [f"{process_name(p)} ({p.returncode})" for p in demo if p.returncode != 0]
                if failed:
                    say(f"rowsim up: the demo run failed: {', '.join(failed)}; the metrics API keeps serving")
                else:
                    say(f"rowsim up: demo run {run_id} finished: {base}/runs/{run_id}  (Ctrl-C stops)")
                demo = []
            time.sleep(0.2)
    except Stopped as why:
        say(f"rowsim up: {why}: stopping")
        return 0
    except RunFailed as exc:
        print(f"rowsim up: FAILED: {exc}", file=sys.stderr)
        return 1
    finally:
        stop_processes(procs)
        stop_processes(router)  # the router last, once its clients have left
