"""What a vehicle's sensors see at the start of a tick (SPEC §6.1: position and speed).

A :class:`Perception` is built from the sensing frames of the previous tick. It exposes only what
sensors can observe — where each vehicle is on the road (inbound lane and distance to the stop
line, inside the junction, or on an outbound lane), its speed, and whether it has been standing at
its stop line and since when — never a vehicle's intention: its :class:`Sensed` records have no
movement. Strategies that know intentions learn them from V2X messages.

Internally it is built from the ground truth (:class:`~shared.model.records.VehicleRecord`, which
has the movement) and uses the movement to place each body: where its front is, whether its body
is in the junction, which vehicle leads which (:meth:`Perception.leader`), how far it is from
leaving the model. That is what position and heading sensing gives; nothing of the movement is
exposed beyond it. Building it is pure; one instance serves every agent of a process for a tick,
since all of them see the same world.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from itertools import islice
from typing import Final, NamedTuple

from shared.model.geometry import LANE_SLOTS, Path, World
from shared.model.records import VehicleRecord

_new_tuple: Final = tuple.__new__  # a NamedTuple from its fields' tuple, without its Python-level __new__


def by_id(records: list[VehicleRecord]) -> list[VehicleRecord]:
    """``sorted(records, key=vehicle_id)``, stable, for records that come as a few runs in id order
    (one per agent process's frame): the runs are merged pairwise, comparing ids natively, where a
    sort calls its key once per record. Returns ``records`` itself when it is in order already."""
    runs: list[list[VehicleRecord]] = []
    start = 0
    for i in range(1, len(records)):
        if records[i].vehicle_id < records[i - 1].vehicle_id:
            runs.append(records[start:i])
            start = i
    if not runs:
        return records
    runs.append(records[start:])
    while len(runs) > 1:
        merged: list[list[VehicleRecord]] = []
        for k in range(0, len(runs) - 1, 2):
            merged.append(_merge(runs[k], runs[k + 1]))
        if len(runs) % 2:
            merged.append(runs[-1])
        runs = merged
    return runs[0]


def _merge(a: list[VehicleRecord], b: list[VehicleRecord]) -> list[VehicleRecord]:
    """Two lists in id order as one, ``a``'s record first on a tie (a stable sort's order)."""
    out: list[VehicleRecord] = []
    i = j = 0
    na, nb = len(a), len(b)
    while i < na and j < nb:
        if b[j].vehicle_id < a[i].vehicle_id:
            out.append(b[j])
            j += 1
        else:
            out.append(a[i])
            i += 1
    if i < na:
        out.extend(a[i:])
    if j < nb:
        out.extend(b[j:])
    return out


def _first_beyond(fronts: list[float], s: float) -> int:
    """``bisect.bisect_right(fronts, s)``: the index of the first of the sorted ``fronts`` (m)
    beyond ``s`` (m), by the same bisection, compiled (no call into the interpreter for the few
    fronts of a lane)."""
    lo, hi = 0, len(fronts)
    while lo < hi:
        mid = (lo + hi) // 2
        if s < fronts[mid]:
            hi = mid
        else:
            lo = mid + 1
    return lo


def _first_beyond_record(records: list[VehicleRecord], s: float) -> int:
    """:func:`_first_beyond` over the records' fronts (``s_m``, m), read in place."""
    lo, hi = 0, len(records)
    while lo < hi:
        mid = (lo + hi) // 2
        if s < records[mid].s_m:
            hi = mid
        else:
            lo = mid + 1
    return lo


def _lane_key(r: VehicleRecord) -> tuple[float, float, int, str]:
    """The order of a lane's records: by front, then speed, id and movement (m, m/s)."""
    return (r.s_m, r.speed_mps, r.vehicle_id, r.movement)


def _in_lane_order(records: list[VehicleRecord]) -> bool:
    """Whether ``records`` are in :func:`_lane_key` order already (compared natively, the key
    tuples built only for equal fronts). Fronts are finite (decoded records are checked)."""
    for i in range(1, len(records)):
        a, b = records[i - 1].s_m, records[i].s_m
        if a < b:
            continue
        if a > b or _lane_key(records[i - 1]) > _lane_key(records[i]):
            return False
    return True


def _body_in_junction(path: Path, s: float) -> bool:
    """Whether the body of a vehicle on ``path`` with its front at ``s`` (m) overlaps the
    junction square (by more than 1 nm at its entry)."""
    lo, hi = path.junction_span  # world.junction_occupancy(lane, mv)
    return lo + 1e-9 < s < hi


