"""The safety invariant of SPEC §8, checked from the recorded states alone.

The checker trusts no strategy and no agent: it recomputes every footprint from the geometry,
compares consecutive ticks of each vehicle itself, and reports every violation it finds. It checks,
at every tick:

* no two footprints overlap (separating-axis test on the rectangles of SPEC §1, for every pair
  whose centres are closer than the rectangles' diagonal; where the geometry keeps bodies wholly on
  different lanes apart, :func:`lanes_keep_bodies_apart`, only the pairs that can touch:
  :func:`lane_close_pairs`);
* speeds in [0, v_lim], realised accelerations (v' - v)/dt in [-b_max, a_max], and no
  movement that no acceleration in those bounds could produce (reversing, or more distance than
  the trapezoid of the two speeds);
* car-following gaps on every inbound and outbound lane of at least g0.

For a reference run (the overpass floor: movements cross on bridges) overlaps and gaps between
vehicles of different inbound lanes are expected: with ``cross_lane_expected`` they are counted
apart (``cross_lane`` in the verdict) and do not make the run unsafe; everything else still does.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from typing import Final

import numpy as np
from mypy_extensions import mypyc_attr

from shared.model.geometry import LANE_SLOTS, Corners, World, body_corners, corners_overlap
from shared.model.records import VehicleRecord

TOL: Final = 1e-6  # numerical slack on bounds (m, m/s, m/s²)


@dataclass(frozen=True)
class Violation:
    t_s: float
    kind: str  # "collision" | "speed" | "accel" | "motion" | "gap"
    vehicles: tuple[int, ...]
    detail: str

    def to_dict(self) -> dict:
        return {"t_s": round(self.t_s, 6), "kind": self.kind, "vehicles": list(self.vehicles), "detail": self.detail}


def _increasing_ids(records: list[VehicleRecord]) -> bool:
    """Whether the records' vehicle ids are strictly increasing."""
    for i in range(1, len(records)):
        if records[i].vehicle_id <= records[i - 1].vehicle_id:
            return False
    return True


#: the least clearance (m) between the strips of two lanes that :func:`lanes_keep_bodies_apart`
#: counts on: far more than any rounding of the footprints, and more than the overlap slack TOL
LANE_CLEARANCE_M: Final = 1e-3
#: slack on the reach along a lane (m): two centres on one lane's line, further apart along it
#: than the reach and this, are further apart than the reach whatever the rounding of their poses
_ALONG_SLACK_M: Final = 1e-6


def lanes_keep_bodies_apart(lane_width_m: float, vehicle_width_m: float, junction_half_m: float) -> bool:
    """Whether two bodies wholly on different lanes (inbound or outbound, any arms) are always
    at least :data:`LANE_CLEARANCE_M` apart, so that their footprints cannot overlap.

    In the geometry of SPEC §1 the junction square ``|x|, |y| <= h`` is as wide as the two lanes
    of a road (``h`` = the lane width, as the turns' tangent arcs then meet every lane's line at
    the square's edge). Every lane is a straight along an arm, its line ``c = h / 2`` off the
    road's axis, and a body wholly on it lies within ``w / 2`` of that line and beyond the square.
    The inbound and outbound lanes of one arm are then ``2c - w`` apart; a lane of one arm and one
    of the next arm ``h - (c + w / 2) = c - w / 2`` apart (the first beyond ``|y| = h``, the second
    within ``|y| <= c + w / 2``); opposite arms ``2h``. Any other geometry: False (every pair is
    tested). ``tests/unit/test_safety.py`` checks it on the footprints of the paths themselves."""
    if abs(junction_half_m - lane_width_m) > 1e-9:
        return False
    # the nearer of the two, c - w / 2, bounds both
    return lane_width_m / 2 - vehicle_width_m / 2 >= LANE_CLEARANCE_M


