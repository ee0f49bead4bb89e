"""A SUMO baseline as a rowsim run: from a :class:`~shared.config.RunConfig` whose strategy SUMO
plays (``engine="sumo"`` in the registry) to rowsim's :class:`~shared.results.result.RunResult`,
so that ``summary.json``, ``vehicles.csv``, the metrics store, sweeps and reports treat it like
any other run. What only SUMO has (its own warnings and collisions, the overlapping pairs by
conflict kind, how exactly its trace maps onto rowsim's paths) goes under ``summary["sumo"]``.

rowsim's safety checker runs over SUMO's trace like over any run; its verdict is a *finding about
SUMO's junction model* (docs/sumo.md: SUMO lets opposing left turners turn together), never
hidden: ``safe`` says what the checker found, and reports show the baseline's figures with it.
"""

from __future__ import annotations

from pathlib import Path

from shared.config import RunConfig
from shared.protocol.messages import End
from shared.results.files import FileSet, make_dir
from shared.results.outputs import build_summary, write_outputs
from shared.results.result import Count, RunResult
from shared.strategies import REGISTRY
from shared.strategies.sumo import MODELS

from .files import write_trace_csv
from .run import SumoRun, run_sumo

#: what a run SUMO played sends and reports: nothing crossed rowsim's bus
NO_CHECKS = {
    "ok": True,
    "v2x_observed": 0,
    "v2x_reported": 0,
    "delay_mismatches": 0,
    "first_delay_mismatches": [],
    "malformed_messages": 0,
}


def is_sumo(strategy: str) -> bool:
    """Whether SUMO, not rowsim's vehicle agents, plays ``strategy``."""
    return strategy in REGISTRY and REGISTRY[strategy].engine == "sumo"


def play(config: RunConfig, keep_trace: bool = False, run_id: str = "sumo") -> tuple[RunResult, SumoRun]:
    """Run SUMO on the demand of ``config`` (its seed, rate, duration, drain) with the strategy's
    junction model and parameters; the run as rowsim's result, and SUMO's own account of it."""
    if not is_sumo(config.strategy):
        raise ValueError(f"{config.strategy!r} is not played by SUMO")
    config.validate()
    params = config.params
    run = run_sumo(
        MODELS[config.strategy],
        config.seed,
        config.rate_veh_per_lane_h,
        config.duration_s,
        config.max_drain_s,
        junction_half_m=params.junction_half_m,
        keep_trace=keep_trace,
        tau_s=params.tau_s,
    )
    last_tick = int(round(run.end_s / config.model.dt_s))
    result = RunResult(
        run_id=run_id,
        config=config,
        vehicles={r.vehicle_id: r for r in sorted(run.vehicles, key=lambda r: r.vehicle_id)},
        v2x={},
        sensing=Count(),
        transport={},
        malformed=0,
        v2x_dropped={},
        notes={},
        safety=run.safety,
        checks=dict(NO_CHECKS),
        end=End(last_tick, run.drained, ()),
        last_tick=last_tick,
        on_road=0,
        failed_hosts=(),
        trace=None,
    )
    return result, run


def summary(result: RunResult, run: SumoRun, wall_s: float | None = None) -> dict:
    """rowsim's ``summary.json`` of the run, with SUMO's facts under ``"sumo"``."""
    s = build_summary(result, wall_s=wall_s, transport="sumo")
    s["sumo"] = {
        "junction_model": run.model,
        "junction_half_m": run.junction_half_m,
        "version": run.sumo_version,
        "warnings": run.sumo_warnings,
        "collisions": run.sumo_collisions,
        "overlap_pairs": run.overlap_pairs,
        "max_mapping_error_m": round(run.max_mapping_error_m, 6),
        "sumo_wall_s": round(run.sumo_wall_s, 3),
    }
    return s


def write(out_dir: Path, result: RunResult, run: SumoRun, summary_: dict, trace: bool = True) -> None:
    """``summary.json``, ``vehicles.csv`` and, if kept and wanted, ``trace.csv`` (SUMO's trace on rowsim's paths)."""
    out_dir = make_dir(Path(out_dir))
    with FileSet() as files:  # summary.json last, all published together (shared.results.files)
        if trace and run.trace:
            write_trace_csv(out_dir / "trace.csv", run, files)
        write_outputs(out_dir, result, summary_, files)