class Sensed:
    """One vehicle as the sensors see it at the start of a tick: no intention.

    A plain class compiled by mypyc, not a NamedTuple: a strategy that reads the perception's
    records has one built per vehicle-tick, in about a tenth of a NamedTuple's instructions.
    Immutable by convention; ``==`` compares every field.
    """

    __slots__ = ("vehicle_id", "lane_in", "s_m", "speed_mps", "stopped_since_s", "past_line", "in_junction")

    def __init__(
        self,
        vehicle_id: int,
        lane_in: int,
        s_m: float,
        speed_mps: float,
        stopped_since_s: float | None,
        past_line: bool,
        in_junction: bool,
    ) -> None:
        self.vehicle_id = vehicle_id
        self.lane_in = lane_in  # the inbound lane it came from (its place on the road tells)
        self.s_m = s_m  # front-bumper arc length along the road it is on
        self.speed_mps = speed_mps
        self.stopped_since_s = stopped_since_s  # standing still since (anywhere), None if moving
        self.past_line = past_line  # its front has crossed its stop line (by more than 1 nm)
        self.in_junction = in_junction  # its body overlaps the junction square

    def _fields(self) -> tuple[int, int, float, float, float | None, bool, bool]:
        return (
            self.vehicle_id,
            self.lane_in,
            self.s_m,
            self.speed_mps,
            self.stopped_since_s,
            self.past_line,
            self.in_junction,
        )

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Sensed) and self._fields() == other._fields()

    def __hash__(self) -> int:
        return hash(self._fields())

    def __repr__(self) -> str:
        return (
            f"Sensed(vehicle_id={self.vehicle_id!r}, lane_in={self.lane_in!r}, s_m={self.s_m!r}, "
            f"speed_mps={self.speed_mps!r}, stopped_since_s={self.stopped_since_s!r}, "
            f"past_line={self.past_line!r}, in_junction={self.in_junction!r})"
        )


class LaneHead(NamedTuple):
    """The first vehicle of an inbound lane whose front has not crossed the stop line."""

    vehicle_id: int
    lane_in: int
    distance_m: float  # front bumper to stop line
    speed_mps: float
    stopped_since_s: float | None  # standing still since (anywhere)
    committed: bool  # cannot stop before the line even braking at b_max
    in_control_zone: bool


