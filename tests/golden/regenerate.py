"""Rewrite entries of ``reference_runs.json`` from a run of the code as it is now.

Only for a change that is *meant* to move a strategy's results (say why in the commit):
``python tests/golden/regenerate.py rwa "why, and the commit"`` reruns the reference runs of the
named strategies exactly as ``tests/integration/test_reference_runs.py`` does (in-process, one
agent process), and stores their hashes and the same summary figures the entry had, with the
reason as the entry's ``made_by``. Every other entry is left as it is.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import tempfile
from pathlib import Path

from rowsim.inprocess import run_inprocess
from shared.config import RunConfig
from shared.results.outputs import build_summary, write_outputs

GOLDEN = Path(__file__).with_name("reference_runs.json")


def rerun(ref: dict) -> dict:
    """``ref`` with its hashes and summary figures as the current code gives them."""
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
            "summary": {key: on_disk[key] for key in ref["summary"]},
        }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("strategies", help="comma-separated strategies whose entries to rewrite")
    ap.add_argument("made_by", help="why these results moved, and the commit that moved them")
    args = ap.parse_args()
    names = set(args.strategies.split(","))
    golden = json.loads(GOLDEN.read_text())
    known = {r["strategy"] for r in golden["runs"]}
    if not names <= known:
        raise SystemExit(f"no reference run of {sorted(names - known)}; there are: {sorted(known)}")
    golden["runs"] = [{**rerun(r), "made_by": args.made_by} if r["strategy"] in names else r for r in golden["runs"]]
    GOLDEN.write_text(json.dumps(golden, indent=1) + "\n")
    print(f"rewrote {sorted(names)} in {GOLDEN}")


if __name__ == "__main__":
    main()
