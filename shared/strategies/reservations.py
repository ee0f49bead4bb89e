"""The intersection manager's core: first-come-first-served reservations of space-time tiles.

AIM (Dresner & Stone, JAIR 31, 2008): a vehicle asks to cross its stop line at time T (s) with
speed v (m/s) on a movement; the manager simulates that crossing over the tiles
(``tiles.TileGrid``: the inflated body swept along the path, each tile held over an interval
widened by its time buffer) and confirms it if no tile interval overlaps one already booked by
another vehicle — then books it — else rejects it. Requests are served one at a time in the
order they come; within one tick in the order of (tick, vehicle id), whatever order they were
delivered in (:meth:`ReservationGrid.serve`). Pure logic: no I/O, no clock, no randomness.

A request from a vehicle that already holds a reservation is a *change* (AIM's change request):
it is checked against everyone else's bookings; if confirmed it replaces the old reservation,
if rejected the old one stands.

Two rules besides the tiles, between vehicles that follow one another, since a vehicle holding a
reservation drives its reserved profile inside the junction and does not car-follow there:

* **same inbound lane** — of two reservations of one lane, the one arriving at the line later
  (the follower B) must keep its front at least g0 (``standstill_gap_m``) behind the other's
  (A's) rear over the whole time B's body is in the junction while A's body can still touch B's
  path (``World.divergence``), gaps measured along the shared arc length as rowsim's car
  following does; and, when both go the same way, B must be at least the car-following distance
  of paper eq. 1 behind A when B's rear leaves the junction, where ordinary car following takes
  over. Do the tiles give the g0 for free? They keep the inflated bodies apart inside the
  square, which by itself guarantees only 2 × ``static_buffer_m`` = 0.5 m plus what the time
  buffers add at the speeds in question, and nothing once the follower's front has left the
  square while its rear is still in it. With AIM4's defaults they do give it, amply: a scan over
  movements and arrival speeds of lane-5 pairs found 3.68 m at worst, because a follower may
  enter the entry row only once the leader's inflated rear has left it. Without buffers they do
  not: a follower at 10 m/s behind a leader from rest would end 0.5 m *inside* it, after its
  front has left the square (``tests/unit/test_aim_tiles.py::
  test_same_lane_follower_tiles_keep_g0_with_buffers_the_rule_without``). So the g0 rule is
  explicit — a few microseconds, and the guarantee no longer hangs on the tiling — while with
  the defaults it is the eq. 1 hand-over that binds (a fast follower behind a slow leader).
  Rejected as ``lane_gap`` / ``handover_gap``.
* **same outbound lane** (merges) — the one whose front reaches the outbound lane later must keep
  g0 behind the other from then until its rear has left the junction, and eq. 1 at that moment
  (``handover_gap``).

Requests that make no kinematic sense are rejected with a reason before the tiles are looked at:
an unknown lane or movement, a value that is not a finite number, a negative arrival speed or
one above the movement's speed limit, an arrival before ``now_s``; and a retry sooner than
``retry_interval_s`` after the vehicle's last rejection.

Units: seconds, metres, m/s.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from enum import Enum
from typing import Protocol, cast

from shared.model.geometry import World
from shared.model.kinematics import following_distance
from shared.model.params import ModelParams
from shared.strategies.tiles import TileGrid, TileTime, Tiling
from shared.strategies.trajectory import Profile

_TOL_S = 1e-9  # time tolerance of "in the past" (s)
_TOL_MPS = 1e-9  # speed tolerance of "above the limit" (m/s)
_TOL_M = 1e-9  # gap tolerance (m)


class Reason(str, Enum):
    """Why a request was confirmed or rejected (its value goes into messages as it is)."""

    CONFIRMED = "confirmed"
    TILE_CONFLICT = "tile_conflict"  # a tile interval overlaps one booked by another vehicle
    LANE_GAP = "lane_gap"  # closer than g0 to a vehicle of its inbound lane inside the junction
    HANDOVER_GAP = "handover_gap"  # below g0 or eq. 1 behind a vehicle going to the same outbound lane
    UNKNOWN_PATH = "unknown_path"  # no such inbound lane or movement
    NOT_FINITE = "not_finite"  # a time or speed that is NaN or infinite
    NEGATIVE_SPEED = "negative_speed"
    SPEED_ABOVE_LIMIT = "speed_above_limit"  # above the movement's speed limit
    ARRIVAL_IN_PAST = "arrival_in_past"  # arrival_s < now_s
    RETRY_TOO_SOON = "retry_too_soon"  # within retry_interval_s of the vehicle's last rejection


@dataclass(frozen=True)
class Request:
    """A vehicle asks to cross its stop line at ``arrival_s`` with ``arrival_speed_mps``."""

    vehicle_id: int
    lane_in: int
    movement: str  # "S", "L" or "R"
    arrival_s: float  # T: its front crosses the stop line (s)
    arrival_speed_mps: float  # v at the line (m/s)
    now_s: float  # when the manager serves it (s); its tick is round(now_s / dt_s)


@dataclass(frozen=True)
class Reservation:
    """A confirmed crossing: what the vehicle must drive, and the tiles it holds."""

    vehicle_id: int
    lane_in: int
    movement: str
    lane_out: int
    arrival_s: float  # cross the line at this time (s) ...
    arrival_speed_mps: float  # ... at this speed (m/s) ...
    profile: Profile  # ... then a_max up to the limit, as this profile
    accel_profile: tuple[tuple[float, float], ...]  # (m/s², s) pieces from arrival_s to clear_s
    clear_s: float  # the inflated rear leaves its last tile (s), without time buffer
    clear_speed_mps: float  # speed then (m/s)
    tiles: tuple[TileTime, ...]  # every tile held, time buffers included (s)
    confirmed_s: float  # the now_s of the request that made it (s)


@dataclass(frozen=True)
class Decision:
    request: Request
    reason: Reason
    reservation: Reservation | None = None  # set when confirmed
    blocking_vehicle: int | None = None  # whose booking made it fail, for tile and gap rejections

    @property
    def confirmed(self) -> bool:
        return self.reservation is not None


class BookingRules(Tiling, Protocol):
    """A tiling and the retry rule of :meth:`ReservationGrid.check` (AIM's ``AimParams``)."""

    @property
    def retry_interval_s(self) -> float: ...  # no retry sooner than this after a rejection (s)


class ReservationGrid:
    """Confirmed reservations over the tiles, and the first-come-first-served policy.

    State: per tile a list of (t_in, t_out, vehicle id) booked; per vehicle its reservation; per
    rejected vehicle the time of its last rejection. Deterministic: the same requests in the same
    (tick, vehicle id) order give the same decisions and bookings.
    """

    def __init__(
        self,
        model: ModelParams,
        aim: BookingRules | None = None,
        grid: TileGrid | None = None,
        world: World | None = None,
    ):
        self.model = model
        if grid is None:
            if aim is None:
                raise ValueError("a ReservationGrid needs its tiling's parameters or a TileGrid")
            grid = TileGrid(model, aim, world)
        self.grid = grid
        self.aim: BookingRules = aim if aim is not None else cast(BookingRules, grid.aim)
        self._booked: dict[int, list[tuple[float, float, int]]] = {t.index: [] for t in self.grid.tiles}
        self._reservations: dict[int, Reservation] = {}
        self._last_rejected: dict[int, float] = {}

    # --- reading -------------------------------------------------------------------------------
    def reservation(self, vehicle_id: int) -> Reservation | None:
        return self._reservations.get(vehicle_id)

    def reservations(self) -> tuple[Reservation, ...]:
        """Every reservation held, by vehicle id."""
        return tuple(self._reservations[v] for v in sorted(self._reservations))

    def booked(self, tile: int) -> tuple[tuple[float, float, int], ...]:
        """(t_in, t_out, vehicle id) booked on ``tile``, by t_in."""
        return tuple(sorted(self._booked[tile]))

    # --- the policy ---------------------------------------------------------------------------
    def check(self, req: Request) -> Decision:
        """The decision on ``req`` against the current bookings, without booking anything."""
        reason = self._invalid(req)
        if reason is not None:
            return Decision(req, reason)
        last = self._last_rejected.get(req.vehicle_id)
        if last is not None and req.now_s < last + self.aim.retry_interval_s - _TOL_S:
            return Decision(req, Reason.RETRY_TOO_SOON)
        occupancy = self.grid.occupancy(req.lane_in, req.movement, req.arrival_s, req.arrival_speed_mps)
        for tile, t_in, t_out in occupancy:
            for b_in, b_out, vid in self._booked[tile]:
                if vid != req.vehicle_id and t_in < b_out and b_in < t_out:
                    return Decision(req, Reason.TILE_CONFLICT, blocking_vehicle=vid)
        profile = self.grid.profile(req.movement, req.arrival_s, req.arrival_speed_mps)
        lane_out = self.grid.world.path(req.lane_in, req.movement).lane_out
        for other in self.reservations():
            if other.vehicle_id == req.vehicle_id:
                continue
            if other.lane_in == req.lane_in:
                reason = self._same_lane(other, req, profile)
            elif other.lane_out == lane_out:
                reason = self._merge(other, req, profile)
            else:
                continue
            if reason is not None:
                return Decision(req, reason, blocking_vehicle=other.vehicle_id)
        clear_s = self.grid.clear_time(req.lane_in, req.movement, req.arrival_s, req.arrival_speed_mps)
        reservation = Reservation(
            vehicle_id=req.vehicle_id,
            lane_in=req.lane_in,
            movement=req.movement,
            lane_out=lane_out,
            arrival_s=req.arrival_s,
            arrival_speed_mps=req.arrival_speed_mps,
            profile=profile,
            accel_profile=profile.accel_profile(clear_s),
            clear_s=clear_s,
            clear_speed_mps=profile.speed_at(clear_s),
            tiles=occupancy,
            confirmed_s=req.now_s,
        )
        return Decision(req, Reason.CONFIRMED, reservation)

    def submit(self, req: Request) -> Decision:
        """Decide ``req`` and act on it: book it if confirmed (replacing the vehicle's old
        reservation), else remember the rejection for the retry interval."""
        decision = self.check(req)
        if decision.reservation is not None:
            self.release(req.vehicle_id)
            self._book(decision.reservation)
        elif decision.reason is not Reason.RETRY_TOO_SOON and math.isfinite(req.now_s):
            self._last_rejected[req.vehicle_id] = req.now_s
        return decision

    def request(
        self,
        vehicle_id: int,
        lane_in: int,
        movement: str,
        arrival_s: float,
        arrival_speed_mps: float,
        now_s: float,
    ) -> Reservation | None:
        """:meth:`submit` of one request: the reservation if confirmed, else None."""
        return self.submit(Request(vehicle_id, lane_in, movement, arrival_s, arrival_speed_mps, now_s)).reservation

    def serve(self, requests: Iterable[Request]) -> list[Decision]:
        """Submit a batch in the order of (tick, vehicle id) — sorted here, whatever order the
        batch came in — and return the decisions in that order. Ties beyond (tick, vehicle id)
        (one vehicle asking twice in a tick) are broken by the request's other fields."""
        return [self.submit(r) for r in sorted(requests, key=self._order_key)]

    def release(self, vehicle_id: int) -> bool:
        """Drop a vehicle's reservation and free its tiles (its ``done`` on leaving the junction,
        or a cancellation); whether it held one. Forgets its last rejection too."""
        self._last_rejected.pop(vehicle_id, None)
        old = self._reservations.pop(vehicle_id, None)
        if old is None:
            return False
        for tile, _, _ in old.tiles:
            self._booked[tile] = [b for b in self._booked[tile] if b[2] != vehicle_id]
        return True

    def expire(self, now_s: float) -> int:
        """Drop booked intervals that ended before ``now_s``, reservations with none left, and
        rejections older than the retry interval; the number of intervals dropped."""
        dropped = 0
        for tile, booked in self._booked.items():
            keep = [b for b in booked if b[1] >= now_s]
            dropped += len(booked) - len(keep)
            self._booked[tile] = keep
        for vid in [v for v, r in self._reservations.items() if max(t.t_out for t in r.tiles) < now_s]:
            del self._reservations[vid]
        for vid in [v for v, t in self._last_rejected.items() if t + self.aim.retry_interval_s <= now_s]:
            del self._last_rejected[vid]
        return dropped

    # --- inside -------------------------------------------------------------------------------
    def _order_key(self, r: Request) -> tuple:
        tick = round(r.now_s / self.model.dt_s) if math.isfinite(r.now_s) else math.inf
        num = lambda x: x if isinstance(x, int | float) and not math.isnan(x) else math.inf
        return (tick, r.vehicle_id, num(r.arrival_s), num(r.arrival_speed_mps), str(r.lane_in), str(r.movement))

    def _invalid(self, req: Request) -> Reason | None:
        if (req.lane_in, req.movement) not in self.grid.table:
            return Reason.UNKNOWN_PATH
        values = (req.arrival_s, req.arrival_speed_mps, req.now_s)
        if not all(isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in values):
            return Reason.NOT_FINITE
        if req.arrival_speed_mps < 0.0:
            return Reason.NEGATIVE_SPEED
        if req.arrival_speed_mps > self.model.speed_limit_mps(req.movement) + _TOL_MPS:
            return Reason.SPEED_ABOVE_LIMIT
        if req.arrival_s < req.now_s - _TOL_S:
            return Reason.ARRIVAL_IN_PAST
        return None

    def _book(self, r: Reservation) -> None:
        self._reservations[r.vehicle_id] = r
        for tile, t_in, t_out in r.tiles:
            self._booked[tile].append((t_in, t_out, r.vehicle_id))

    def _rear_out_s(self, lane_in: int, movement: str, prof: Profile) -> float:
        return prof.time_at(self.grid.rear_out_m[(lane_in, movement)])

    def _same_lane(self, other: Reservation, req: Request, prof: Profile) -> Reason | None:
        """The same-lane rule between a held reservation and the request (module docstring)."""
        mine = (req.lane_in, req.movement, prof)
        theirs = (other.lane_in, other.movement, other.profile)
        lead, follow = (theirs, mine) if other.arrival_s <= req.arrival_s else (mine, theirs)
        (lane, mv_a, pa), (_, mv_b, pb) = lead, follow
        t0 = pb.arrival_s
        t1 = self._rear_out_s(lane, mv_b, pb)
        path = self.grid.world.path(lane, mv_a)
        divergence = self.grid.world.divergence(lane, mv_a, mv_b)
        if math.isfinite(divergence):
            t1 = min(t1, pa.time_at(divergence - path.s_entry))
        if t1 < t0:
            return None
        L, g0 = self.model.vehicle_length_m, self.model.standstill_gap_m
        if min_gap(pa, 0.0, pb, 0.0, L, t0, t1) < g0 - _TOL_M:
            return Reason.LANE_GAP
        if mv_a == mv_b and not self._eq1_holds(pa, 0.0, pb, 0.0, t1):
            return Reason.HANDOVER_GAP
        return None

    def _merge(self, other: Reservation, req: Request, prof: Profile) -> Reason | None:
        """The same-outbound-lane rule between a held reservation and the request (module docstring)."""
        world = self.grid.world
        mine = (req.lane_in, req.movement, prof)
        theirs = (other.lane_in, other.movement, other.profile)
        j = {key: world.path(key[0], key[1]).junction_length for key in (mine[:2], theirs[:2])}
        exit_mine = prof.time_at(j[mine[:2]])
        exit_theirs = other.profile.time_at(j[theirs[:2]])
        lead, follow = (theirs, mine) if exit_theirs <= exit_mine else (mine, theirs)
        (lane_a, mv_a, pa), (lane_b, mv_b, pb) = lead, follow
        off_a, off_b = j[(lane_a, mv_a)], j[(lane_b, mv_b)]
        t0 = pb.time_at(off_b)  # the follower's front reaches the outbound lane
        t1 = self._rear_out_s(lane_b, mv_b, pb)  # its rear leaves the junction
        L, g0 = self.model.vehicle_length_m, self.model.standstill_gap_m
        if min_gap(pa, off_a, pb, off_b, L, t0, t1) < g0 - _TOL_M or not self._eq1_holds(pa, off_a, pb, off_b, t1):
            return Reason.HANDOVER_GAP
        return None

    def _eq1_holds(self, pa: Profile, off_a: float, pb: Profile, off_b: float, t: float) -> bool:
        gap = gap_at(pa, off_a, pb, off_b, self.model.vehicle_length_m, t)
        return gap >= following_distance(pb.speed_at(t), pa.speed_at(t), self.model) - _TOL_M


def gap_at(pa: Profile, off_a: float, pb: Profile, off_b: float, length_m: float, t: float) -> float:
    """Gap from A's rear bumper to B's front at ``t`` along a common axis: each front at its
    distance past its own stop line less its offset (0 on the inbound lane, the junction length
    on the outbound lane) (m)."""
    return (pa.distance_at(t) - off_a) - length_m - (pb.distance_at(t) - off_b)


def min_gap(pa: Profile, off_a: float, pb: Profile, off_b: float, length_m: float, t0: float, t1: float) -> float:
    """Smallest :func:`gap_at` over [t0, t1], exact (m). Both profiles must have started by t0.

    The gap's derivative, the difference of the speeds, is continuous and piecewise linear, with
    kinks where either vehicle reaches its limit; so its minimum is at an end of the window, at a
    kink, or where the speeds are equal — the candidates evaluated here.
    """
    a = pa.accel_mps2
    cands = [
        t0,
        t1,
        pa.arrival_s + pa.t_reach_s,
        pb.arrival_s + pb.t_reach_s,
        pa.arrival_s + (pb.v_lim_mps - pa.arrival_speed_mps) / a,
        pb.arrival_s + (pa.v_lim_mps - pb.arrival_speed_mps) / pb.accel_mps2,
    ]
    return min(gap_at(pa, off_a, pb, off_b, length_m, t) for t in cands if t0 <= t <= t1)
