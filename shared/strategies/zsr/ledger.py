"""ZSR's replicated book: the bookings a vehicle has heard, and AIM's rules over them.

Every vehicle keeps the bookings it has heard on V2V (:class:`Booking`) and runs over them the
checks of AIM's intersection manager (:class:`~shared.strategies.reservations.ReservationGrid`:
footprint-derived space-time tiles with their time buffers, the same-inbound-lane g0 and eq. 1
hand-over rule, the same-outbound-lane merge rule, which ZSR extends so that it keeps the follower's
collision guard free: :class:`~shared.strategies.zsr.guard.ZsrGrid`). Nobody serves requests: a lane head looks for
the earliest slot that is free in its own copy (:meth:`Ledger.earliest`) and announces it.

Same-tick bookings. Two heads may book in the same tick without having heard each other. A
booking of tick k is therefore *valid* only once it has survived the batch of tick k: it is
dropped if it conflicts with a booking of the same tick that comes before it in the order
:func:`order_key` — (tick, distance to the line, vehicle id) — whether or not that one was itself
dropped. That verdict depends on nothing but the batch, which every vehicle before its line
receives whole on the ideal channel, so every vehicle — the booker included — reaches the same
one (:func:`survivors`). Pure logic; units: seconds, metres, m/s.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import NamedTuple

from shared.protocol.statecodec import register
from shared.strategies.reservations import Request, Reservation, ReservationGrid
from shared.strategies.tiles import TileGrid
from shared.strategies.zsr.guard import ZsrGrid

#: reservations memoised per booking before the memo is emptied (bounds a long run's memory)
MEMO_SIZE = 4096


class Booking(NamedTuple):
    """One vehicle's booked crossing: front at its stop line at ``arrival_s`` (s) with
    ``arrival_speed_mps`` (m/s), then a_max up to its limit."""

    vehicle_id: int
    lane_in: int
    movement: str
    arrival_s: float
    arrival_speed_mps: float
    until_s: float  # the end of its last tile interval: after it the booking holds nothing (s)


class Fresh(NamedTuple):
    """A booking as announced in its tick, with what orders it among that tick's."""

    tick: int
    distance_m: float  # the booker's front to its stop line when it booked (m)
    booking: Booking


register(Booking, "zsr.booking", version=1)
register(Fresh, "zsr.fresh", version=1)


def order_key(f: Fresh) -> tuple[int, float, int]:
    """The total order of same-tick bookings: earlier tick, then nearer the line, then smaller id."""
    return (f.tick, f.distance_m, f.booking.vehicle_id)


class Ledger:
    """AIM's checks over a set of bookings, for one tiling (shared by every vehicle of a process)."""

    def __init__(self, tiles: TileGrid):
        self.tiles = tiles
        self.model = tiles.model
        self._memo: dict[Booking, Reservation | None] = {}

    def booking(
        self, vehicle_id: int, lane_in: int, movement: str, arrival_s: float, arrival_speed_mps: float
    ) -> Booking | None:
        """The booking of these values, or None if AIM's manager would refuse them outright (an
        unknown path, a speed above the movement's limit, a time that is no number)."""
        probe = Booking(vehicle_id, lane_in, movement, arrival_s, arrival_speed_mps, 0.0)
        res = self.reservation(probe)
        if res is None:
            return None
        return probe._replace(until_s=max(t.t_out for t in res.tiles))

    def reservation(self, b: Booking) -> Reservation | None:
        """What booking ``b`` holds, as AIM's reservation (memoised; None if invalid)."""
        key = b._replace(until_s=0.0)
        if key not in self._memo:
            if len(self._memo) >= MEMO_SIZE:
                self._memo.clear()
            empty = ZsrGrid(self.model, grid=self.tiles)
            req = Request(b.vehicle_id, b.lane_in, b.movement, b.arrival_s, b.arrival_speed_mps, b.arrival_s)
            self._memo[key] = empty.check(req).reservation
        return self._memo[key]

    def grid(self, bookings: Iterable[Booking]) -> ReservationGrid:
        """A reservation grid holding ``bookings`` (each assumed valid)."""
        rg = ZsrGrid(self.model, grid=self.tiles)
        for b in bookings:
            res = self.reservation(b)
            if res is not None:
                rg._book(res)  # noqa: SLF001 - booked as known, not decided again
        return rg

    @staticmethod
    def free(rg: ReservationGrid, b: Booking, now_s: float) -> bool:
        """Whether ``b`` meets none of ``rg``'s bookings (AIM's tiles, lane and merge rules)."""
        req = Request(b.vehicle_id, b.lane_in, b.movement, b.arrival_s, b.arrival_speed_mps, now_s)
        return rg.check(req).confirmed

    def conflict(self, a: Booking, b: Booking) -> bool:
        """Whether two bookings of different vehicles cannot both be held."""
        return not self.free(self.grid((a,)), b, min(a.arrival_s, b.arrival_s))

    def survivors(self, batch: Sequence[Fresh]) -> tuple[Fresh, ...]:
        """The bookings of one tick's batch that are valid: each not in conflict with any booking
        of the batch before it in :func:`order_key` order (dropped or not)."""
        ordered = sorted(batch, key=order_key)
        return tuple(
            f for i, f in enumerate(ordered) if not any(self.conflict(e.booking, f.booking) for e in ordered[:i])
        )
