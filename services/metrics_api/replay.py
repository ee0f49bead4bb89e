"""A run's replay: every vehicle's state at every tick and every V2X message with its tick, kept
compactly beside the run in the store, and served back a window of frames at a time.

The blob (``FORMAT``) is zlib-compressed msgpack of little-endian columns, one row per vehicle
and tick, sorted by (vehicle, tick) and delta-coded, so that a vehicle's consecutive ticks cost
about a byte each: the tick, the vehicle id, the front bumper's arc length ``s`` (mm), its speed
(cm/s) and acceleration (cm/s²); a table of vehicles (lane, movement, arrival, exit); and the V2X
messages (tick, kind, sender, receivers, bytes). Poses are not stored: the page gets them from
``World.path(lane, movement).body_pose(s)`` on the server, as ``trace.csv`` does, to the millimetre.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass
from functools import lru_cache

import msgpack
import numpy as np

from shared.config import RunConfig
from shared.model.conflicts import conflict_table
from shared.model.geometry import INBOUND_LANES, MOVEMENTS, World
from shared.model.params import ModelParams
from shared.results.result import RunResult

FORMAT = "rowsim-replay/1"
#: the longest window of frames one request gets (s); longer ones are cut to it
MAX_WINDOW_S = 30.0
#: the columns of a vehicle in a frame, as the API gives them
VEHICLE_COLUMNS = ["id", "x", "y", "heading", "speed", "lane", "movement", "delay_s", "s"]
#: the columns of a V2X message, as the API gives them
V2X_COLUMNS = ["tick", "kind", "sender", "receivers", "bytes"]


class NoReplay(LookupError):
    """The run was stored without what a replay needs."""


def _col(a: np.ndarray, dtype: str) -> bytes:
    return np.ascontiguousarray(a, dtype=np.dtype(dtype).newbyteorder("<")).tobytes()


def _arr(b: bytes, dtype: str) -> np.ndarray:
    return np.frombuffer(b, dtype=np.dtype(dtype).newbyteorder("<")).astype(np.int64 if dtype[0] in "iu" else float)


def _delta(a: np.ndarray) -> np.ndarray:
    return np.diff(a, prepend=0)


def encode(result: RunResult) -> bytes | None:
    """The replay of a run whose recorder kept its trace (and, if asked, its V2X messages); None
    for a run recorded without a trace."""
    if result.trace is None:
        return None
    dt = result.config.model.dt_s
    tr = result.trace
    n = len(tr)
    tick = np.fromiter((round(r.t_s / dt) for r in tr), np.int64, n)
    vid = np.fromiter((r.vehicle_id for r in tr), np.int64, n)
    s_mm = np.rint(np.fromiter((r.s_m for r in tr), float, n) * 1000).astype(np.int64)
    v_cm = np.rint(np.fromiter((r.speed_mps for r in tr), float, n) * 100)
    a_cm = np.rint(np.fromiter((r.accel_mps2 for r in tr), float, n) * 100)
    order = np.lexsort((tick, vid))
    vehicles = sorted(result.vehicles.values(), key=lambda r: r.vehicle_id)
    log = result.v2x_log
    kinds = sorted({m.kind for m in log}) if log else []
    kind_index = {k: i for i, k in enumerate(kinds)}
    end_tick = result.end.last_tick if result.end is not None else result.last_tick
    doc = {
        "format": FORMAT,
        "dt_s": dt,
        "end_tick": end_tick,
        "rows": n,
        "tick": _col(_delta(tick[order]), "i4"),
        "vid": _col(_delta(vid[order]), "i4"),
        "s_mm": _col(_delta(s_mm[order]), "i4"),
        "v_cm": _col(np.clip(v_cm[order], -32768, 32767), "i2"),
        "a_cm": _col(np.clip(a_cm[order], -32768, 32767), "i2"),
        "veh_id": _col(np.array([r.vehicle_id for r in vehicles]), "i4"),
        "veh_lane": _col(np.array([r.lane_in for r in vehicles]), "u1"),
        "veh_mv": "".join(r.movement for r in vehicles),
        "veh_arrival_s": _col(np.array([r.arrival_s for r in vehicles]), "f8"),
        "veh_exit_s": _col(np.array([math.nan if r.exit_s is None else r.exit_s for r in vehicles]), "f8"),
        "v2x_kept": log is not None,
        "v2x_kinds": kinds,
        "v2x_tick": _col(_delta(np.array([m.tick for m in log or ()], dtype=np.int64)), "i4"),
        "v2x_kind": _col(np.array([kind_index[m.kind] for m in log or ()]), "u1"),
        "v2x_sender": _col(np.array([m.sender for m in log or ()]), "i4"),
        "v2x_nrecv": _col(np.array([len(m.receivers) for m in log or ()]), "i4"),
        "v2x_recv": _col(np.array([r for m in log or () for r in m.receivers]), "i4"),
        "v2x_bytes": _col(np.array([m.bytes for m in log or ()]), "i4"),
    }
    return zlib.compress(msgpack.packb(doc, use_bin_type=True), 6)


@dataclass
class Replay:
    """A decoded replay: rows sorted by (tick, vehicle), with poses."""

    dt_s: float
    end_tick: int
    duration_s: float
    tick: np.ndarray
    vid: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    s: np.ndarray
    lane: np.ndarray
    movement: np.ndarray  # index into MOVEMENTS
    delay: np.ndarray  # delay so far: time since arrival minus free-flow time to s
    veh_id: np.ndarray
    veh_lane: np.ndarray
    veh_mv: str
    veh_arrival_s: np.ndarray
    veh_exit_s: np.ndarray
    veh_free_flow_s: np.ndarray
    v2x_kept: bool
    v2x_kinds: list[str]
    v2x_tick: np.ndarray
    v2x_kind: np.ndarray
    v2x_sender: np.ndarray
    v2x_recv_start: np.ndarray  # receivers of message i: v2x_recv[start[i]:start[i+1]]
    v2x_recv: np.ndarray
    v2x_bytes: np.ndarray

    @property
    def first_tick(self) -> int:
        return int(self.tick[0]) if len(self.tick) else 0

    @property
    def end_s(self) -> float:
        return round(self.end_tick * self.dt_s, 6)

    def window(self, from_s: float, to_s: float) -> dict:
        """Frames of the ticks with ``from_s <= t <= to_s`` (cut to :data:`MAX_WINDOW_S`) and the
        V2X messages sent in them."""
        to_s = min(to_s, from_s + MAX_WINDOW_S, self.end_s)
        k0, k1 = math.ceil(from_s / self.dt_s - 1e-9), math.floor(to_s / self.dt_s + 1e-9)
        i0, i1 = np.searchsorted(self.tick, [k0, k1 + 1])
        sl = slice(i0, i1)
        cols = [
            self.vid[sl].tolist(),
            np.round(self.x[sl], 3).tolist(),
            np.round(self.y[sl], 3).tolist(),
            np.round(self.heading[sl], 4).tolist(),
            np.round(self.speed[sl], 2).tolist(),
            self.lane[sl].tolist(),
            [MOVEMENTS[m] for m in self.movement[sl].tolist()],
            np.round(self.delay[sl], 2).tolist(),
            np.round(self.s[sl], 3).tolist(),
        ]
        rows = list(zip(*cols))
        ticks = self.tick[sl]
        frames = []
        if len(ticks):
            bounds = np.flatnonzero(np.diff(ticks)) + 1
            starts = [0, *bounds.tolist()]
            ends = [*bounds.tolist(), len(ticks)]
            for a, b in zip(starts, ends):
                k = int(ticks[a])
                frames.append({"tick": k, "t_s": round(k * self.dt_s, 6), "vehicles": [list(r) for r in rows[a:b]]})
        j0, j1 = np.searchsorted(self.v2x_tick, [k0, k1 + 1])
        v2x = [
            [
                int(self.v2x_tick[j]),
                self.v2x_kinds[int(self.v2x_kind[j])],
                int(self.v2x_sender[j]),
                self.v2x_recv[self.v2x_recv_start[j] : self.v2x_recv_start[j + 1]].tolist(),
                int(self.v2x_bytes[j]),
            ]
            for j in range(j0, j1)
        ]
        return {
            "from_s": round(k0 * self.dt_s, 6),
            "to_s": round(max(k0, k1) * self.dt_s, 6),
            "end_s": self.end_s,
            "dt_s": self.dt_s,
            "columns": VEHICLE_COLUMNS,
            "v2x_columns": V2X_COLUMNS,
            "frames": frames,
            "v2x": v2x,
        }

    def series(self, points: int = 400) -> dict:
        """The charts' figures over the run: throughput and ideal so far, average delay of the
        vehicles exited so far, V2X messages and bytes per arrived vehicle, vehicles on the road."""
        step = max(1.0, math.ceil(self.end_s / points))
        t = np.arange(0.0, self.end_s + step, step)
        t[-1] = min(t[-1], self.end_s)
        in_window = np.minimum(t, self.duration_s)
        arrived = np.searchsorted(np.sort(self.veh_arrival_s), t, side="right")
        ideal = np.searchsorted(np.sort(self.veh_arrival_s + self.veh_free_flow_s), in_window, side="right")
        exit_s = self.veh_exit_s
        done = ~np.isnan(exit_s)
        order = np.argsort(exit_s[done])
        ex = exit_s[done][order]
        delays = (exit_s - self.veh_arrival_s - self.veh_free_flow_s)[done][order]
        cum = np.concatenate([[0.0], np.cumsum(delays)])
        n_exit = np.searchsorted(ex, t, side="right")
        throughput = np.searchsorted(ex, in_window, side="right")
        avg_delay = [round(float(cum[k] / k), 3) if k else None for k in n_exit]
        v_ord = np.searchsorted(self.v2x_tick, np.floor(t / self.dt_s + 1e-9), side="right")
        cum_bytes = np.concatenate([[0], np.cumsum(self.v2x_bytes)])
        on_road = np.searchsorted(self.tick, np.floor(t / self.dt_s + 1e-9), side="right") - np.searchsorted(
            self.tick, np.floor(t / self.dt_s + 1e-9), side="left"
        )
        per = np.maximum(arrived, 1)
        return {
            "t_s": np.round(t, 3).tolist(),
            "throughput": throughput.tolist(),
            "ideal": ideal.tolist(),
            "avg_delay_s": avg_delay,
            "v2x_per_vehicle": np.round(v_ord / per, 3).tolist(),
            "v2x_bytes_per_vehicle": np.round(cum_bytes[v_ord] / per, 1).tolist(),
            "on_road": on_road.tolist(),
        }


def _poses(world: World, s: np.ndarray, lane: np.ndarray, mv: np.ndarray) -> tuple[np.ndarray, ...]:
    """Body centres and headings of fronts at ``s`` on each row's path, and each path's speed limit."""
    x, y, h, limit = (np.empty(len(s)) for _ in range(4))
    for la in INBOUND_LANES:
        for mi, m in enumerate(MOVEMENTS):
            idx = np.flatnonzero((lane == la) & (mv == mi))
            if len(idx):
                path = world.path(la, m)
                x[idx], y[idx], h[idx] = path.body_pose(s[idx])
                limit[idx] = path.speed_limit_mps
    return x, y, h, limit


@lru_cache(maxsize=4)
def _world(params: ModelParams) -> World:
    return World(params)


def decode(blob: bytes, config: RunConfig) -> Replay:
    doc = msgpack.unpackb(zlib.decompress(blob), raw=False)
    if doc.get("format") != FORMAT:
        raise NoReplay(f"replay format {doc.get('format')!r} is not {FORMAT!r}")
    tick = np.cumsum(_arr(doc["tick"], "i4"))
    vid = np.cumsum(_arr(doc["vid"], "i4"))
    s = np.cumsum(_arr(doc["s_mm"], "i4")) / 1000.0
    speed = _arr(doc["v_cm"], "i2") / 100.0
    accel = _arr(doc["a_cm"], "i2") / 100.0
    order = np.lexsort((vid, tick))
    tick, vid, s, speed, accel = tick[order], vid[order], s[order], speed[order], accel[order]
    world = _world(config.model)
    veh_id = _arr(doc["veh_id"], "i4")
    veh_lane = _arr(doc["veh_lane"], "u1")
    veh_mv = doc["veh_mv"]
    arrival = _arr(doc["veh_arrival_s"], "f8")
    veh_ff = np.array([world.path(int(la), m).free_flow_s for la, m in zip(veh_lane, veh_mv)], dtype=float)
    pos = np.clip(np.searchsorted(veh_id, vid), 0, max(len(veh_id) - 1, 0))  # each row's vehicle
    lane = veh_lane[pos] if len(veh_id) else np.zeros(len(vid), dtype=np.int64)
    mv = np.array([MOVEMENTS.index(m) for m in veh_mv], dtype=np.int64)[pos] if len(veh_id) else lane * 0
    x, y, h, limit = _poses(world, s, lane, mv)
    delay = tick * config.model.dt_s - arrival[pos] - s / limit if len(veh_id) else np.zeros(len(s))
    nrecv = _arr(doc["v2x_nrecv"], "i4")
    v_tick = np.cumsum(_arr(doc["v2x_tick"], "i4"))
    v_order = np.argsort(v_tick, kind="stable")
    recv = _arr(doc["v2x_recv"], "i4")
    start = np.concatenate([[0], np.cumsum(nrecv)])
    # the receivers in tick order: regroup them with the messages
    recv_sorted = np.concatenate([recv[start[j] : start[j + 1]] for j in v_order]) if len(v_order) else recv
    return Replay(
        dt_s=doc["dt_s"],
        end_tick=doc["end_tick"],
        duration_s=config.duration_s,
        tick=tick,
        vid=vid,
        x=x,
        y=y,
        heading=h,
        speed=speed,
        accel=accel,
        s=s,
        lane=lane,
        movement=mv,
        delay=delay,
        veh_id=veh_id,
        veh_lane=veh_lane,
        veh_mv=veh_mv,
        veh_arrival_s=arrival,
        veh_exit_s=_arr(doc["veh_exit_s"], "f8"),
        veh_free_flow_s=veh_ff,
        v2x_kept=doc["v2x_kept"],
        v2x_kinds=doc["v2x_kinds"],
        v2x_tick=v_tick[v_order],
        v2x_kind=_arr(doc["v2x_kind"], "u1")[v_order],
        v2x_sender=_arr(doc["v2x_sender"], "i4")[v_order],
        v2x_recv_start=np.concatenate([[0], np.cumsum(nrecv[v_order])]),
        v2x_recv=recv_sorted,
        v2x_bytes=_arr(doc["v2x_bytes"], "i4")[v_order],
    )


# --- the junction to scale ----------------------------------------------------------------------
@lru_cache(maxsize=4)
def geometry(params: ModelParams) -> dict:
    """What the page draws of the junction: sizes, the twelve paths' centrelines near the junction,
    the conflict points, and the conflict zones as a grid of how many conflicting pairs of
    movements can overlap there (from the footprints, ``shared.model.conflicts``)."""
    world = _world(params)
    p = params
    paths = {}
    for (lane, mv), path in world.paths.items():
        s = np.arange(path.s_entry - 12.0, path.s_exit + 12.0 + 1e-9, 0.5)
        x, y, _ = path.pose(s)
        paths[f"{lane}{mv}"] = np.round(np.stack([x, y], axis=1), 3).tolist()
    table = conflict_table(params)
    half, cell = 9.0, 0.25
    n = int(2 * half / cell)
    centres = -half + cell * (np.arange(n) + 0.5)
    gx, gy = np.meshgrid(centres, centres)  # row: y, column: x
    px, py = gx.ravel(), gy.ravel()
    counts = np.zeros(n * n, dtype=np.int64)
    hl, hw = p.vehicle_length_m / 2, p.vehicle_width_m / 2

    def swept(key, interval) -> np.ndarray:
        path = world.path(*key)
        s = np.arange(interval[0], interval[1] + 1e-9, 0.1)
        cx, cy, ch = path.body_pose(s)
        mask = np.zeros(n * n, dtype=bool)
        for x0, y0, h0 in zip(cx, cy, ch):
            dx, dy = px - x0, py - y0
            c, sn = math.cos(h0), math.sin(h0)
            mask |= (np.abs(dx * c + dy * sn) <= hl) & (np.abs(-dx * sn + dy * c) <= hw)
        return mask

    points = []
    for (a, b), c in table.items():
        if a < b:
            counts += swept(a, c.a_interval) & swept(b, c.b_interval)
            points.append({"a": f"{a[0]}{a[1]}", "b": f"{b[0]}{b[1]}", "kind": c.kind, "xy": list(c.point_xy)})
    return {
        "lane_width_m": p.lane_width_m,
        "junction_half_m": p.junction_half_m,
        "spawn_distance_m": p.spawn_distance_m,
        "exit_distance_m": p.exit_distance_m,
        "vehicle_length_m": p.vehicle_length_m,
        "vehicle_width_m": p.vehicle_width_m,
        "dt_s": p.dt_s,
        "paths": paths,
        "conflict_points": points,
        "conflict_grid": {"origin": [-half, -half], "cell_m": cell, "n": n, "counts": counts.tolist()},
    }
