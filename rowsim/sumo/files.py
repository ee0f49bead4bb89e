"""A SUMO run's result files in rowsim's layout: ``summary.json``, ``vehicles.csv``, ``trace.csv``.

Columns are rowsim's (``shared.results.outputs``); the numbers are formatted as rowsim writes
them, so the files can be read by the same tools.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from shared.results.files import FileSet, make_dir, open_in
from shared.results.outputs import TRACE_COLUMNS, write_vehicle_rows

from .run import SumoRun


def write_trace_csv(path: Path, run: SumoRun, files: FileSet | None = None) -> None:
    """Body-centre pose of every vehicle on the road at every tick (needs ``keep_trace=True``);
    written atomically, or staged in ``files`` (``shared.results.files``)."""
    with open_in(files, path, newline="") as f:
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
    """``vehicles.csv``, if kept ``trace.csv``, and ``summary.json`` (:meth:`SumoRun.summary`),
    published together once complete."""
    out_dir = make_dir(Path(out_dir))
    with FileSet() as files:
        write_vehicle_rows(out_dir / "vehicles.csv", run.vehicles, files)
        if run.trace:
            write_trace_csv(out_dir / "trace.csv", run, files)
        with files.open(out_dir / "summary.json") as f:
            json.dump(run.summary(), f, indent=2)
            f.write("\n")
