"""The metrics API against its own OpenAPI document, with schemathesis (issue 17): every operation
called in-process (ASGI, no server) with the document's examples, its boundary values (the
coverage phase: e.g. an ``offset`` one past its maximum) and generated requests — at most 30
generated per operation, derandomized, so the same requests every run — never answers a 5xx, and
every answer conforms to the document (status code, content type, headers, body)."""

from __future__ import annotations

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import positive_data_acceptance

from rowsim.inprocess import run_inprocess
from services.metrics_api.app import create_app
from services.metrics_api.ingest import save_result
from services.metrics_api.store import Store
from shared.config import RunConfig
from shared.results.outputs import build_summary

#: the app, its store set by the fixture below (the document needs none)
APP = create_app(store=None, stream_interval_s=0.0)  # type: ignore[arg-type]
schema = schemathesis.openapi.from_asgi("/openapi.json", APP)


@pytest.fixture(scope="module", autouse=True)
def store():
    """A store holding ``demo`` (the document's example run id: a finished run with its replay) and
    ``playing`` (a run still running), so that requests reach real rows, not only 404s."""
    cfg = RunConfig(strategy="rwa", rate_veh_per_lane_h=600, duration_s=30, seed=4, agents=1, max_drain_s=30)
    rec = run_inprocess(cfg, keep_trace=True, run_id="demo")
    s = Store(":memory:")
    save_result(s, rec, source="rowsim-run", summary=build_summary(rec, wall_s=0.0, transport="inprocess"))
    s.save("playing", "running", "watched", cfg.to_dict(), None, None, [], None, origin="bus-00ff")
    APP.state.store = s
    yield s
    APP.state.store = None
    s.close()


@schema.parametrize()
@settings(max_examples=30, derandomize=True, deadline=None, database=None, suppress_health_check=list(HealthCheck))
def test_no_5xx_and_every_answer_conforms(case):
    if case.path.endswith("/stream"):  # a running run's stream is endless by design: a few events
        case.query = {**(case.query or {}), "max_events": 3}
    # a valid request may still be refused by design — a replay window past the run's end (416), a
    # run still playing or an id of several origins (409), an unknown run (404) — never with a 5xx
    case.call_and_validate(excluded_checks=[positive_data_acceptance])