class Perception:
    def __init__(self, records: Iterable[VehicleRecord], world: World):
        p = world.params
        self.world = world
        self.length = p.vehicle_length_m
        self.junction_half = p.junction_half_m
        #: the ground truth, in vehicle id order (never exposed); ``records`` (the Sensed) and the
        #: paths ``leaving`` reads are derived from it the first time they are read (RSS reads
        #: neither: a tuple and a dictionary entry per vehicle-tick saved)
        self._truth: list[VehicleRecord] = by_id(list(records))
        self._records: dict[int, Sensed] | None = None
        self._paths: dict[int, Path] | None = None  # the ground truth's by id, to place bodies
        truth_paths: list[Path] = []  # the path of each record of the ground truth, in its order
        #: by inbound lane, the records of its vehicles not yet wholly on their outbound lane
        by_lane: list[list[VehicleRecord]] = [[] for _ in range(LANE_SLOTS)]
        outbound: list[list[tuple[float, float, int]]] = [[] for _ in range(LANE_SLOTS)]  # by outbound lane
        occupants: list[int] = []
        heads: dict[int, LaneHead] = {}
        ahead: dict[int, tuple[float, int, float, float | None, float]] = {}
        cz_start = p.spawn_distance_m - p.control_zone_radius_m
        lane_paths, length = world.lane_paths, self.length
        for r in self._truth:
            vid, lane, mv, s, v, stopped = r.vehicle_id, r.lane_in, r.movement, r.s_m, r.speed_mps, r.stopped_since_s
            path = lane_paths[lane][mv]
            truth_paths.append(path)
            if s < path.s_exit + length:  # not yet wholly on its outbound lane
                by_lane[lane].append(r)
            if s >= path.s_exit:  # front on the outbound lane
                outbound[path.lane_out].append((path.outbound_coordinate(s), v, vid))
            if _body_in_junction(path, s):
                occupants.append(vid)
            if s <= path.s_entry + 1e-9:
                head = ahead.get(lane)  # (distance, id, speed, stopped, s) of the lane's head so far
                if head is None or s > path.s_entry - head[0]:
                    ahead[lane] = (max(0.0, path.s_entry - s), vid, v, stopped, s)
        two_b = 2 * p.brake_max_mps2  # m/s²
        for lane, (dist, vid, v, stopped, s) in ahead.items():  # the LaneHeads, built once each
            committed = v**2 / two_b > dist + 1e-9
            heads[lane] = _new_tuple(LaneHead, (vid, lane, dist, v, stopped, committed, s >= cz_start))  # LaneHead(...)
        for inbound in by_lane:
            if len(inbound) > 1:
                # in id order a lane's vehicles come front first, mostly: reversed, they are in
                # order already, and no key is built (a turn taken slower than a follower's
                # straight can swap two: then they are sorted)
                inbound.reverse()
                if not _in_lane_order(inbound):
                    inbound.sort(key=_lane_key)
        for leaving in outbound:
            if len(leaving) > 1:
                leaving.sort()
        self._truth_paths = truth_paths
        self._by_lane = by_lane
        self._outbound = outbound
        #: the fronts of each outbound lane's list, in its order: a bisection on floats finds where a
        #: front at s falls exactly as one on the entries' tuples (s, +inf, ...) does, at a fraction of it
        self._outbound_fronts: list[list[float]] = [[e[0] for e in lst] for lst in outbound]
        self.junction_occupants: tuple[int, ...] = tuple(occupants)
        self.lane_heads: dict[int, LaneHead] = heads

    @property
    def records(self) -> dict[int, Sensed]:
        """Every vehicle on the road as the sensors see it, by vehicle id (in id order)."""
        records = self._records
        if records is None:
            records = {}
            truth, paths = self._truth, self._truth_paths
            for i in range(len(truth)):
                r, path = truth[i], paths[i]
                vid, lane, s = r.vehicle_id, r.lane_in, r.s_m
                past = s > path.s_entry + 1e-9
                records[vid] = Sensed(vid, lane, s, r.speed_mps, r.stopped_since_s, past, _body_in_junction(path, s))
            self._records = records
        return records

    def leaving(self, vehicle_id: int, within_m: float) -> bool:
        """Whether vehicle ``vehicle_id``'s front is within ``within_m`` of its exit from the model
        (its position on its outbound road tells)."""
        paths = self._paths
        if paths is None:
            truth = self._truth
            paths = self._paths = {truth[i].vehicle_id: path for i, path in enumerate(self._truth_paths)}
        return self.records[vehicle_id].s_m >= paths[vehicle_id].length - within_m

    def _ahead(self, lane_in: int, s: float) -> Iterator[VehicleRecord]:
        """The vehicles of inbound lane ``lane_in`` with fronts beyond ``s``, nearest first (an
        iterator over the lane's list: callers stop at the first that answers them)."""
        lst = self._by_lane[lane_in]
        return islice(lst, _first_beyond_record(lst, s), None)

    def blocked(self, lane_in: int, s: float, within_m: float, standing_mps: float) -> bool:
        """Whether a standing vehicle of the same inbound lane is within ``within_m`` ahead of a
        front at ``s`` (rear to front), whatever its movement."""
        for r in self._ahead(lane_in, s):
            if r.s_m - self.length - s > within_m:
                return False
            if r.speed_mps <= standing_mps:
                return True
        return False

    def leader(self, lane_in: int, movement: str, s: float) -> tuple[float, float, int] | None:
        """Nearest vehicle ahead on the path (lane_in, movement) of a front bumper at ``s``.

        Returns (leader's front in this path's arc length, its speed, its id). Candidates are the
        vehicles of the same inbound lane whose bodies can still touch this path — the whole way
        for the same movement, until its turn has carried it clear (``World.divergence``, from the
        footprints) for another — measured along the shared arc length, and the vehicles whose
        front is on this path's outbound lane, measured along that lane. A sensor sees both from
        positions and headings alone.
        """
        return self.leader_on(self.world.lane_paths[lane_in][movement], s)

    def leader_on(self, path: Path, s: float) -> tuple[float, float, int] | None:
        """:meth:`leader` on ``path`` (a path of this perception's world), found without looking
        the path up."""
        lane_in = path.lane_in
        best = None
        lst = self._by_lane[lane_in]
        divergence = path.divergence_from  # World.divergence(lane_in, ahead, path.movement)
        for i in range(_first_beyond_record(lst, s), len(lst)):  # _ahead, inline
            r = lst[i]
            s_a = r.s_m
            if s_a < divergence[r.movement]:
                best = (s_a, r.speed_mps, r.vehicle_id)  # its body can still touch my path
                break
        out = self._outbound[path.lane_out]
        if out:
            jh, s_exit = self.junction_half, path.s_exit
            u = jh + (s - s_exit)  # path.outbound_coordinate(s)
            j = _first_beyond(self._outbound_fronts[path.lane_out], u)
            if j < len(out):
                cand_s = s_exit + (out[j][0] - jh)  # path.s_at_outbound_coordinate
                if best is None or cand_s < best[0]:
                    best = (cand_s, out[j][1], out[j][2])
        return best
