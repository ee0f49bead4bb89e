"""Runs persisted in an embedded SQLite database, so they survive restarts and can be compared.

A run is stored as its summary (the very dictionary ``rowsim run`` writes to summary.json), its
detailed metrics (per lane, per movement, per simulated minute, cross-checks), its message counts
by channel and kind, its vehicle table and, if its recorder kept them, what a replay needs (every
vehicle's state at every tick and every V2X message: ``replay.py``, a compressed blob). A finished
run is written in one transaction and is never changed afterwards; a live run is updated in place
until it finishes.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from pathlib import Path

SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    run_id TEXT PRIMARY KEY,
    status TEXT NOT NULL,            -- running | finished
    source TEXT NOT NULL,            -- watched (over the bus) | rowsim-run
    created_unix REAL NOT NULL,
    updated_unix REAL NOT NULL,
    config_json TEXT NOT NULL,
    summary_json TEXT,
    metrics_json TEXT
);
CREATE TABLE IF NOT EXISTS vehicles (
    run_id TEXT NOT NULL, vehicle_id INTEGER NOT NULL, lane_in INTEGER NOT NULL, movement TEXT NOT NULL,
    arrival_s REAL NOT NULL, insert_s REAL, exit_s REAL, path_length_m REAL NOT NULL,
    free_flow_s REAL NOT NULL, delay_s REAL,
    PRIMARY KEY (run_id, vehicle_id)
);
CREATE TABLE IF NOT EXISTS messages (
    run_id TEXT NOT NULL, channel TEXT NOT NULL, kind TEXT NOT NULL,
    messages INTEGER NOT NULL, bytes INTEGER NOT NULL, receivers INTEGER,
    PRIMARY KEY (run_id, channel, kind)
);
CREATE TABLE IF NOT EXISTS replays (   -- what a replay needs (services/metrics_api/replay.py), once finished
    run_id TEXT PRIMARY KEY, format TEXT NOT NULL, data BLOB NOT NULL
);
"""


class RunNotFound(KeyError):
    pass


class Store:
    def __init__(self, path: str | Path):
        self.path = str(path)
        if self.path != ":memory:":
            Path(self.path).parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._db = sqlite3.connect(self.path, check_same_thread=False)
        self._db.row_factory = sqlite3.Row
        with self._lock, self._db:
            self._db.executescript(SCHEMA)

    def close(self) -> None:
        with self._lock:
            self._db.close()

    # --- writing ---------------------------------------------------------------------------
    def save(
        self,
        run_id: str,
        status: str,
        source: str,
        config: dict,
        summary: dict | None,
        metrics: dict | None,
        messages: list[tuple[str, str, int, int, int | None]],
        vehicles: list[tuple] | None,
        replay: tuple[str, bytes] | None = None,
    ) -> None:
        """Insert or update a run; a finished run is not overwritten."""
        now = time.time()
        with self._lock, self._db:
            row = self._db.execute("SELECT status FROM runs WHERE run_id = ?", (run_id,)).fetchone()
            if row is not None and row["status"] == "finished":
                return
            self._db.execute(
                "INSERT INTO runs VALUES (?, ?, ?, ?, ?, ?, ?, ?) ON CONFLICT(run_id) DO UPDATE SET "
                "status = excluded.status, updated_unix = excluded.updated_unix, summary_json = excluded.summary_json, "
                "metrics_json = excluded.metrics_json",
                (
                    run_id,
                    status,
                    source,
                    now,
                    now,
                    json.dumps(config),
                    None if summary is None else json.dumps(summary),
                    None if metrics is None else json.dumps(metrics),
                ),
            )
            self._db.execute("DELETE FROM messages WHERE run_id = ?", (run_id,))
            self._db.executemany("INSERT INTO messages VALUES (?, ?, ?, ?, ?, ?)", [(run_id, *m) for m in messages])
            if vehicles is not None:
                self._db.execute("DELETE FROM vehicles WHERE run_id = ?", (run_id,))
                self._db.executemany(
                    "INSERT INTO vehicles VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", [(run_id, *v) for v in vehicles]
                )
            if replay is not None:
                self._db.execute("INSERT OR REPLACE INTO replays VALUES (?, ?, ?)", (run_id, *replay))

    # --- reading ---------------------------------------------------------------------------
    def _run_row(self, run_id: str) -> sqlite3.Row:
        row = self._db.execute("SELECT * FROM runs WHERE run_id = ?", (run_id,)).fetchone()
        if row is None:
            raise RunNotFound(run_id)
        return row

    def run(self, run_id: str) -> dict:
        with self._lock:
            return _run_dict(self._run_row(run_id))

    def runs(
        self, limit: int, offset: int, strategy: str | None = None, status: str | None = None
    ) -> tuple[int, list[dict]]:
        where, args = [], []
        if strategy:
            where.append("json_extract(config_json, '$.strategy') = ?")
            args.append(strategy)
        if status:
            where.append("status = ?")
            args.append(status)
        clause = (" WHERE " + " AND ".join(where)) if where else ""
        with self._lock:
            total = self._db.execute(f"SELECT COUNT(*) FROM runs{clause}", args).fetchone()[0]
            rows = self._db.execute(
                f"SELECT * FROM runs{clause} ORDER BY created_unix, run_id LIMIT ? OFFSET ?", [*args, limit, offset]
            ).fetchall()
        return total, [_run_dict(r) for r in rows]

    def messages(self, run_id: str) -> list[dict]:
        with self._lock:
            self._run_row(run_id)
            rows = self._db.execute(
                "SELECT channel, kind, messages, bytes, receivers FROM messages "
                "WHERE run_id = ? ORDER BY channel, kind",
                (run_id,),
            ).fetchall()
        return [dict(r) for r in rows]

    def replay(self, run_id: str) -> tuple[str, bytes] | None:
        """The run's replay blob with its format, or None if it was stored without one."""
        with self._lock:
            self._run_row(run_id)
            row = self._db.execute("SELECT format, data FROM replays WHERE run_id = ?", (run_id,)).fetchone()
        return None if row is None else (row["format"], bytes(row["data"]))

    def vehicles(self, run_id: str, limit: int, offset: int) -> tuple[int, list[dict]]:
        with self._lock:
            self._run_row(run_id)
            total = self._db.execute("SELECT COUNT(*) FROM vehicles WHERE run_id = ?", (run_id,)).fetchone()[0]
            rows = self._db.execute(
                "SELECT vehicle_id, lane_in, movement, arrival_s, insert_s, exit_s, path_length_m, free_flow_s, "
                "delay_s "
                "FROM vehicles WHERE run_id = ? ORDER BY vehicle_id LIMIT ? OFFSET ?",
                (run_id, limit, offset),
            ).fetchall()
        return total, [dict(r) for r in rows]


def _run_dict(row: sqlite3.Row) -> dict:
    return {
        "run_id": row["run_id"],
        "status": row["status"],
        "source": row["source"],
        "created_unix": row["created_unix"],
        "updated_unix": row["updated_unix"],
        "config": json.loads(row["config_json"]),
        "summary": None if row["summary_json"] is None else json.loads(row["summary_json"]),
        "metrics": None if row["metrics_json"] is None else json.loads(row["metrics_json"]),
    }