def lane_close_pairs(
    on_lane: list[list[tuple[float, int, int, int]]],
    met: list[int],
    free: list[int],
    xs: list[float],
    ys: list[float],
    reach: float,
) -> list[tuple[int, int]]:
    """The pairs of :func:`close_pairs` that can overlap where :func:`lanes_keep_bodies_apart`
    holds: index pairs (i, j), i < j, row-major, closer than ``reach`` (by the same operations),
    of two vehicles on one lane, or with one of them wholly on no lane (``free``: in the junction).
    Two bodies wholly on different lanes are left out: they cannot touch.

    ``on_lane`` holds, by lane, the sorted (coordinate along the lane of the front (m), id,
    inbound lane, index) of the vehicles wholly on it (``met``: the lanes that have any). Their
    centres are on the lane's line, so two of them further apart along it than the reach (and a
    slack for rounding) are not closer than it."""
    r2 = reach * reach
    near = reach + _ALONG_SLACK_M
    pairs: list[tuple[int, int]] = []
    for lane in met:
        lst = on_lane[lane]
        m = len(lst)
        for a in range(m - 1):
            ua, ia = lst[a][0], lst[a][3]
            xa, ya = xs[ia], ys[ia]
            for b in range(a + 1, m):
                if lst[b][0] - ua >= near:
                    break
                jb = lst[b][3]
                dx, dy = xa - xs[jb], ya - ys[jb]
                if dx * dx + dy * dy < r2:
                    pairs.append((ia, jb) if ia < jb else (jb, ia))
    if free:
        n = len(xs)
        is_free = [False] * n
        for f in free:
            is_free[f] = True
        for f in free:  # against every other vehicle; two free ones once (from the lower index)
            xf, yf = xs[f], ys[f]
            for j in range(n):
                if j == f or (is_free[j] and j < f):
                    continue
                dx, dy = xf - xs[j], yf - ys[j]
                if dx * dx + dy * dy < r2:
                    pairs.append((f, j) if f < j else (j, f))
    pairs.sort()
    return pairs


#: fewer points than this are tested pair by pair: cheaper than sorting them for the sweeps
ALL_PAIRS_BELOW: Final = 24


def close_pairs(xs: list[float], ys: list[float], reach: float) -> list[tuple[int, int]]:
    """Index pairs (i, j), i < j, in row-major order, of the points closer than ``reach`` (m):
    those with ``(x_i - x_j)² + (y_i - y_j)² < reach²``, computed with exactly these operations
    (the distance matrix's pairs, without the matrix; a difference's square is the same float
    whichever way it is taken, since ``a - b`` is exactly ``-(b - a)``, and a sum the same in
    either order). Coordinates are finite, about the junction's centre.

    Farther than ``reach`` in x or in y, the squared distance cannot be below ``reach²``, whatever
    the rounding (squaring and adding are monotonic): such pairs are passed over. Below
    :data:`ALL_PAIRS_BELOW` points, every other pair is tested, in row-major order. Otherwise the
    points of the north and south arms (farther from the centre in y than in x) are swept along y,
    those of the east and west arms along x — along its arm a lane's queue is spread, where a
    single sweep along x compared every pair of a north–south road's vehicles, which share their
    x — and each east–west point is tested against the north–south points within ``reach`` of it
    in x.
    """
    n = len(xs)
    r2 = reach * reach
    pairs: list[tuple[int, int]] = []
    if n < ALL_PAIRS_BELOW:
        for i in range(n - 1):
            xi, yi = xs[i], ys[i]
            for j in range(i + 1, n):
                dx = xi - xs[j]
                if -reach < dx < reach:  # farther in x, as in the sweeps: not closer
                    dy = yi - ys[j]
                    if dx * dx + dy * dy < r2:
                        pairs.append((i, j))
        return pairs
    north_south: list[int] = []
    east_west: list[int] = []
    for i in range(n):
        (north_south if abs(xs[i]) < abs(ys[i]) else east_west).append(i)
    _sweep(ys, xs, north_south, reach, r2, pairs)
    _sweep(xs, ys, east_west, reach, r2, pairs)
    if north_south and east_west:
        _between(xs, ys, north_south, east_west, reach, r2, pairs)
    pairs.sort()
    return pairs


