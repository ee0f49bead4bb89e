"""Refactoring changes no result: reference runs of every strategy give the outputs that rowsim
gave before the layering of issue 11 (commit 4df5019), or, for an entry with its own
``made_by``, at the change that was meant to move that strategy's results.

``tests/golden/reference_runs.json`` holds, per run, the SHA-256 of ``vehicles.csv`` and
``trace.csv`` and every figure of ``summary.json`` but the layout's (wall time, process count,
transport messages, whose sizes carry the configuration) and the configuration itself, as that
commit wrote them (in-process, one agent process). A change that moves a result at all — even
the floating-point order of one sum — fails here; if it is meant to, say why in the commit and
rewrite that strategy's entries with ``python tests/golden/regenerate.py STRATEGY "why, commit"``.
"""

import hashlib
import json
from pathlib import Path

import pytest

from rowsim.inprocess import run_inprocess
from shared.config import RunConfig
from shared.results.outputs import build_summary, write_outputs

GOLDEN = json.loads((Path(__file__).parents[1] / "golden" / "reference_runs.json").read_text())


@pytest.mark.parametrize("ref", GOLDEN["runs"], ids=lambda r: f"{r['strategy']}-{r['rate_veh_per_lane_h']}")
def test_reference_run_is_unchanged(tmp_path, ref):
    cfg = RunConfig(
        strategy=ref["strategy"],
        rate_veh_per_lane_h=ref["rate_veh_per_lane_h"],
        seed=ref["seed"],
        duration_s=ref["duration_s"],
        max_drain_s=ref["max_drain_s"],
        agents=1,
    )
    rec = run_inprocess(cfg, keep_trace=True)
    summary = build_summary(rec, wall_s=0.0, transport="inprocess")
    write_outputs(tmp_path, rec, summary)
    assert hashlib.sha256((tmp_path / "vehicles.csv").read_bytes()).hexdigest() == ref["vehicles_csv_sha256"]
    assert hashlib.sha256((tmp_path / "trace.csv").read_bytes()).hexdigest() == ref["trace_csv_sha256"]
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    for key, value in ref["summary"].items():  # every figure the reference has (new keys may be added)
        assert on_disk[key] == value, key
