"""A SUMO run's result files in rowsim's layout: ``summary.json``, ``vehicles.csv``, ``trace.csv``.

Columns are rowsim's (``shared.results.outputs``); the numbers are formatted as rowsim writes
them, so the files can be read by the same tools.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from shared.results.outputs import TRACE_COLUMNS, write_vehicle_rows

from .run import SumoRun


def write_trace_csv(path: Path, run: SumoRun) -> None:
    """Body-centre pose of every vehicle on the road at every tick (needs ``keep_trace=True``)."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(TRACE_COLUMNS)
        for r in run.trace:
            w.writerow(
                [
                    f"{r.t_s:.1f}",
                    r.vehicle_id,
                    f"{r.x_m:.4f}",
                    f"{r.y_m:.4f}",
                    f"{r.heading_rad:.6f}",
                    f"{r.speed_mps:.4f}",
                    f"{r.accel_mps2:.4f}",
                ]
            )


def write_outputs(out_dir: Path, run: SumoRun) -> None:
    """``summary.json`` (:meth:`SumoRun.summary`), ``vehicles.csv`` and, if kept, ``trace.csv``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with open(out_dir / "summary.json", "w") as f:
        json.dump(run.summary(), f, indent=2)
        f.write("\n")
    write_vehicle_rows(out_dir / "vehicles.csv", run.vehicles)
    if run.trace:
        write_trace_csv(out_dir / "trace.csv", run)