def _between(
    xs: list[float],
    ys: list[float],
    north_south: list[int],
    east_west: list[int],
    reach: float,
    r2: float,
    out: list[tuple[int, int]],
) -> None:
    """Append to ``out`` the pairs (i, j), i < j, of a north-south and an east-west point closer
    than ``reach``: each east-west point against the north-south points within ``reach`` in x."""
    by_x = sorted(north_south, key=xs.__getitem__)
    fronts = [xs[i] for i in by_x]
    m = len(by_x)
    for j in east_west:
        xj, yj = xs[j], ys[j]
        # from the first north-south point past xj - 2 reach: those before are farther than the
        # reach in x by a margin no rounding of x_i - x_j can bridge
        lo, hi = 0, m
        start = xj - 2 * reach
        while lo < hi:
            mid = (lo + hi) // 2
            if fronts[mid] <= start:
                lo = mid + 1
            else:
                hi = mid
        for b in range(lo, m):
            dx = fronts[b] - xj  # x_i - x_j, non-decreasing along by_x
            if dx >= reach:
                break
            if dx > -reach:
                i = by_x[b]
                dy = ys[i] - yj
                if dx * dx + dy * dy < r2:
                    out.append((i, j) if i < j else (j, i))


def _sweep(
    along: list[float], across: list[float], points: list[int], reach: float, r2: float, out: list[tuple[int, int]]
) -> None:
    """Append to ``out`` the pairs (i, j), i < j, of ``points`` closer than ``reach``: each point
    compared with those after it, in the order of ``along``, that are within ``reach`` in it."""
    order = sorted(points, key=along.__getitem__)
    keys = [along[i] for i in order]
    m = len(order)
    for a in range(m):
        i = order[a]
        ai, ci = keys[a], across[i]
        for b in range(a + 1, m):
            d = ai - keys[b]
            if -d >= reach:
                break
            j = order[b]
            e = ci - across[j]
            if d * d + e * e < r2:
                out.append((i, j) if i < j else (j, i))


