"""The REST API's response models (its OpenAPI contract), and how each is built from a stored run."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field


class MessageCount(BaseModel):
    messages: int
    bytes: int
    receivers: int | None = None


class Traffic(BaseModel):
    generated: int
    ideal_throughput: int
    throughput: int
    throughput_ratio: float | None
    avg_delay_exited_s: float | None
    avg_delay_all_s: float | None
    avg_delay_all_is_lower_bound: bool
    exited_total: int
    drained: bool


class Run(BaseModel):
    run_id: str
    origin: str = Field(
        description="who announced it: bus-<the clock's per-run token> (watched) | local (rowsim run --db) | "
        "bus (stored before origins); a run is (run_id, origin)"
    )
    status: str = Field(description="running | finished")
    source: str = Field(description="watched (over the bus) | rowsim-run")
    created_unix: float
    updated_unix: float
    config: dict[str, Any]
    summary: dict[str, Any] | None = Field(description="exactly the run's summary.json, once finished")


class RunList(BaseModel):
    total: int
    limit: int
    offset: int
    runs: list[Run]


class Minute(BaseModel):
    minute: int
    start_s: float
    arrived: int
    exited: int
    avg_delay_exited_s: float | None


class Metrics(BaseModel):
    run_id: str
    status: str
    t_s: float = Field(description="simulated time the figures are at")
    overall: Traffic | None
    by_lane: dict[str, Traffic]
    by_movement: dict[str, Traffic]
    per_minute: list[Minute]
    checks: dict[str, Any] = Field(
        description="wire counts against agents' reports; recomputed against reported delays"
    )


class Vehicle(BaseModel):
    vehicle_id: int
    lane_in: int
    movement: str
    arrival_s: float
    insert_s: float | None
    exit_s: float | None
    path_length_m: float
    free_flow_s: float
    delay_s: float | None


class VehiclePage(BaseModel):
    run_id: str
    total: int
    limit: int
    offset: int
    vehicles: list[Vehicle]


class ChannelCount(MessageCount):
    channel: str
    kind: str


class Messages(BaseModel):
    run_id: str
    v2x_messages_per_vehicle: float | None
    v2x_bytes_per_vehicle: float | None
    counts: list[ChannelCount]


class CompareRow(BaseModel):
    run_id: str
    strategy: str
    rate_veh_per_lane_h: float
    seed: int
    throughput: int
    ideal_throughput: int
    avg_delay_exited_s: float | None
    avg_delay_all_s: float | None
    v2x_messages_per_vehicle: float
    v2x_bytes_per_vehicle: float
    ratio_to_first: dict[str, float | None]


class Comparison(BaseModel):
    runs: list[CompareRow]


class Health(BaseModel):
    status: str
    detail: str = ""


# --- from the store's rows ----------------------------------------------------------------------
TRAFFIC_KEYS = list(Traffic.model_fields)
#: The figures of a comparison given as ratios to the first run.
RATIO_KEYS = (
    "throughput",
    "avg_delay_exited_s",
    "avg_delay_all_s",
    "v2x_messages_per_vehicle",
    "v2x_bytes_per_vehicle",
)


def run_of(r: dict) -> Run:
    """A stored run (``Store.run``) as the API gives it."""
    return Run(**{k: r[k] for k in Run.model_fields})


def traffic_of(d: dict) -> Traffic:
    return Traffic.model_validate({k: d[k] for k in TRAFFIC_KEYS})


def metrics_of(r: dict) -> Metrics:
    """A stored run's detailed figures; those of a run stored before any were computed are empty."""
    m = r["metrics"] or {"t_s": 0.0, "by_lane": {}, "by_movement": {}, "per_minute": [], "checks": {}}
    return Metrics(
        run_id=r["run_id"],
        status=r["status"],
        t_s=m["t_s"],
        overall=None if r["summary"] is None else traffic_of(r["summary"]),
        by_lane={k: traffic_of(v) for k, v in m["by_lane"].items()},
        by_movement={k: traffic_of(v) for k, v in m["by_movement"].items()},
        per_minute=m["per_minute"],
        checks=m["checks"],
    )


def ratio(a, b) -> float | None:
    if a is None or b is None or b == 0:
        return None
    return a / b


def compare_row(summary: dict, first: dict) -> CompareRow:
    """One run of a comparison (its summary with its run id), with its ratios to the first."""
    return CompareRow(
        **{k: summary[k] for k in CompareRow.model_fields if k != "ratio_to_first"},
        ratio_to_first={k: ratio(summary[k], first[k]) for k in RATIO_KEYS},
    )
