"""Markdown tables of a set of runs (each a folder with summary.json), for docs/results.md.

    python bench/tabulate.py runs/reference/*/        # any number of run folders

The tables are ``rowsim report``'s (``rowsim/tables.py``), for run folders that were not made by
``rowsim sweep``: by (strategy, λ) the mean over safe seeds (± the sample standard deviation) of
both average delays, throughput against ideal and V2X per vehicle; the congestion onset of each
strategy; V2X messages per vehicle by kind; unsafe runs, which are never averaged in.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rowsim import runs_csv, tables  # noqa: E402


def main(folders: list[str]) -> None:
    rows = [
        runs_csv.flatten(json.loads((Path(f) / "summary.json").read_text()), f)
        for f in folders
        if (Path(f) / "summary.json").exists()
    ]
    print(tables.markdown(rows), end="")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    main(sys.argv[1:])
