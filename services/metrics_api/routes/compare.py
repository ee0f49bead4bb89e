"""Finished runs side by side, with ratios to the first."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Query

from ..deps import UNKNOWN_RUN, StoreDep, load_run
from ..models import Comparison, compare_row

router = APIRouter(prefix="/api/v1")


@router.get("/compare", response_model=Comparison, responses=UNKNOWN_RUN)
def compare(
    store: StoreDep,
    run: Annotated[list[str], Query(min_length=2, max_length=10, description="run ids; ratios are to the first")],
) -> Comparison:
    rows = []
    for run_id in run:
        r = load_run(store, run_id)
        if r["summary"] is None:
            raise HTTPException(status_code=409, detail=f"run {run_id!r} has not finished")
        rows.append(r["summary"] | {"run_id": run_id})
    return Comparison(runs=[compare_row(s, rows[0]) for s in rows])
