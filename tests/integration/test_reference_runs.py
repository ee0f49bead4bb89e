"""Refactoring changes no result: reference runs of every strategy give the outputs that rowsim
gave before the layering of issue 11 (commit 4df5019), or, for an entry with its own
``made_by``, at the change that was meant to move that strategy's results.

``tests/golden/reference_runs.json`` holds, per run, the SHA-256 of ``vehicles.csv`` and
``trace.csv`` and every figure of ``summary.json`` but the layout's (wall time, process count,
transport messages, whose sizes carry the configuration) and the configuration itself, as that
commit wrote them (in-process, one agent process). A change that moves a result at all — even
the floating-point order of one sum — fails here; if it is meant to, say why in the commit and
rewrite that strategy's entries with ``python tests/integration/test_reference_runs.py STRATEGY "why, commit"``.
"""

import argparse
import hashlib
import json
import tempfile
from pathlib import Path

import pytest

from rowsim.inprocess import run_inprocess
from shared.config import RunConfig
from shared.results.outputs import build_summary, write_outputs

GOLDEN_PATH = Path(__file__).parents[1] / "golden" / "reference_runs.json"
GOLDEN = json.loads(GOLDEN_PATH.read_text())


def rerun(ref: dict) -> dict:
    """``ref`` with its hashes and summary figures as the current code gives them (in-process,
    one agent process): what the test compares, and what ``main`` below writes."""
    cfg = RunConfig(
        strategy=ref["strategy"],
        rate_veh_per_lane_h=ref["rate_veh_per_lane_h"],
        seed=ref["seed"],
        duration_s=ref["duration_s"],
        max_drain_s=ref["max_drain_s"],
        agents=1,
    )
    rec = run_inprocess(cfg, keep_trace=True)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        write_outputs(out, rec, build_summary(rec, wall_s=0.0, transport="inprocess"))
        on_disk = json.loads((out / "summary.json").read_text())
        return {
            **ref,
            "vehicles_csv_sha256": hashlib.sha256((out / "vehicles.csv").read_bytes()).hexdigest(),
            "trace_csv_sha256": hashlib.sha256((out / "trace.csv").read_bytes()).hexdigest(),
            # every figure the reference has (new keys may be added to summaries)
            "summary": {key: on_disk[key] for key in ref["summary"]},
        }


@pytest.mark.parametrize("ref", GOLDEN["runs"], ids=lambda r: f"{r['strategy']}-{r['rate_veh_per_lane_h']}")
def test_reference_run_is_unchanged(ref):
    got = rerun(ref)
    assert got["vehicles_csv_sha256"] == ref["vehicles_csv_sha256"]
    assert got["trace_csv_sha256"] == ref["trace_csv_sha256"]
    for key, value in ref["summary"].items():
        assert got["summary"][key] == value, key


def main() -> None:
    """Rewrite the named strategies' entries from a run of the code as it is now — only for a
    change meant to move their results; the reason becomes the entry's ``made_by``."""
    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("strategies", help="comma-separated strategies whose entries to rewrite")
    ap.add_argument("made_by", help="why these results moved, and the commit that moved them")
    args = ap.parse_args()
    names = set(args.strategies.split(","))
    known = {r["strategy"] for r in GOLDEN["runs"]}
    if not names <= known:
        raise SystemExit(f"no reference run of {sorted(names - known)}; there are: {sorted(known)}")
    runs = [{**rerun(r), "made_by": args.made_by} if r["strategy"] in names else r for r in GOLDEN["runs"]]
    GOLDEN_PATH.write_text(json.dumps({**GOLDEN, "runs": runs}, indent=1) + "\n")
    print(f"rewrote {sorted(names)} in {GOLDEN_PATH}")


if __name__ == "__main__":
    main()
