"""The web page: ``/`` is the page (runs, and the view of one or two: ``/?run=A&run=B``); its
scripts and styles are static files of the package (``services/metrics_api/web/``), under ``/web/``."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse

WEB_DIR = Path(__file__).resolve().parent.parent / "web"

router = APIRouter()


@router.get("/", include_in_schema=False)
def index() -> FileResponse:
    return FileResponse(WEB_DIR / "index.html", headers={"Cache-Control": "no-cache"})
