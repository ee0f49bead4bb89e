"""SUMO's vehicles in rowsim's terms: arc length on rowsim's path, junction entry, exit, trace.

Every FCD timestep is turned into the ``VehicleRecord`` list rowsim's recorder would hold at that
tick (front-bumper arc length s on the vehicle's rowsim path, speed, realised acceleration), which
rowsim's own ``SafetyChecker`` checks, and optionally into ``trace.csv`` rows (body-centre pose on
rowsim's path, as ``shared.results.outputs.write_trace`` writes them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

from shared.model.conflicts import conflict_table
from shared.model.demand import Arrival
from shared.model.geometry import World
from shared.model.params import ModelParams
from shared.model.records import VehicleRecord
from shared.results.metrics import VehicleRow
from shared.results.safety import SafetyChecker

from .network import Network
from .outputs import FcdVehicle, TripInfo


class TraceRow(NamedTuple):
    """One ``trace.csv`` row: body centre (m), heading (rad, counter-clockwise from +x), speed
    (m/s) and realised acceleration (m/s²) of one vehicle at the end of the tick ending at ``t_s``."""

    t_s: float
    vehicle_id: int
    x_m: float
    y_m: float
    heading_rad: float
    speed_mps: float
    accel_mps2: float


def conflict_kind(a: Arrival, b: Arrival, params: ModelParams) -> str:
    """The kind rowsim's conflict table (``shared.model.conflicts``, SPEC §2) gives two vehicles'
    movements: ``cross``, ``merge`` (same outbound lane) or ``near`` (bodies can touch though
    the centrelines never meet); ``same_lane`` for one inbound lane; ``none`` if not in the table."""
    if a.lane_in == b.lane_in:
        return "same_lane"
    c = conflict_table(params).get(((a.lane_in, a.movement), (b.lane_in, b.movement)))
    return "none" if c is None else c.kind


def is_opposing_left(a: Arrival, b: Arrival) -> bool:
    """Left turners from opposite branches (1 and 5, or 3 and 7)."""
    return a.movement == b.movement == "L" and (a.lane_in - b.lane_in) % 8 == 4


@dataclass
class PairCountingChecker(SafetyChecker):
    """rowsim's checker, also keeping every distinct pair of vehicles whose footprints overlapped
    and the first time they did (``overlap_pairs``: (id, id) → s)."""

    overlap_pairs: dict[tuple[int, int], float] = field(default_factory=dict)

    def _flag(self, t: float, kind: str, vehicles: tuple[int, ...], detail: str, lanes: tuple[int, ...] = ()) -> None:
        super()._flag(t, kind, vehicles, detail, lanes)
        if kind == "collision":
            self.overlap_pairs.setdefault((min(vehicles), max(vehicles)), t)


@dataclass
class _Track:
    t_s: float
    s_m: float
    speed_mps: float
    enter_junction_s: float | None = None
    stopped_since_s: float | None = None


@dataclass
class Converter:
    """Consumes FCD timesteps in order (:meth:`step`), checks them, and builds the vehicle rows.

    ``world`` is the geometry SUMO drove (the run's junction size); ``reference`` is the world
    whose path lengths and free-flow times define delay (by default the same; SPEC's 6 m
    junction when asked, see ``run_sumo``'s ``delay_params``).
    """

    network: Network
    arrivals: dict[int, Arrival]
    world: World
    reference: World
    dt_s: float
    keep_trace: bool = False
    checker: PairCountingChecker = field(init=False)
    trace: list[TraceRow] = field(default_factory=list)
    max_mapping_error_m: float = 0.0  # largest distance between SUMO's front point and rowsim's (m)
    last_busy_s: float = 0.0  # last timestep with a vehicle on the road (s)
    _tracks: dict[int, _Track] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.checker = PairCountingChecker(self.world)

    def step(self, t_s: float, vehicles: list[FcdVehicle]) -> list[VehicleRecord]:
        """Map one timestep onto rowsim's paths, check it, and return its records."""
        p = self.world.params
        records: list[VehicleRecord] = []
        for v in vehicles:
            a = self.arrivals[v.vehicle_id]
            path = self.world.path(a.lane_in, a.movement)
            s = self.network.s_of(a.lane_in, a.movement, v.lane, v.pos_m)
            fx, fy, _ = path.pose_at(s)
            err = math.hypot(fx - v.x_m, fy - v.y_m)
            if err > self.max_mapping_error_m:
                self.max_mapping_error_m = err
            tr = self._tracks.get(v.vehicle_id)
            accel = v.accel_mps2 if tr is None else (v.speed_mps - tr.speed_mps) / self.dt_s
            if tr is None:
                tr = self._tracks[v.vehicle_id] = _Track(t_s, s, v.speed_mps)
            elif tr.enter_junction_s is None and s >= path.s_entry > tr.s_m:
                tr.enter_junction_s = tr.t_s + (t_s - tr.t_s) * (path.s_entry - tr.s_m) / (s - tr.s_m)
            if tr.enter_junction_s is None and s >= path.s_entry:
                tr.enter_junction_s = t_s
            if v.speed_mps <= p.stopped_speed_mps:
                if tr.stopped_since_s is None:
                    tr.stopped_since_s = t_s
            else:
                tr.stopped_since_s = None
            tr.t_s, tr.s_m, tr.speed_mps = t_s, s, v.speed_mps
            records.append(
                VehicleRecord(v.vehicle_id, a.lane_in, a.movement, s, v.speed_mps, accel, tr.stopped_since_s)
            )
            if self.keep_trace:
                x, y, h = path.pose_at(s - p.vehicle_length_m / 2)
                self.trace.append(TraceRow(t_s, v.vehicle_id, x, y, h, v.speed_mps, accel))
        if records:
            self.last_busy_s = t_s
            self.checker.check(t_s, records)
        return records

    def overlaps_by_kind(self) -> dict[str, int]:
        """Distinct overlapping pairs by :func:`conflict_kind`, ``opposing_left`` (a subset), and by
        movement pair such as ``"1L+5L"`` (inbound lane and movement of each, sorted)."""
        kinds: dict[str, int] = {}
        for i, j in self.checker.overlap_pairs:
            a, b = self.arrivals[i], self.arrivals[j]
            keys = [conflict_kind(a, b, self.world.params)]
            keys += ["opposing_left"] if is_opposing_left(a, b) else []
            keys += ["+".join(sorted((f"{a.lane_in}{a.movement}", f"{b.lane_in}{b.movement}")))]
            for key in keys:
                kinds[key] = kinds.get(key, 0) + 1
        return dict(sorted(kinds.items()))

    def exit_time(self, vehicle_id: int, trip: TripInfo | None) -> float | None:
        """When the front reached the exit point (s), interpolated from SUMO's arrival step.

        SUMO removes a vehicle in the step its front comes within 0.1 m (its position epsilon) of
        the end of the outbound edge, the exit point. The distance covered in that step is the
        trapezoid of the last recorded speed and the arrival speed (ballistic update): the exit is
        placed linearly inside the step, or, for the few centimetres SUMO did not drive, after it
        at the arrival speed.
        """
        if trip is None or trip.arrival_s is None:
            return None
        tr = self._tracks.get(vehicle_id)
        if tr is None:
            return trip.arrival_s
        a = self.arrivals[vehicle_id]
        remaining = self.world.path(a.lane_in, a.movement).length - tr.s_m
        v_arr = trip.arrival_speed_mps or 0.0
        dt = trip.arrival_s - tr.t_s
        d = (tr.speed_mps + v_arr) / 2 * dt
        if dt <= 0 or d <= 0:
            return trip.arrival_s
        if remaining <= d:
            return tr.t_s + dt * max(0.0, remaining) / d
        return trip.arrival_s + (remaining - d) / v_arr if v_arr > 0 else trip.arrival_s

    def vehicle_rows(self, trips: dict[int, TripInfo]) -> list[VehicleRow]:
        """One row per arrival: rowsim's path length and free-flow time (``reference``), SUMO's
        insertion, junction entry and exit times; delay follows from ``VehicleRow.delay_s``."""
        rows = []
        for vid, a in sorted(self.arrivals.items()):
            trip, tr = trips.get(vid), self._tracks.get(vid)
            enter_s = tr.enter_junction_s if tr else None
            rows.append(_row(vid, a, trip, self.reference, self.exit_time(vid, trip), enter_s))
        return rows


def trip_rows(arrivals: dict[int, Arrival], trips: dict[int, TripInfo], reference: World) -> list[VehicleRow]:
    """One row per arrival from SUMO's tripinfo alone (a run without FCD): rowsim's path length and
    free-flow time (``reference``), SUMO's insertion, and as exit SUMO's arrival step — the step in
    which the front came within 0.1 m of the exit point, so within one step (0.1 s) of the exit
    :meth:`Converter.exit_time` places from the trace. No junction entry (it needs the trace)."""
    rows = []
    for vid, a in sorted(arrivals.items()):
        trip = trips.get(vid)
        rows.append(_row(vid, a, trip, reference, trip.arrival_s if trip else None, None))
    return rows


def _row(
    vid: int, a: Arrival, trip: TripInfo | None, reference: World, exit_s: float | None, enter_s: float | None
) -> VehicleRow:
    """A SUMO vehicle's row: rowsim's path length and free-flow time, SUMO's insertion, the exit
    and junction entry (s) as the caller read them."""
    ref = reference.path(a.lane_in, a.movement)
    return VehicleRow(
        vehicle_id=vid,
        lane_in=a.lane_in,
        movement=a.movement,
        arrival_s=a.arrival_s,
        path_length_m=ref.length,
        free_flow_s=ref.free_flow_s,
        insert_s=trip.depart_s if trip else None,
        exit_s=exit_s,
        enter_junction_s=enter_s,
        note="sumo",
    )
