"""One run of any registered strategy, whoever plays it: rowsim's vehicle agents (in-process or
over Zenoh) or SUMO (a baseline on the same demand). ``rowsim run`` and ``rowsim sweep`` both go
through :func:`play`, so a run's files and stored figures are the same whichever command made it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from shared.config import RunConfig
from shared.results.outputs import build_summary, write_outputs
from shared.results.result import RunResult
from shared.strategies import REGISTRY


@dataclass(frozen=True)
class Played:
    """A finished run: its result, its ``summary.json``, and how to write its folder."""

    result: RunResult
    summary: dict
    #: writes the run's folder; ``trace.csv`` too if the second argument is true (and it was kept)
    write: Callable[[Path, bool], None]


#: where a Zenoh run's router lives: in the clock's process (the default), or in a process of its own
ROUTERS = ("clock", "process")


def play(
    config: RunConfig,
    transport: str = "inprocess",
    keep_trace: bool = False,
    progress: bool = False,
    run_id: str = "local",
    router: str = "clock",
) -> Played:
    """Play ``config``: ``transport`` is "inprocess" or "zenoh" for rowsim's agents (a SUMO baseline
    ignores it and reports "sumo"); over Zenoh, ``router`` is "clock" (the clock process hosts the
    run's router) or "process" (a router process of its own, as compose runs it): the same results.
    Raises what the run raises (``RunFailed``, ``SumoMissing``, …)."""
    if router not in ROUTERS:
        raise ValueError(f"router must be one of {', '.join(ROUTERS)}, got {router!r}")
    t0 = time.monotonic()
    if REGISTRY[config.strategy].engine == "sumo":
        from .sumo import baseline

        result, run = baseline.play(config, keep_trace=keep_trace, run_id=run_id)
        summary = baseline.summary(result, run, wall_s=time.monotonic() - t0)

        def write_sumo(out: Path, trace: bool = True) -> None:
            baseline.write(out, result, run, summary, trace)

        return Played(result, summary, write_sumo)
    if transport == "inprocess":
        from .inprocess import run_inprocess

        result = run_inprocess(config, keep_trace=keep_trace, progress=progress, run_id=run_id)
    else:
        from .launcher import run_distributed

        result = run_distributed(config, keep_trace=keep_trace, progress=progress, clock_router=router == "clock")
    summary = build_summary(result, wall_s=time.monotonic() - t0, transport=transport)

    def write(out: Path, trace: bool = True) -> None:
        write_outputs(out, result if trace else replace(result, trace=None), summary)

    return Played(result, summary, write)
