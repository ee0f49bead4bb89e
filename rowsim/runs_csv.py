"""``runs.csv``: one row per run of a sweep, the run's ``summary.json`` flattened.

Every value is written so that it reads back exactly (floats by ``repr``), so a row equals its
summary: ``None`` is an empty field, booleans are ``true``/``false``. V2X traffic is also given
by kind, as columns ``v2x.<kind>.messages``, ``.bytes``, ``.messages_per_vehicle`` and
``.bytes_per_vehicle`` (per vehicle that arrived in the demand window); a kind a run did not send
is 0 in that run.
"""

from __future__ import annotations

import csv
from pathlib import Path

from shared.results.files import FileSet
from shared.results.metrics import per_vehicle
from shared.strategies import REGISTRY

#: The fixed columns and their types, in order; the per-kind V2X columns follow them.
COLUMNS: tuple[tuple[str, type], ...] = (
    ("run_dir", str),  # the run's folder, relative to the sweep folder
    ("strategy", str),
    ("rate_veh_per_lane_h", float),
    ("seed", int),
    ("duration_s", float),
    ("max_drain_s", float),
    ("agents", int),
    ("generated", int),
    ("ideal_throughput", int),
    ("throughput", int),
    ("throughput_ratio", float),
    ("avg_delay_exited_s", float),
    ("avg_delay_all_s", float),
    ("avg_delay_all_is_lower_bound", bool),
    ("exited_total", int),
    ("drained", bool),
    ("end_s", float),
    ("safe", bool),
    ("reference", bool),  # a reference run (the overpass floor), not a strategy
    ("safety_violations", int),  # every violation the checker found, of any kind
    ("checks_ok", bool),  # wire counts and delays agree with what the agents reported
    ("malformed_messages", int),
    *((key, int) for key in REGISTRY.counts()),  # each strategy's counted notes (junction-entry or per tick)
    ("v2x_messages", int),
    ("v2x_bytes", int),
    ("v2x_messages_per_vehicle", float),
    ("v2x_bytes_per_vehicle", float),
    ("sensing_state_messages", int),
    ("sensing_state_bytes", int),
    # the V2X channel: its parameters (the sweep's --grid axes), then what it did
    # (shared/results/channel_stats.py: (message, receiver) pairs; the load as a share of capacity)
    ("v2x_loss", float),
    ("v2x_burst_ticks", float),
    ("v2x_latency_ticks", int),
    ("v2x_jitter_ticks", int),
    ("v2x_range_m", float),
    ("v2x_prr_table", str),  # its numbers comma-separated; empty: none
    ("v2x_security_bytes", int),
    ("v2x_capacity_bps", float),
    ("v2x_receivers", int),
    ("v2x_delivered", int),
    ("v2x_lost", int),
    ("v2x_delayed", int),
    ("v2x_loss_rate", float),
    ("v2x_retransmissions", int),
    ("v2x_retransmissions_per_vehicle", float),
    ("v2x_load_mean_share", float),
    ("v2x_load_peak_share", float),
    ("wall_s", float),
)
#: the channel's parameters among :data:`COLUMNS`: what sets one run's channel apart from another's
CHANNEL_COLUMNS = (
    "v2x_loss",
    "v2x_burst_ticks",
    "v2x_latency_ticks",
    "v2x_jitter_ticks",
    "v2x_range_m",
    "v2x_prr_table",
    "v2x_security_bytes",
    "v2x_capacity_bps",
)
#: Columns added to :data:`COLUMNS` since the first runs.csv, with the value a run written before
#: had: an older runs.csv reads with them filled in (rss, rwa and mcts had no reference run; no
#: run had a channel other than the ideal one, nor retransmissions; receivers, deliveries and the
#: load were not counted).
ADDED_SINCE: dict[str, object] = {
    "reference": False,
    "v2x_loss": 0.0,
    "v2x_burst_ticks": 0.0,
    "v2x_latency_ticks": 0,
    "v2x_jitter_ticks": 0,
    "v2x_range_m": 0.0,
    "v2x_prr_table": None,
    "v2x_security_bytes": 0,
    "v2x_capacity_bps": 6e6,
    "v2x_receivers": None,
    "v2x_delivered": None,
    "v2x_lost": 0,
    "v2x_delayed": 0,
    "v2x_loss_rate": 0.0,
    "v2x_retransmissions": 0,
    "v2x_retransmissions_per_vehicle": 0.0,
    "v2x_load_mean_share": None,
    "v2x_load_peak_share": None,
    "zsr_off_profile_ticks": 0,  # ZSR came with it: no earlier run has one
}
KIND_COLUMNS: tuple[tuple[str, type], ...] = (
    ("messages", int),
    ("bytes", int),
    ("messages_per_vehicle", float),
    ("bytes_per_vehicle", float),
)


class RunsCsvError(ValueError):
    """A runs.csv that is not one this module wrote."""


