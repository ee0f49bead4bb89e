"""A run's result files: ``summary.json``, ``vehicles.csv`` and ``trace.csv``, from its
:class:`~shared.results.result.RunResult` (``rec`` below: the record of the run)."""

from __future__ import annotations

import contextlib
import csv
import json
from collections import defaultdict
from collections.abc import Iterable
from pathlib import Path as FsPath

import numpy as np

from shared.model.geometry import World
from shared.results.files import FileSet, make_dir, open_in
from shared.results.metrics import VehicleRow, per_vehicle, summarize_vehicles
from shared.results.result import RunResult
from shared.strategies import REGISTRY

VEHICLE_COLUMNS = [
    "vehicle_id",
    "lane_in",
    "movement",
    "arrival_s",
    "insert_s",
    "exit_s",
    "path_length_m",
    "free_flow_s",
    "delay_s",
]
TRACE_COLUMNS = ["t_s", "vehicle_id", "x_m", "y_m", "heading_rad", "speed_mps", "accel_mps2"]


def _fmt(x: float | None, digits: int = 6) -> str:
    return "" if x is None else f"{x:.{digits}f}"


def build_summary(rec: RunResult, wall_s: float | None = None, transport: str = "") -> dict:
    """The figures of a finished run (SPEC §7), keyed as documented in the README."""
    cfg = rec.config
    if rec.end is None:
        raise RuntimeError("the run has not ended")
    end_s = rec.end.last_tick * cfg.model.dt_s
    rows = sorted(rec.vehicles.values(), key=lambda r: r.vehicle_id)
    traffic = summarize_vehicles(rows, cfg.duration_s, end_s, rec.end.drained)
    v2x_msgs = rec.v2x_observed
    v2x_bytes = sum(c.bytes for c in rec.v2x.values())
    n = traffic["generated"]
    return {
        "strategy": cfg.strategy,
        "rate_veh_per_lane_h": cfg.rate_veh_per_lane_h,
        "seed": cfg.seed,
        "duration_s": cfg.duration_s,
        **traffic,
        "end_s": round(end_s, 6),
        "safe": rec.safety,
        # what that verdict was computed from; a run with protocol violations is not to be trusted
        "safety_basis": rec.safety_basis,
        "protocol_violations": rec.protocol_violations,
        # a reference run (the overpass floor) is never unsafe for what its bridges let through
        "reference": REGISTRY[cfg.strategy].reference,
        # each strategy's counted junction-entry notes (every summary has every strategy's keys)
        **{key: rec.notes.get(note, 0) for key, note in REGISTRY.counts().items()},
        "v2x": {k: c.to_dict() for k, c in sorted(rec.v2x.items())},
        "v2x_messages": v2x_msgs,
        "v2x_bytes": v2x_bytes,
        "v2x_messages_per_vehicle": per_vehicle(v2x_msgs, n),
        "v2x_bytes_per_vehicle": per_vehicle(v2x_bytes, n),
        # the channel: (message, receiver) pairs delivered, lost, late; retransmissions; the load
        # (shared/results/channel_stats.py); v2x_bytes include v2x_security_bytes per message
        "v2x_channel": rec.channel.to_dict(cfg),
        "v2x_retransmissions": rec.channel.retransmissions,
        "v2x_retransmissions_per_vehicle": per_vehicle(rec.channel.retransmissions, n),
        "sensing": {"state": rec.sensing.to_dict(with_receivers=False)},
        # wire-level frames and ticks: these depend on the number of agent processes
        "transport_messages": {k: c.to_dict(with_receivers=False) for k, c in sorted(rec.transport.items())},
        "malformed_messages": rec.malformed,
        # V2X messages a receiving vehicle dropped (once per receiver): bodies that do not decode,
        # kinds its strategy does not know, messages its strategy refused
        "v2x_dropped": {k: n for k, n in sorted(rec.v2x_dropped.items())},
        "v2x_dropped_total": sum(rec.v2x_dropped.values()),
        "checks": rec.checks,
        "agents": cfg.agents,
        "transport": transport,
        "wall_s": None if wall_s is None else round(wall_s, 3),
        "config": cfg.to_dict(),
    }


def write_vehicles(path: FsPath, rec: RunResult, files: FileSet | None = None) -> None:
    write_vehicle_rows(path, rec.vehicles.values(), files)


def write_vehicle_rows(path: FsPath, vehicles: Iterable[VehicleRow], files: FileSet | None = None) -> None:
    """``vehicles.csv``: one row per vehicle, by id (times s, lengths m); written atomically, or
    staged in ``files`` (``shared.results.files``)."""
    with open_in(files, path, newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(VEHICLE_COLUMNS)
        for r in sorted(vehicles, key=lambda r: r.vehicle_id):
            w.writerow(
                [
                    r.vehicle_id,
                    r.lane_in,
                    r.movement,
                    _fmt(r.arrival_s),
                    _fmt(r.insert_s),
                    _fmt(r.exit_s),
                    _fmt(r.path_length_m, 4),
                    _fmt(r.free_flow_s),
                    _fmt(r.delay_s),
                ]
            )


def write_trace(path: FsPath, rec: RunResult, files: FileSet | None = None) -> None:
    """Body-centre pose of every vehicle on the road at every tick (SPEC §1 coordinates); written
    atomically, or staged in ``files``."""
    rows = rec.trace or ()
    paths = World(rec.config.model).paths
    n = len(rows)
    x, y, h = np.empty(n), np.empty(n), np.empty(n)
    groups: dict[tuple[int, str], list[int]] = defaultdict(list)
    for i, r in enumerate(rows):
        groups[(r.lane_in, r.movement)].append(i)
    for key, idx in groups.items():
        gx, gy, gh = paths[key].body_pose([rows[i].s_m for i in idx])
        x[idx], y[idx], h[idx] = gx, gy, gh
    with open_in(files, path, newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(TRACE_COLUMNS)
        for i, r in enumerate(rows):
            w.writerow(
                [
                    f"{r.t_s:.1f}",
                    r.vehicle_id,
                    f"{x[i]:.4f}",
                    f"{y[i]:.4f}",
                    f"{h[i]:.6f}",
                    f"{r.speed_mps:.4f}",
                    f"{r.accel_mps2:.4f}",
                ]
            )


def write_outputs(out_dir: FsPath, rec: RunResult, summary: dict, files: FileSet | None = None) -> None:
    """The run's folder: ``vehicles.csv``, ``trace.csv`` if the trace was kept, and
    ``summary.json`` last (the mark of a complete folder), all published together once all are
    complete (``shared.results.files``); staged in ``files`` if given, for its owner to publish.
    :class:`~shared.results.files.ResultsNotWritten` naming the file if one cannot be written."""
    out_dir = make_dir(FsPath(out_dir))
    with contextlib.ExitStack() as stack:
        if files is None:
            files = stack.enter_context(FileSet())
        write_vehicles(out_dir / "vehicles.csv", rec, files)
        if rec.trace is not None:
            write_trace(out_dir / "trace.csv", rec, files)
        with files.open(out_dir / "summary.json") as f:
            json.dump(summary, f, indent=2, sort_keys=False)
            f.write("\n")
