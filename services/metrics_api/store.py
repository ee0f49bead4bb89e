"""Runs persisted in an embedded SQLite database, so they survive restarts and can be compared.

A run is stored as its summary (the very dictionary ``rowsim run`` writes to summary.json), its
detailed metrics (per lane, per movement, per simulated minute, cross-checks), its message counts
by channel and kind, its vehicle table and, if its recorder kept them, what a replay needs (every
vehicle's state at every tick and every V2X message: ``replay.py``, a compressed blob). A finished
run is written in one transaction and is never changed afterwards; a live run is updated in place
until it finishes.

A run is keyed by its run id *and its origin* — who announced it: ``bus-<token>`` for a run watched
on the bus (the token the clock draws per run and sends in its ``RunInfo``), ``local`` for one
``rowsim run --db`` stored — so that an announcement of a run id that is already taken (a forged
one, or a second run started under the same id) is stored beside it and never overwrites it, nor
keeps it from being stored.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from pathlib import Path

#: this store's layout (``PRAGMA user_version``); 0 is the layout before runs were keyed by origin
LAYOUT = 2

SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    run_id TEXT NOT NULL,
    origin TEXT NOT NULL,            -- who announced it: bus-<the clock's token> | local (rowsim run --db)
    status TEXT NOT NULL,            -- running | finished
    source TEXT NOT NULL,            -- watched (over the bus) | rowsim-run
    created_unix REAL NOT NULL,
    updated_unix REAL NOT NULL,
    config_json TEXT NOT NULL,
    summary_json TEXT,
    metrics_json TEXT,
    PRIMARY KEY (run_id, origin)
);
CREATE TABLE IF NOT EXISTS vehicles (
    run_id TEXT NOT NULL, origin TEXT NOT NULL, vehicle_id INTEGER NOT NULL, lane_in INTEGER NOT NULL,
    movement TEXT NOT NULL, arrival_s REAL NOT NULL, insert_s REAL, exit_s REAL, path_length_m REAL NOT NULL,
    free_flow_s REAL NOT NULL, delay_s REAL,
    PRIMARY KEY (run_id, origin, vehicle_id)
);
CREATE TABLE IF NOT EXISTS messages (
    run_id TEXT NOT NULL, origin TEXT NOT NULL, channel TEXT NOT NULL, kind TEXT NOT NULL,
    messages INTEGER NOT NULL, bytes INTEGER NOT NULL, receivers INTEGER,
    PRIMARY KEY (run_id, origin, channel, kind)
);
CREATE TABLE IF NOT EXISTS replays (   -- what a replay needs (services/metrics_api/replay.py), once finished
    run_id TEXT NOT NULL, origin TEXT NOT NULL, format TEXT NOT NULL, data BLOB NOT NULL,
    PRIMARY KEY (run_id, origin)
);
"""

#: the origin a run stored before runs had one is given: rowsim run's own, else "bus" (a watched run)
_MIGRATE = """
ALTER TABLE runs RENAME TO old_runs;
ALTER TABLE vehicles RENAME TO old_vehicles;
ALTER TABLE messages RENAME TO old_messages;
ALTER TABLE replays RENAME TO old_replays;
{schema}
INSERT INTO runs SELECT run_id, CASE source WHEN 'rowsim-run' THEN 'local' ELSE 'bus' END, status, source,
    created_unix, updated_unix, config_json, summary_json, metrics_json FROM old_runs;
INSERT INTO vehicles SELECT v.run_id, r.origin, vehicle_id, lane_in, movement, arrival_s, insert_s, exit_s,
    path_length_m, free_flow_s, delay_s FROM old_vehicles v JOIN runs r USING (run_id);
INSERT INTO messages SELECT m.run_id, r.origin, channel, kind, messages, bytes, receivers
    FROM old_messages m JOIN runs r USING (run_id);
INSERT INTO replays SELECT p.run_id, r.origin, format, data FROM old_replays p JOIN runs r USING (run_id);
DROP TABLE old_runs; DROP TABLE old_vehicles; DROP TABLE old_messages; DROP TABLE old_replays;
"""

#: the origin of a run stored by ``rowsim run --db`` (a watched run's is ``bus-<token>``)
LOCAL = "local"


class RunNotFound(KeyError):
    pass


class AmbiguousRun(LookupError):
    """A run id stored from more than one origin, asked for without saying which."""

    def __init__(self, run_id: str, origins: list[str]):
        super().__init__(run_id)
        self.run_id = run_id
        self.origins = origins