def flatten(summary: dict, run_dir: str) -> dict:
    """One row of runs.csv from a run's summary (as ``shared.results.outputs.build_summary`` makes it)."""
    row = {name: summary.get(name) for name, _ in COLUMNS}
    row.update(
        run_dir=run_dir,
        max_drain_s=summary["config"]["max_drain_s"],
        safe=summary["safe"]["safe"],
        safety_violations=sum(summary["safe"]["violations"].values()),
        checks_ok=summary["checks"]["ok"],
        sensing_state_messages=summary["sensing"]["state"]["messages"],
        sensing_state_bytes=summary["sensing"]["state"]["bytes"],
        **_channel(summary),
    )
    n = summary["generated"]
    for kind, count in summary["v2x"].items():
        row[f"v2x.{kind}.messages"] = count["messages"]
        row[f"v2x.{kind}.bytes"] = count["bytes"]
        row[f"v2x.{kind}.messages_per_vehicle"] = per_vehicle(count["messages"], n)
        row[f"v2x.{kind}.bytes_per_vehicle"] = per_vehicle(count["bytes"], n)
    return row


def _channel(summary: dict) -> dict:
    """The channel's columns of a summary (one written before the channel: the ideal channel's)."""
    model = summary["config"].get("model") or {}
    row = {c: model.get(c, ADDED_SINCE[c]) for c in CHANNEL_COLUMNS}
    row["v2x_prr_table"] = ",".join(repr(float(x)) for x in row["v2x_prr_table"] or ()) or None
    ch = summary.get("v2x_channel")
    if ch is not None:
        row.update({f"v2x_{k}": ch[k] for k in ("receivers", "delivered", "lost", "delayed", "loss_rate")})
        row.update(v2x_load_mean_share=ch["load_mean_share"], v2x_load_peak_share=ch["load_peak_share"])
        row.update({k: summary[k] for k in ("v2x_retransmissions", "v2x_retransmissions_per_vehicle")})
    return row


def _kind_of(column: str) -> str:
    """``v2x.<kind>.<field>`` → kind (a kind may hold a dot: ``row_request.retx``)."""
    return column[len("v2x.") :].rpartition(".")[0]


def kinds(rows: list[dict]) -> list[str]:
    """The V2X kinds any of the rows sent, sorted."""
    return sorted({_kind_of(c) for r in rows for c in r if c.startswith("v2x.")})


def with_all_kinds(rows: list[dict]) -> list[dict]:
    """The rows with a 0 in every per-kind column a run has not got (a kind it did not send)."""
    ks = kinds(rows)
    zero = {f"v2x.{k}.{field}": kind_type(0) for k in ks for field, kind_type in KIND_COLUMNS}
    return [{**zero, **r} for r in rows]


def _text(x) -> str:
    if x is None:
        return ""
    if isinstance(x, bool):
        return "true" if x else "false"
    return repr(x) if isinstance(x, float) else str(x)


def _value(text: str, kind: type, column: str):
    if text == "":
        return None
    try:
        if kind is bool:
            if text not in ("true", "false"):
                raise ValueError
            return text == "true"
        return kind(text)
    except ValueError:
        raise RunsCsvError(f"column {column}: not a {kind.__name__}: {text!r}") from None


def write(path: Path, rows: list[dict]) -> None:
    """Write the rows (each from :func:`flatten`) in the order given."""
    rows = with_all_kinds(rows)
    header = [name for name, _ in COLUMNS] + [f"v2x.{k}.{f}" for k in kinds(rows) for f, _ in KIND_COLUMNS]
    with FileSet() as files, files.open(path, newline="") as f:  # atomically (shared.results.files)
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        for r in rows:
            w.writerow([_text(r[c]) for c in header])


def read(path: Path) -> list[dict]:
    """The rows of a runs.csv, every value back in its type."""
    types = dict(COLUMNS)
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        fixed = [name for name, _ in COLUMNS]
        missing = {}
        if header is not None and header[: len(fixed)] != fixed:  # an older runs.csv?
            older = [c for c in fixed if c in header or c not in ADDED_SINCE]  # any earlier generation
            if header[: len(older)] == older:
                missing = {c: ADDED_SINCE[c] for c in fixed if c not in older}
                fixed = older
        if header is None or header[: len(fixed)] != fixed:
            raise RunsCsvError(f"{path}: not a runs.csv of rowsim sweep (unexpected header)")
        for c in header[len(fixed) :]:
            field = c.rpartition(".")[2]
            if not c.startswith("v2x.") or not _kind_of(c) or field not in dict(KIND_COLUMNS):
                raise RunsCsvError(f"{path}: unexpected column {c!r}")
            types[c] = dict(KIND_COLUMNS)[field]
        rows = []
        for line_no, fields in enumerate(reader, start=2):
            if len(fields) != len(header):
                raise RunsCsvError(f"{path}, line {line_no}: {len(fields)} fields, the header has {len(header)}")
            rows.append({**missing, **{c: _value(t, types[c], c) for c, t in zip(header, fields)}})
    return rows
