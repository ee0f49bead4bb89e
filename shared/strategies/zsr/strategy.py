"""ZSR, zone-slot reservation: AIM's tile bookings without a manager — every vehicle keeps the
book itself (a replicated manager over V2V; rowsim's own strategy, issue 13).

A vehicle goes through four phases (its memory, :class:`ZsrMemory`):

* **idle** — no booking. It keeps car following and stays able to stop at its stop line
  (``driving.stop_line_accel``): it never crosses the line in this phase. It listens: every
  ``zsr_book`` it hears is resolved with its tick's batch (:meth:`.ledger.Ledger.survivors`) and
  kept if valid, every ``zsr_held`` kept, every ``zsr_cancel`` forgets its sender's booking, and a
  booking is forgotten once its last tile interval has ended. When it is its lane's first vehicle
  before the line, within ``book_horizon_m`` of it, car following does not bind it, it has
  listened for ``listen_ticks`` and its retry time has come, it **books**: it looks for the
  earliest tick g (from the next one on, at most ``max_wait_s`` of candidates) such that driving
  as an idle vehicle until g — the stop-line acceleration, predicted with the model's own tick
  update — and a_max up to its limit from g crosses the line at (T, v) meeting none of the
  bookings it knows (AIM's tiles, lane and merge rules); it broadcasts that booking
  (``zsr_book``) to every vehicle before its line and becomes *booked*.
* **booked** — for one tick: at the next tick the booking's batch has been heard whole; if a
  booking of the same tick before it in the total order conflicts with it, it is dropped (the
  vehicle is idle again and books anew from the knowledge it has now); else it is *held*.
* **held** — it drives the plan: the stop-line acceleration until g, a_max from g, which crosses
  the line at exactly T with v. Before it is committed (it can still stop before the line),
  if car following binds it, its state at g is not the one planned, or (a platoon follower) its
  leader has given up the booking its plan keeps clear behind, it cancels (``zsr_cancel``) and
  is idle again. Past the line it drives a_max with AIM's collision guard
  until its rear has left the junction, then it is *done*. While its booking holds anything it
  tells it (``zsr_held``) to every vehicle before its line that appeared since it booked.
* **done** — car following only, to its exit (it still tells newcomers its booking until its
  last interval has ended).

Safety needs every vehicle before its line to hear every booking the tick after it was sent: the
ideal channel (``ZsrParams.check_channel`` refuses any other). Every decision is a function of the
state, the perception and the inbox; no random draw. Why it is safe: docs/model.md, "ZSR".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from shared.model import kinematics as kin
from shared.model.geometry import World
from shared.model.perception import Perception
from shared.protocol.fields import MessageError
from shared.protocol.statecodec import register
from shared.strategies.base import Decision, Ego, Message, Outgoing
from shared.strategies.driving import before_line, cannot_stop_before, follow_accel, stop_line_accel
from shared.strategies.tiles import TileGrid
from shared.strategies.trajectory import Profile
from shared.strategies.zsr.bodies import ZsrBook, ZsrCancel, ZsrHeld
from shared.strategies.zsr.guard import guard_accel
from shared.strategies.zsr.ledger import Booking, Fresh, Ledger
from shared.strategies.zsr.params import ZsrParams

IDLE, BOOKED, HELD, DONE = "idle", "booked", "held", "done"
#: the tick note of a held vehicle that can no longer stop before its line (or is past it) and whose
#: guard holds it below its booked profile (counted as ``zsr_off_profile_ticks``; zero expected)
OFF_PROFILE = "off_profile"
_TOL = 1e-9  # acceleration tolerance of "car following binds" (m/s²)
#: a platoon forms only behind a queue at the line: the k-th vehicle ahead within (k - 1) platoon
#: gaps plus this of its line (m)
QUEUED_M = 0.5


@dataclass(frozen=True)
class ZsrMemory:
    first_tick: int = 0  # the vehicle's first tick (it books no sooner than listen_ticks after)
    phase: str = IDLE
    mine: Booking | None = None  # booked, held or done: its booking
    mine_tick: int = -1  # the tick it booked in
    mine_distance_m: float = 0.0  # its front to its line then (m)
    go_tick: int = 0  # the tick from which it drives a_max ...
    go_s_m: float = 0.0  # ... from this state, predicted (m) ...
    go_speed_mps: float = 0.0  # ... (m/s)
    known: tuple[Booking, ...] = ()  # the valid bookings of others it has heard, by vehicle id
    informed: frozenset[int] = frozenset()  # vehicles that have heard its booking
    next_book_tick: int = 0  # no booking before this tick
    #: until go_tick the plan approaches a stop here (m): the stop line for a lane head, a point
    #: behind its leader for a platoon follower
    stop_at_m: float = 0.0
    #: a platoon follower's leader's booking its plan keeps clear behind (None for a lane head):
    #: once the leader no longer holds it (cancelled or replaced), the follower gives its own up
    lead: Booking | None = None


register(ZsrMemory, "zsr.memory", version=3)


class ZsrStrategy:
    name = "zsr"

    def __init__(self, world: World, params: ZsrParams):
        self.world = world
        self.model = world.params
        self.params = params.validate(world.params)
        self.ledger = Ledger(TileGrid(world.params, self.params, world))
        dt = self.model.dt_s
        self.retry_ticks = max(1, math.ceil(params.retry_s / dt - 1e-9))
        self.max_wait_ticks = max(1, math.ceil(params.max_wait_s / dt - 1e-9))
        m = self.model
        self._quad = 1.0 / (2.0 * m.brake_max_mps2)  # stopping distance per (m/s)² at b_max (s²/m)
        #: a platoon follower keeps its stopping point this far behind its leader's (m)
        self._platoon_gap_m = m.vehicle_length_m + m.standstill_gap_m + params.platoon_margin_m

    def decide(
        self, ego: Ego, view: Perception, inbox: Sequence[Message], memory: Any, rng: np.random.Generator
    ) -> Decision:
        mem = memory if isinstance(memory, ZsrMemory) else ZsrMemory(first_tick=ego.tick, next_book_tick=ego.tick)
        mem = self._listen(ego, mem, inbox)
        follow = follow_accel(ego, view, self.model)
        out: list[Outgoing] = []
        accel, note = follow, ""
        if mem.phase == HELD:
            accel, mem, note = self._drive(ego, view, mem, follow, out)
        if mem.phase in (HELD, DONE):
            told = self._told(view, mem)
            return Decision(accel, (*out, *self._tell_newcomers(ego, view, mem)), told, tick_note=note)
        if before_line(ego):
            accel = min(follow, stop_line_accel(ego, self.world))
            if not out and self._may_book(ego, view, mem, follow):
                mem = self._book(ego, view, mem, accel, out)
            elif not out and (lead := self._platoon_leader(ego, view, mem)) is not None:
                mem = self._book(ego, view, mem, accel, out, lead)
        return Decision(accel, tuple(out), mem)

    # --- listening ----------------------------------------------------------------------------
    def _listen(self, ego: Ego, mem: ZsrMemory, inbox: Sequence[Message]) -> ZsrMemory:
        """The memory after this tick's inbox: known bookings kept, forgotten and resolved; its own
        booking of the tick before held or dropped. :class:`MessageError` on a message that makes
        no sense (the agent drops it and decides again without it)."""
        if mem.phase in (HELD, DONE) and not before_line(ego):
            return mem if not mem.known else replace(mem, known=())  # it will never book again
        known = {b.vehicle_id: b for b in mem.known if b.until_s >= ego.t_s}
        batch: list[Fresh] = []
        for m in inbox:
            fresh = self._heard(ego, m, known)
            if fresh is not None:
                batch.append(fresh)
        mine = None
        if mem.phase == BOOKED and mem.mine is not None:
            mine = Fresh(mem.mine_tick, mem.mine_distance_m, mem.mine)
            batch.append(mine)
        valid = self.ledger.survivors(batch) if len(batch) > 1 else tuple(batch)
        for f in valid:
            if f is not mine:
                known[f.booking.vehicle_id] = f.booking
        kept = tuple(known[v] for v in sorted(known))
        if mine is None:
            return replace(mem, known=kept)
        if mine in valid:
            return replace(mem, phase=HELD, known=kept)
        return replace(mem, phase=IDLE, mine=None, known=kept, informed=frozenset(), next_book_tick=ego.tick, lead=None)

    def _heard(self, ego: Ego, m: Message, known: dict[int, Booking]) -> Fresh | None:
        """Take one message into ``known`` (held, cancel) or return it as a fresh booking."""
        body = m.body
        if m.sender == ego.vehicle_id or m.sender < 0:
            raise MessageError(f"vehicle {ego.vehicle_id} takes no {m.kind} from {m.sender}")
        if isinstance(body, ZsrCancel):
            known.pop(m.sender, None)
            return None
        if not isinstance(body, ZsrBook | ZsrHeld):
            raise MessageError(f"zsr takes no {m.kind}")
        booking = self.ledger.booking(m.sender, body.lane_in, body.movement, body.arrival_s, body.arrival_speed_mps)
        if booking is None:
            raise MessageError(f"a {m.kind} from {m.sender} books no crossing AIM's rules allow")
        if isinstance(body, ZsrHeld):
            known[m.sender] = booking
            return None
        if body.tick != ego.tick - 1:
            raise MessageError(f"a zsr_book of tick {body.tick} read in tick {ego.tick}")
        known.pop(m.sender, None)  # a new booking replaces whatever it held
        return Fresh(body.tick, body.distance_m, booking)

    # --- telling ------------------------------------------------------------------------------
    @staticmethod
    def _before_line(ego: Ego, view: Perception) -> tuple[int, ...]:
        """Every other vehicle the sensors see whose front has not crossed its line, by id."""
        return tuple(sorted(v for v, r in view.records.items() if not r.past_line and v != ego.vehicle_id))

    def _tell_newcomers(self, ego: Ego, view: Perception, mem: ZsrMemory) -> tuple[Outgoing, ...]:
        """Its held booking, to every vehicle before its line that has not heard it."""
        b = mem.mine
        if b is None or b.until_s < ego.t_s:
            return ()
        new = tuple(v for v in self._before_line(ego, view) if v not in mem.informed)
        if not new:
            return ()
        return (Outgoing(new, ZsrHeld(b.arrival_s, b.arrival_speed_mps, b.lane_in, b.movement)),)

    def _told(self, view: Perception, mem: ZsrMemory) -> ZsrMemory:
        """The memory after telling: every vehicle it sees before its line has heard its booking
        (the ones it no longer sees forgotten)."""
        if mem.mine is None:
            return mem
        seen = {v for v, r in view.records.items() if not r.past_line}
        informed = frozenset(v for v in (mem.informed | seen) if v in view.records)
        return mem if informed == mem.informed else replace(mem, informed=informed)

    # --- driving a booking --------------------------------------------------------------------
    def _drive(
        self, ego: Ego, view: Perception, mem: ZsrMemory, follow: float, out: list[Outgoing]
    ) -> tuple[float, ZsrMemory, str]:
        """Drive the held booking: its acceleration, the memory after (idle if it gives it up with
        a cancel, done once its rear has left the junction) and the tick note (:data:`OFF_PROFILE`
        when the guard holds it below its profile once it can no longer give the booking up)."""
        p, path = self.model, ego.path
        to_limit = (path.speed_limit_mps - ego.speed_mps) / p.dt_s
        if not before_line(ego):
            if ego.s_m >= self.world.junction_occupancy(path.lane_in, path.movement)[1]:  # the rear is out
                return follow, replace(mem, phase=DONE), ""
            guard = self._guard(ego, view)
            return min(p.accel_max_mps2, guard), mem, self._off_profile(guard, min(p.accel_max_mps2, to_limit))
        going = ego.tick >= mem.go_tick
        planned = (
            p.accel_max_mps2 if going else kin.accel_to_stop_comfortably(ego.s_m, ego.speed_mps, mem.stop_at_m, 0.0, p)
        )
        a_free = min(planned, to_limit)
        if cannot_stop_before(ego.s_m, ego.speed_mps, path.s_entry, p):  # committed: keep to it
            guard = self._guard(ego, view)
            return min(planned, guard), mem, self._off_profile(guard, a_free)
        on_plan = ego.tick != mem.go_tick or (ego.s_m, ego.speed_mps) == (mem.go_s_m, mem.go_speed_mps)
        if self._guard(ego, view) < a_free - _TOL or not on_plan or self._leader_left(ego, mem):  # give it up
            out.append(Outgoing(self._before_line(ego, view), ZsrCancel()))
            idle = replace(
                mem, phase=IDLE, mine=None, informed=frozenset(), next_book_tick=ego.tick + self.retry_ticks, lead=None
            )
            return min(follow, stop_line_accel(ego, self.world)), idle, ""
        return planned, mem, ""

    @staticmethod
    def _off_profile(guard: float, planned: float) -> str:
        """:data:`OFF_PROFILE` if the guard allows less than the profile's acceleration, else ""."""
        return OFF_PROFILE if guard < planned - _TOL else ""

    @staticmethod
    def _leader_left(ego: Ego, mem: ZsrMemory) -> bool:
        """Whether a platoon follower's leader gave up the booking its plan keeps clear behind
        (cancelled it, or booked anew) while it still held something: the plan was checked
        (:meth:`_clear_behind`) only against that booking, and a leader that crosses later would
        bind the follower's guard, perhaps once it is committed and late on its own tiles."""
        lead = mem.lead
        return lead is not None and lead.until_s >= ego.t_s and lead not in mem.known

    def _guard(self, ego: Ego, view: Perception) -> float:
        """Largest acceleration keeping a stop g0 behind wherever the leader could stop (m/s²): AIM's."""
        leader = view.leader(ego.path.lane_in, ego.path.movement, ego.s_m)
        if leader is None:
            return math.inf
        return guard_accel(ego.s_m, ego.speed_mps, leader[0], leader[1], self.model)

    # --- booking ------------------------------------------------------------------------------
    def _may_book(self, ego: Ego, view: Perception, mem: ZsrMemory, follow: float) -> bool:
        head = view.lane_heads.get(ego.path.lane_in)
        p, path = self.model, ego.path
        a_free = min(p.accel_max_mps2, (path.speed_limit_mps - ego.speed_mps) / p.dt_s)
        return (
            mem.phase == IDLE
            and head is not None
            and head.vehicle_id == ego.vehicle_id
            and path.s_entry - ego.s_m <= self.params.book_horizon_m
            and ego.tick >= mem.first_tick + self.params.listen_ticks
            and ego.tick >= mem.next_book_tick
            and follow >= a_free - _TOL
            and not cannot_stop_before(ego.s_m, ego.speed_mps, path.s_entry, p)
        )

    def _book(
        self,
        ego: Ego,
        view: Perception,
        mem: ZsrMemory,
        accel: float,
        out: list[Outgoing],
        lead: tuple[Booking, float] | None = None,
    ) -> ZsrMemory:
        """Book the earliest free slot (see the module) and announce it; or, with none within
        ``max_wait_s``, try again ``retry_s`` later. ``lead``: a platoon follower's leader (its
        booking and front): the plan approaches a stop L + g0 + margin behind where the leader is
        now, and must keep behind it (:meth:`_clear_behind`)."""
        p, path = self.model, ego.path
        v_lim, a_max = path.speed_limit_mps, p.accel_max_mps2
        stop_at = path.s_entry if lead is None else lead[1] - self._platoon_gap_m
        rg = self.ledger.grid(mem.known)
        s, v = kin.tick_update(ego.s_m, ego.speed_mps, accel, v_lim, p)  # the start of the next tick
        last_t = -math.inf
        for g in range(ego.tick + 1, ego.tick + 1 + self.max_wait_ticks):
            if lead is not None and s + v * v * self._quad > stop_at + 1e-9:  # it cannot keep behind
                break
            d = max(0.0, path.s_entry - s)
            arrival_s = (g - 1) * p.dt_s + kin.earliest_arrival_s(d, v, v_lim, a_max)  # tick g starts at (g − 1)·dt
            if arrival_s != last_t and (lead is None or self._clear_behind(ego, g, s, v, *lead)):
                last_t = arrival_s
                arrival_v = min(v_lim, math.sqrt(v * v + 2.0 * a_max * d))
                b = self.ledger.booking(ego.vehicle_id, path.lane_in, path.movement, arrival_s, arrival_v)
                if b is not None and self.ledger.free(rg, b, ego.t_s):
                    planned = replace(mem, stop_at_m=stop_at, lead=None if lead is None else lead[0])
                    return self._announce(ego, view, planned, b, g, (s, v), out)
            s, v = kin.tick_update(s, v, kin.accel_to_stop_comfortably(s, v, stop_at, 0.0, p), v_lim, p)
        return replace(mem, next_book_tick=ego.tick + self.retry_ticks)

    def _announce(
        self,
        ego: Ego,
        view: Perception,
        mem: ZsrMemory,
        b: Booking,
        go_tick: int,
        go_state: tuple[float, float],
        out: list[Outgoing],
    ) -> ZsrMemory:
        """Broadcast booking ``b`` to every vehicle before its line; the memory of a booked vehicle."""
        distance = max(0.0, ego.path.s_entry - ego.s_m)  # a front within 1 nm past the line is at it
        receivers = self._before_line(ego, view)
        path = ego.path
        body = ZsrBook(ego.tick, distance, b.arrival_s, b.arrival_speed_mps, path.lane_in, path.movement)
        out.append(Outgoing(receivers, body))
        return replace(
            mem,
            phase=BOOKED,
            mine=b,
            mine_tick=ego.tick,
            mine_distance_m=distance,
            go_tick=go_tick,
            go_s_m=go_state[0],
            go_speed_mps=go_state[1],
            informed=frozenset(receivers),
        )

    # --- platoons ----------------------------------------------------------------------------
    def _platoon_leader(self, ego: Ego, view: Perception, mem: ZsrMemory) -> tuple[Booking, float] | None:
        """Its leader's booking and front (m, on this path), if this vehicle may book right behind
        it: it has listened, its leader is of its lane, before the line, holds a booking it knows,
        fewer than ``platoon_max`` of its lane are before the line ahead, and they are queued at
        the line (the leader within its share of the queue, :data:`QUEUED_M`)."""
        path, prm = ego.path, self.params
        if mem.phase != IDLE or path.s_entry - ego.s_m > prm.book_horizon_m:
            return None
        if ego.tick < mem.first_tick + prm.listen_ticks or ego.tick < mem.next_book_tick:
            return None
        leader = view.leader(path.lane_in, path.movement, ego.s_m)
        rec = view.records.get(leader[2]) if leader is not None else None
        if leader is None or rec is None or rec.past_line or rec.lane_in != path.lane_in:
            return None
        lane = path.lane_in
        ahead = sum(1 for r in view.records.values() if r.lane_in == lane and not r.past_line and r.s_m > ego.s_m)
        if ahead >= prm.platoon_max or path.s_entry - leader[0] > (ahead - 1) * self._platoon_gap_m + QUEUED_M:
            return None  # too many ahead, or they do not stand queued at the line
        lead = next((b for b in mem.known if b.vehicle_id == leader[2]), None)
        return (lead, leader[0]) if lead is not None else None

    def _clear_behind(self, ego: Ego, go_tick: int, s: float, v: float, lead: Booking, lead_s: float) -> bool:
        """Whether a_max from (``s``, ``v``) at ``go_tick`` keeps this vehicle's stopping point (at
        b_max) L + g0 + ``platoon_margin_m`` behind the leader's at every tick until its rear has
        left the junction: the leader where it is now (``lead_s``) until its booked arrival, on
        its booked profile after (where a leader that keeps its booking is at least)."""
        p, path = self.model, ego.path
        prof = Profile(lead.arrival_s, lead.arrival_speed_mps, p.speed_limit_mps(lead.movement), p.accel_max_mps2)
        quad, gap = self._quad, self._platoon_gap_m
        s_out = self.world.junction_occupancy(path.lane_in, path.movement)[1]
        j = go_tick
        while s < s_out:
            t = (j - 1) * p.dt_s
            if t < lead.arrival_s:
                lead_stop = lead_s
            else:
                u = prof.speed_at(t)
                lead_stop = path.s_entry + prof.distance_at(t) + u * u * quad
            if s + v * v * quad > lead_stop - gap:
                return False
            s, v = kin.tick_update(s, v, p.accel_max_mps2, path.speed_limit_mps, p)
            j += 1
        return True