@mypyc_attr(allow_interpreted_subclasses=True)  # compiled (setup.py): rowsim.sumo's checker extends it
@dataclass
class SafetyChecker:
    world: World
    max_listed: int = 50  # violations kept in full; all are counted
    cross_lane_expected: bool = False  # a reference run: pairs of different inbound lanes are counted apart
    cross_lane: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    violations: list[Violation] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    ticks_checked: int = 0
    #: the records of the tick before: as a list when their ids were strictly increasing (as frames
    #: are merged), each vehicle's found by a walk along it; else by id (``_prev_by_id``, not None)
    _prev: list[VehicleRecord] = field(default_factory=list)
    _prev_by_id: dict[int, VehicleRecord] | None = None
    # the parameters every tick reads, as native fields (ModelParams' are looked up by name)
    #: two half-diagonals (m): bodies whose centres are this far apart or more cannot touch
    _reach: float = field(init=False, default=0.0)
    _dt: float = field(init=False, default=0.0)  # tick (s)
    _accel_lo: float = field(init=False, default=0.0)  # -b_max, less the slack (m/s²)
    _accel_hi: float = field(init=False, default=0.0)  # a_max, plus the slack (m/s²)
    _length: float = field(init=False, default=0.0)  # vehicle length (m)
    _width: float = field(init=False, default=0.0)  # vehicle width (m)
    _min_gap: float = field(init=False, default=0.0)  # g0, less the slack (m)
    #: whether bodies wholly on two different lanes can never touch in this geometry (see
    #: :func:`lanes_keep_bodies_apart`): then only the pairs that can are tested for overlap
    _lanes_apart: bool = field(init=False, default=False)

    def __post_init__(self) -> None:
        p = self.world.params
        self._reach = float(np.hypot(p.vehicle_length_m, p.vehicle_width_m))
        self._dt = p.dt_s
        self._accel_lo, self._accel_hi = -p.brake_max_mps2 - TOL, p.accel_max_mps2 + TOL
        self._length, self._width = p.vehicle_length_m, p.vehicle_width_m
        self._min_gap = p.standstill_gap_m - TOL
        self._lanes_apart = lanes_keep_bodies_apart(p.lane_width_m, p.vehicle_width_m, p.junction_half_m)

    @property
    def safe(self) -> bool:
        return not self.counts

    def _flag(self, t: float, kind: str, vehicles: tuple[int, ...], detail: str, lanes: tuple[int, ...] = ()) -> None:
        if self.cross_lane_expected and len(set(lanes)) > 1:
            self.cross_lane[kind] += 1
            return
        self.counts[kind] += 1
        if len(self.violations) < self.max_listed:
            self.violations.append(Violation(t, kind, vehicles, detail))

    # (one pass over the records, kept whole: a call per vehicle-tick would cost more than the lines)
    def check(self, t_s: float, records: list[VehicleRecord]) -> None:
        """Check the states of every vehicle on the road at the end of the tick ending at ``t_s``.

        One pass over the records checks each vehicle's own bounds and gathers what the checks
        between vehicles need (body centres, who is wholly on which lane), each record's path found
        once; violations are flagged in the order: bounds of every vehicle, overlaps, gaps."""
        self.ticks_checked += 1
        ordered = _increasing_ids(records)
        prev, prev_by_id = self._before(ordered)
        j, m, many = 0, len(prev), len(records) > 1
        lane_paths, dt, acc_lo, acc_hi = self.world.lane_paths, self._dt, self._accel_lo, self._accel_hi
        half, length = self._length / 2, self._length
        xs: list[float] = []  # body centres (m) and headings (rad), in the records' order
        ys: list[float] = []
        headings: list[float] = []
        #: by lane (inbound and outbound numbers distinct), (front along it (m), id, inbound lane) of
        #: the vehicles wholly on it; ``met``: the lanes in the order first met
        on_lane: list[list[tuple[float, int, int, int]]] = [[] for _ in range(LANE_SLOTS)]  # (…, index)
        met: list[int] = []
        free: list[int] = []  # the indices of the vehicles wholly on no lane: in the junction
        for r in records:
            vid, lane, mv, s, v = r.vehicle_id, r.lane_in, r.movement, r.s_m, r.speed_mps
            path = lane_paths[lane][mv]
            v_lim = path.speed_limit_mps
            if not (-TOL <= v <= v_lim + TOL):
                self._flag(t_s, "speed", (vid,), f"speed {v:.4f} m/s outside [0, {v_lim}]")
            if prev_by_id is None:  # walk along the tick before
                while j < m and prev[j].vehicle_id < vid:
                    j += 1
                before = prev[j] if j < m and prev[j].vehicle_id == vid else None
            else:
                before = prev_by_id.get(vid)
            if before is not None:
                s0, v0 = before.s_m, before.speed_mps  # a tick before
                acc = (v - v0) / dt
                if not (acc_lo <= acc <= acc_hi):
                    self._flag(t_s, "accel", (vid,), f"acceleration {acc:.4f} m/s² outside bounds")
                ds = s - s0
                if ds < -TOL or ds > (v0 + v) / 2 * dt + TOL:
                    self._flag(t_s, "motion", (vid,), f"moved {ds:.4f} m at speeds {v0:.4f} → {v:.4f}")
            if many:
                x, y, h = path.pose_at(s - half)  # the body's centre, from the geometry alone
                i = len(xs)
                xs.append(x)
                ys.append(y)
                headings.append(h)
                if s <= path.s_entry:  # whole body on the inbound lane
                    on, u = lane, s
                elif s - length >= path.s_exit:  # whole body on the outbound lane
                    on, u = path.lane_out, path.outbound_coordinate(s)
                else:  # on no lane: in the junction
                    free.append(i)
                    continue
                lst = on_lane[on]
                if not lst:
                    met.append(on)
                lst.append((u, vid, lane, i))
        # (listed twice, a vehicle's last record counts)
        self._prev, self._prev_by_id = (records[:], None) if ordered else ([], {r.vehicle_id: r for r in records})
        if many:
            for lane in met:
                if len(on_lane[lane]) > 1:
                    on_lane[lane].sort()
            if self._lanes_apart:
                pairs = lane_close_pairs(on_lane, met, free, xs, ys, self._reach)
            else:
                pairs = close_pairs(xs, ys, self._reach)
            self._check_overlaps(t_s, records, xs, ys, headings, pairs)
            self._check_gaps(t_s, on_lane, met)

    def _before(self, ordered: bool) -> tuple[list[VehicleRecord], dict[int, VehicleRecord] | None]:
        """The records of the tick before: when both ticks' ids are strictly increasing, a list to
        walk along (each vehicle's found without a dictionary built or looked up; the dictionary
        None), else the dictionary by id."""
        prev, by_id = self._prev, self._prev_by_id
        if by_id is None and not ordered:
            by_id = {b.vehicle_id: b for b in prev}
        return prev, by_id

    def _check_overlaps(
        self,
        t_s: float,
        records: list[VehicleRecord],
        xs: list[float],
        ys: list[float],
        headings: list[float],
        pairs: list[tuple[int, int]],
    ) -> None:
        """Footprints that overlap, from the body centres (m) and headings (rad) of ``records``:
        of the index ``pairs`` (i < j, in row-major order) whose centres are closer than the reach."""
        if not pairs:
            return
        L, W = self._length, self._width
        corners_of: dict[int, Corners] = {}  # only the corners of close vehicles
        for pair in pairs:
            for k in pair:
                if k not in corners_of:
                    corners_of[k] = body_corners(xs[k], ys[k], headings[k], L, W)
        for a, b in [(a, b) for a, b in pairs if corners_overlap(corners_of[a], corners_of[b], margin=TOL)]:
            ra, rb = records[a], records[b]
            self._flag(
                t_s,
                "collision",
                (ra.vehicle_id, rb.vehicle_id),
                f"footprints overlap: {ra.vehicle_id} ({ra.lane_in}{ra.movement} s={ra.s_m:.2f}) and "
                f"{rb.vehicle_id} ({rb.lane_in}{rb.movement} s={rb.s_m:.2f})",
                (ra.lane_in, rb.lane_in),
            )

    def _check_gaps(self, t_s: float, on_lane: list[list[tuple[float, int, int, int]]], met: list[int]) -> None:
        """Gaps between consecutive vehicles wholly on one lane, inbound or outbound: ``on_lane``
        holds, by lane and sorted, (front along the lane (m), id, inbound lane, index) of each lane's
        vehicles; ``met`` the lanes that have any, in the order they are checked."""
        L, min_gap = self._length, self._min_gap
        for lane in met:
            lst = on_lane[lane]
            if len(lst) < 2:
                continue
            for (u_f, vf, lf, _), (u_l, vl, ll, _) in zip(lst, lst[1:]):
                gap = u_l - L - u_f
                if gap < min_gap:
                    self._flag(t_s, "gap", (vf, vl), f"gap {gap:.4f} m < g0 on lane {lane}", (lf, ll))

    def verdict(self) -> dict:
        out = {
            "safe": self.safe,
            "ticks_checked": self.ticks_checked,
            "violations": dict(sorted(self.counts.items())),
            "first_violations": [v.to_dict() for v in self.violations],
        }
        if self.cross_lane_expected:  # a reference run: what the bridges let through, by kind
            out["cross_lane"] = dict(sorted(self.cross_lane.items()))
        return out
