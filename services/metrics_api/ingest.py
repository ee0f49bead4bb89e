"""From a recorder (live or finished) to the rows the store keeps."""

from __future__ import annotations

from shared.results.metrics import breakdown, timeline
from shared.results.outputs import build_summary
from shared.results.recording import Recorder

from .store import Store


def message_rows(rec: Recorder) -> list[tuple[str, str, int, int, int | None]]:
    rows = [("v2x", k, c.messages, c.bytes, c.receivers) for k, c in sorted(rec.v2x.items())]
    rows.append(("sensing", "state", rec.sensing.messages, rec.sensing.bytes, None))
    rows += [("transport", k, c.messages, c.bytes, None) for k, c in sorted(rec.transport.items())]
    return rows


def vehicle_rows(rec: Recorder) -> list[tuple]:
    return [
        (
            r.vehicle_id,
            r.lane_in,
            r.movement,
            r.arrival_s,
            r.insert_s,
            r.exit_s,
            r.path_length_m,
            r.free_flow_s,
            r.delay_s,
        )
        for r in sorted(rec.vehicles.values(), key=lambda r: r.vehicle_id)
    ]


def detailed_metrics(rec: Recorder) -> dict:
    cfg = rec.config
    end_s = (rec.end.last_tick if rec.end else rec.last_tick) * cfg.model.dt_s
    drained = bool(rec.end and rec.end.drained)
    rows = list(rec.vehicles.values())
    return {
        "t_s": rec.t_s,
        "by_lane": breakdown(rows, cfg.duration_s, end_s, drained, lambda r: r.lane_in),
        "by_movement": breakdown(rows, cfg.duration_s, end_s, drained, lambda r: r.movement),
        "per_minute": timeline(rows, end_s),
        "checks": rec.checks(),
    }


def save_recorder(
    store: Store,
    run_id: str,
    rec: Recorder,
    source: str,
    wall_s: float | None = None,
    transport: str = "",
    summary: dict | None = None,
) -> None:
    """Store a run: finished (with its summary) once the recorder has seen its end, else live."""
    finished = rec.done
    if finished and summary is None:
        summary = build_summary(rec, wall_s=wall_s, transport=transport)
    store.save(
        run_id,
        "finished" if finished else "running",
        source,
        rec.config.to_dict(),
        summary if finished else None,
        detailed_metrics(rec),
        message_rows(rec),
        vehicle_rows(rec),
    )
