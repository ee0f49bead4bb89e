"""From a run's :class:`~shared.results.result.RunResult` (live or finished) to the rows the store keeps."""

from __future__ import annotations

from shared.results.metrics import breakdown, timeline
from shared.results.outputs import build_summary
from shared.results.result import RunResult

from .replay import FORMAT, encode
from .store import LOCAL, Store

MessageRow = tuple[str, str, int, int, int | None]  # channel, kind, messages, bytes, receivers


def message_rows(result: RunResult) -> list[MessageRow]:
    rows: list[MessageRow] = [("v2x", k, c.messages, c.bytes, c.receivers) for k, c in sorted(result.v2x.items())]
    rows.append(("sensing", "state", result.sensing.messages, result.sensing.bytes, None))
    rows += [("transport", k, c.messages, c.bytes, None) for k, c in sorted(result.transport.items())]
    return rows


def vehicle_rows(result: RunResult) -> list[tuple]:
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
        for r in sorted(result.vehicles.values(), key=lambda r: r.vehicle_id)
    ]


def detailed_metrics(result: RunResult) -> dict:
    cfg = result.config
    end_s = (result.end.last_tick if result.end else result.last_tick) * cfg.model.dt_s
    drained = bool(result.end and result.end.drained)
    rows = list(result.vehicles.values())
    return {
        "t_s": result.t_s,
        "by_lane": breakdown(rows, cfg.duration_s, end_s, drained, lambda r: r.lane_in),
        "by_movement": breakdown(rows, cfg.duration_s, end_s, drained, lambda r: r.movement),
        "per_minute": timeline(rows, end_s),
        "checks": result.checks,
    }


def save_result(
    store: Store,
    result: RunResult,
    source: str,
    wall_s: float | None = None,
    transport: str = "",
    summary: dict | None = None,
    origin: str = LOCAL,
) -> None:
    """Store a run under its run id and ``origin`` (who announced it: ``store.LOCAL`` for
    ``rowsim run``'s own, ``bus-<token>`` for a watched one): finished (with its summary) once it
    has ended, else live; a finished run whose recorder kept its trace also with its replay."""
    finished = result.done
    blob = encode(result) if finished else None
    if finished and summary is None:
        summary = build_summary(result, wall_s=wall_s, transport=transport)
    store.save(
        result.run_id,
        "finished" if finished else "running",
        source,
        result.config.to_dict(),
        summary if finished else None,
        detailed_metrics(result),
        message_rows(result),
        vehicle_rows(result),
        None if blob is None else (FORMAT, blob),
        origin=origin,
    )