class Store:
    """Runs keyed by (run id, origin): two announcements of one run id from different origins are
    two runs, and neither overwrites the other. Read by run id alone when only one origin has it."""

    def __init__(self, path: str | Path):
        self.path = str(path)
        if self.path != ":memory:":
            Path(self.path).parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._db = sqlite3.connect(self.path, check_same_thread=False)
        self._db.row_factory = sqlite3.Row
        with self._lock, self._db:
            self._open_layout()

    def _open_layout(self) -> None:
        """Create the tables, or bring a store of the layout before origins to this one."""
        cols = [r["name"] for r in self._db.execute("PRAGMA table_info(runs)").fetchall()]
        if cols and "origin" not in cols:
            self._db.executescript(
                "BEGIN;" + _MIGRATE.format(schema=SCHEMA) + f"PRAGMA user_version = {LAYOUT};COMMIT;"
            )
        else:
            self._db.executescript(SCHEMA + f"PRAGMA user_version = {LAYOUT};")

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
        origin: str = LOCAL,
    ) -> None:
        """Insert or update the run (``run_id``, ``origin``); a finished run is not overwritten."""
        now = time.time()
        key = (run_id, origin)
        with self._lock, self._db:
            row = self._db.execute("SELECT status FROM runs WHERE run_id = ? AND origin = ?", key).fetchone()
            if row is not None and row["status"] == "finished":
                return
            self._db.execute(
                "INSERT INTO runs VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?) ON CONFLICT(run_id, origin) DO UPDATE SET "
                "status = excluded.status, updated_unix = excluded.updated_unix, summary_json = excluded.summary_json, "
                "metrics_json = excluded.metrics_json",
                (*key, status, source, now, now, json.dumps(config), _json(summary), _json(metrics)),
            )
            self._db.execute("DELETE FROM messages WHERE run_id = ? AND origin = ?", key)
            self._db.executemany("INSERT INTO messages VALUES (?, ?, ?, ?, ?, ?, ?)", [(*key, *m) for m in messages])
            if vehicles is not None:
                self._db.execute("DELETE FROM vehicles WHERE run_id = ? AND origin = ?", key)
                self._db.executemany(
                    "INSERT INTO vehicles VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", [(*key, *v) for v in vehicles]
                )
            if replay is not None:
                self._db.execute("INSERT OR REPLACE INTO replays VALUES (?, ?, ?, ?)", (*key, *replay))

    def finished(self, run_id: str, origin: str) -> bool:
        """The run (``run_id``, ``origin``) is stored as finished (it will never change)."""
        with self._lock:
            row = self._db.execute(
                "SELECT status FROM runs WHERE run_id = ? AND origin = ?", (run_id, origin)
            ).fetchone()
        return row is not None and row["status"] == "finished"

    # --- reading ---------------------------------------------------------------------------
    def _run_row(self, run_id: str, origin: str | None = None) -> sqlite3.Row:
        """The run's row: of ``origin`` if given, else the only origin that has ``run_id``."""
        if origin is not None:
            row = self._db.execute("SELECT * FROM runs WHERE run_id = ? AND origin = ?", (run_id, origin)).fetchone()
            if row is None:
                raise RunNotFound(run_id)
            return row
        rows = self._db.execute(
            "SELECT * FROM runs WHERE run_id = ? ORDER BY created_unix, origin", (run_id,)
        ).fetchall()
        if not rows:
            raise RunNotFound(run_id)
        if len(rows) > 1:
            raise AmbiguousRun(run_id, [r["origin"] for r in rows])
        return rows[0]

    def run(self, run_id: str, origin: str | None = None) -> dict:
        with self._lock:
            return _run_dict(self._run_row(run_id, origin))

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
                f"SELECT * FROM runs{clause} ORDER BY created_unix, run_id, origin LIMIT ? OFFSET ?",
                [*args, limit, offset],
            ).fetchall()
        return total, [_run_dict(r) for r in rows]

    def messages(self, run_id: str, origin: str | None = None) -> list[dict]:
        with self._lock:
            key = (run_id, self._run_row(run_id, origin)["origin"])
            rows = self._db.execute(
                "SELECT channel, kind, messages, bytes, receivers FROM messages "
                "WHERE run_id = ? AND origin = ? ORDER BY channel, kind",
                key,
            ).fetchall()
        return [dict(r) for r in rows]

    def replay(self, run_id: str, origin: str | None = None) -> tuple[str, bytes] | None:
        """The run's replay blob with its format, or None if it was stored without one."""
        with self._lock:
            key = (run_id, self._run_row(run_id, origin)["origin"])
            row = self._db.execute("SELECT format, data FROM replays WHERE run_id = ? AND origin = ?", key).fetchone()
        return None if row is None else (row["format"], bytes(row["data"]))

    def vehicles(self, run_id: str, limit: int, offset: int, origin: str | None = None) -> tuple[int, list[dict]]:
        with self._lock:
            key = (run_id, self._run_row(run_id, origin)["origin"])
            total = self._db.execute("SELECT COUNT(*) FROM vehicles WHERE run_id = ? AND origin = ?", key).fetchone()[0]
            rows = self._db.execute(
                "SELECT vehicle_id, lane_in, movement, arrival_s, insert_s, exit_s, path_length_m, free_flow_s, "
                "delay_s FROM vehicles WHERE run_id = ? AND origin = ? ORDER BY vehicle_id LIMIT ? OFFSET ?",
                (*key, limit, offset),
            ).fetchall()
        return total, [dict(r) for r in rows]


def _json(d: dict | None) -> str | None:
    return None if d is None else json.dumps(d)


def _run_dict(row: sqlite3.Row) -> dict:
    return {
        "run_id": row["run_id"],
        "origin": row["origin"],
        "status": row["status"],
        "source": row["source"],
        "created_unix": row["created_unix"],
        "updated_unix": row["updated_unix"],
        "config": json.loads(row["config_json"]),
        "summary": None if row["summary_json"] is None else json.loads(row["summary_json"]),
        "metrics": None if row["metrics_json"] is None else json.loads(row["metrics_json"]),
    }
