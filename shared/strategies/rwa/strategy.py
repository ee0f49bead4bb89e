"""RWA: right-of-way assignment negotiated one to one over V2V (paper II.B.2 and III; SPEC §6.2).

Who talks to whom. The first vehicle of each inbound lane (its *lane head*), once in the control
zone, exchanges intentions with every vehicle in the junction (it asks) and with the head of every
other lane (the one with the smaller id asks), one message to one vehicle. Vehicles of the same
inbound lane never conflict (that is car following).

How a pair is decided. The asker (the *decider*) holds both intentions and sees both positions.
No conflict in the footprint-derived table → nothing to do. Otherwise:

1. a vehicle already in the junction goes first over one that is not; then a vehicle that can
   no longer stop before its conflict zone, braking hard, goes first — the other one judged as
   it will be when it hears the verdict, a tick plus the channel's delay after the frame, having
   driven those ticks at up to a_max;
2. else priority A over B — straight > left > right; closer to the conflict point; lanes 3 and 7
   before 1 and 5 — and B is mapped onto A's path as B' (:mod:`.rwa_areas`): in a forbidden area
   B yields; in A's free area ahead of it B goes first; in A's free area behind it B follows
   (which binds no one yet); in the negotiation area B asks A for the right of way and A grants it
   with probability ``rwa_accept_probability`` from its own seeded stream — granted, B goes first
   and A keeps the gap to B'; refused, B yields.

The decider sends the outcome (``row_assign``); a negotiation adds ``row_request`` and
``row_reply``. Every pair thus ends with an order that holds until the first vehicle has cleared
its conflict zone, when it tells the second (``release``): it is never renegotiated.

How a vehicle drives. The second of a pair keeps its virtual vehicle in the free area behind the
first (eq. 1 for the same intention, eq. 2 otherwise), braking comfortably where that suffices.
A lane head that has not settled every pair, and every vehicle behind a lane head, keeps able to
stop at its stop line. At most ``rwa_max_streams`` streams (a stream: the vehicles of one inbound
lane) are in the junction at once.

Deadlock. Pairwise orders can form a cycle (three heads, each yielding to the next), and then
they all stand. Among the lane heads that have stood still for ``rwa_deadlock_wait_s`` and are not
stuck right behind a standing vehicle of their own lane, the one standing longest (every vehicle
sees the same frame) takes the right of way over the other
standing ones and tells each of them (``row_override``); no moving vehicle is ever asked to yield
by it. One that started to move in the very tick of the break, and is past its line when it
hears, refuses (``row_override_refused``) and keeps going first; the winner, barely off its line,
yields when it hears. The break is recorded on the
winner's junction entry.

Platoons (``rwa_platoon_max`` ≥ 2; issue 13; :mod:`.platoon`). A lane head invites its close
followers of the same intention; the run of them that join are its members, named in its intent
query or reply; the pair is classified with the platoon's extent, and a partner that yields to the head
(a settled order) yields to each member too (telling it, ``platoon_assign``), which then never
negotiates with it. docs/model.md, "RWA", has each rule and why it is safe.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Final

import numpy as np
from mypy_extensions import mypyc_attr

from shared.model import kinematics as kin
from shared.model.conflicts import Conflict, ConflictTable, conflict_table
from shared.model.geometry import World
from shared.model.perception import Perception
from shared.protocol.bodies import Body
from shared.protocol.fields import MessageError
from shared.protocol.statecodec import register
from shared.strategies.base import Message, Outgoing
from shared.strategies.driving import (
    before_line,
    cannot_stop_before,
    follow_accel,
    keep_behind,
    past_line,
    stop_line_accel,
)
from shared.strategies.rwa.areas import Area, classify, priority_key
from shared.strategies.rwa.bodies import (
    NO_CONFLICT,
    IntentQuery,
    IntentReply,
    PlatoonAssign,
    PlatoonCheck,
    PlatoonInvite,
    PlatoonJoin,
    PlatoonQuery,
    PlatoonReply,
    Release,
    RowAssign,
    RowOverride,
    RowOverrideRefused,
    RowReply,
    RowRequest,
)
from shared.strategies.rwa.params import RwaParams
from shared.strategies.rwa.platoon import OwnPlatoon, close_followers, members_of, tail_m
from shared.strategies.step import Decision, Ego

_new_tuple: Final = tuple.__new__  # a NamedTuple from its fields' tuple, without its Python-level __new__

# message kinds, as counted (the bodies are in .bodies)
# (Final: compiled, each is a C static, not a lookup in the module's globals every time it is read)
INTENT_QUERY: Final = IntentQuery.kind
INTENT_REPLY: Final = IntentReply.kind
ROW_ASSIGN: Final = RowAssign.kind
ROW_REQUEST: Final = RowRequest.kind
ROW_REPLY: Final = RowReply.kind
RELEASE: Final = Release.kind
ROW_OVERRIDE: Final = RowOverride.kind  # a deadlock break: the sender goes first
OVERRIDE_REFUSED: Final = RowOverrideRefused.kind  # the receiver had already entered the junction
PLATOON_CHECK: Final = PlatoonCheck.kind
PLATOON_AREAS: Final = ("platoon", "platoon_override")  # orders held with a platoon member, not negotiated
_NONE: Final[frozenset[int]] = frozenset()


@dataclass(frozen=True)
class Relation:
    """The order of one conflicting pair, as this vehicle knows it."""

    first: int  # vehicle id that goes first, or NO_CONFLICT
    #: how it was decided: an Area value, "in_junction", "committed", "granted", "refused", "none", "deadlock"
    area: str
    pending: bool = False  # a request or its answer is on its way: the first above is provisional
    cleared: bool = False  # the first has left its conflict zone: the pair is over
    since: int = -1  # the tick this order was set (a release keeps it)

    @property
    def binds(self) -> bool:
        return self.first != NO_CONFLICT and not self.cleared


@dataclass(frozen=True)
class RwaMemory:
    intents: dict[int, str] = field(default_factory=dict)  # others' movements, learned over V2V
    asked: frozenset[int] = frozenset()  # vehicles this one sent an intent query to
    relations: dict[int, Relation] = field(default_factory=dict)
    #: partner → (what this vehicle waits for from it, the tick it began waiting or last asked again)
    waits: dict[int, tuple[str, int]] = field(default_factory=dict)
    #: partner this vehicle overrode → (the tick of the override, partner past its line the tick after)
    overrides: dict[int, tuple[int, bool]] = field(default_factory=dict)
    #: deadlock winner → the tick this vehicle saw it win over it (its override is due the tick after)
    expected: dict[int, int] = field(default_factory=dict)
    #: platoon head → its members, as its platoon_query or platoon_reply named them [issue 13]
    platoons: dict[int, tuple[int, ...]] = field(default_factory=dict)
    own: OwnPlatoon | None = None  # this vehicle's own platoon, once it is a lane head [issue 13]
    #: partners whose assignment is overdue (not in a round trip after this vehicle's intent reply,
    #: retransmissions or not): it keeps able to stop before their zones until it comes [issue 13]
    overdue: frozenset[int] = frozenset()


# what a checkpoint may carry of this strategy's memory (shared.protocol.statecodec); bump on field changes
register(Relation, "rwa.relation", version=2)
register(RwaMemory, "rwa.memory", version=4)
register(Area, "rwa.area", version=1)


# compiled (setup.py) as a Python class: its methods stay attributes that tests can wrap
@mypyc_attr(native_class=False)
class RwaStrategy:
    name = "rwa"

    def __init__(self, world: World, params: RwaParams):
        self.world = world
        self.model = world.params
        self.params = params
        self.table = conflict_table(world.params)
        self.figures = _Figures(world, params, self.table)
        #: a verdict reaches the other vehicle of a pair this many ticks after the frame it was decided
        #: on; until it hears, the other drives as it would without it (at up to a_max)
        self.verdict_lag_ticks = 1 + max(params.channel_delay_ticks, 0)
        #: the last :meth:`deadlock_winner` answered: (view, t_s, answer). It is a function of the
        #: perception and the time alone, asked by every lane head of a tick: found once per tick
        #: (the view is held, so no other perception can take its identity)
        self._deadlock_memo: tuple[Perception, float, tuple[int | None, frozenset[int]]] | None = None

    # --- geometry of a pair ---------------------------------------------------------------
    def conflict(self, lane_a: int, mv_a: str, lane_b: int, mv_b: str) -> Conflict | None:
        return _conflict(self.figures, lane_a, mv_a, lane_b, mv_b)

    def committed_to_zone(self, s: float, v: float, zone_lo: float) -> bool:
        """Cannot stop before the conflict zone even braking at b_max."""
        return cannot_stop_before(s, v, zone_lo, self.model)

    def committed_when_told(self, s: float, v: float, movement: str, zone_lo: float) -> bool:
        """The other vehicle of a pair, at ``s`` (m) and ``v`` (m/s) on the frame, cannot stop before
        its conflict zone at ``zone_lo`` (m) by the time it hears the verdict: it drives
        ``verdict_lag_ticks`` ticks (one, plus the channel's delay) at up to a_max first.

        Judged on the frame alone, a vehicle that could just stop there is told to yield a tick
        later, when it no longer can, and stops inside the zone (seen: rwa λ = 700 seed 2, with
        platoons, t = 1169 s); this vehicle itself acts on the verdict in the tick it decides."""
        p = self.model
        v_lim = p.speed_limit_mps(movement)
        for _ in range(self.verdict_lag_ticks):
            s, v = kin.tick_update(s, v, p.accel_max_mps2, v_lim, p)
        return cannot_stop_before(s, v, zone_lo, p)

    def decide_pair(
        self,
        me: int,
        my: tuple[int, str, float, float],
        other: int,
        its: tuple[int, str, float, float],
        tails: tuple[float, float] = (0.0, 0.0),
    ) -> tuple[int, str]:
        """The decider's verdict for a pair: (first vehicle or NO_CONFLICT, how). ``tails``: the
        extent (m) of this vehicle's and the other's platoon behind its front, added to its zone
        length in the mapping so that a platoon is classified as one body (0: no platoon)."""
        c = self.conflict(my[0], my[1], its[0], its[1])
        if c is None:
            return NO_CONFLICT, "none"
        p = self.model
        # a vehicle already past its stop line goes first: it may have moved on since the frame
        # this is decided on, while a lane head not yet settled can always stop at its line
        my_in = past_line(self.world.path(my[0], my[1]), my[2])
        its_in = past_line(self.world.path(its[0], its[1]), its[2])
        if my_in != its_in:
            return (me if my_in else other), "in_junction"
        my_commit = self.committed_to_zone(my[2], my[3], c.a_interval[0])
        its_commit = self.committed_when_told(its[2], its[3], its[1], c.b_interval[0])
        if my_commit != its_commit:
            return (me if my_commit else other), "committed"
        if my_commit and its_commit:  # both past stopping: the one nearer its zone (should not occur)
            return (me if c.a_interval[0] - my[2] <= c.b_interval[0] - its[2] else other), "committed"
        my_key = priority_key(my[1], c.a_point_s - my[2], my[0], p.lane_order)
        its_key = priority_key(its[1], c.b_point_s - its[2], its[0], p.lane_order)
        if my_key <= its_key:
            a, b, sa, va, sb, vb, za, zb = me, other, my[2], my[3], its[2], its[3], c.a_interval, c.b_interval
            ta, tb = tails
        else:
            a, b, sa, va, sb, vb, za, zb = other, me, its[2], its[3], my[2], my[3], c.b_interval, c.a_interval
            tb, ta = tails
        if ta or tb:  # a platoon: its zone reaches back to its last member's
            za, zb = (za[0], za[1] + ta), (zb[0], zb[1] + tb)
        area, _ = classify(sa, va, za, sb, vb, zb, my[1] == its[1], p)
        return (b if area == Area.FREE_FRONT else a), area.value

    # --- deadlocks ---------------------------------------------------------------------------
    def deadlock_winner(self, view: Perception, t_s: float) -> tuple[int | None, frozenset[int]]:
        """The lane head that has stood longest, and the heads standing for ``rwa_deadlock_wait_s``.

        Among standing heads the winner goes first over the others; a moving vehicle is never
        asked to yield by this, so the rule is safe whatever the relations were.
        """
        memo = self._deadlock_memo
        if memo is not None and memo[0] is view and memo[1] == t_s:
            return memo[2]
        answer = self._deadlock_winner(view, t_s)
        self._deadlock_memo = (view, t_s, answer)
        return answer

    def _deadlock_winner(self, view: Perception, t_s: float) -> tuple[int | None, frozenset[int]]:
        """:meth:`deadlock_winner`, found."""
        p, wait_s = self.model, self.figures.deadlock_wait_s
        standing = [
            h
            for h in view.lane_heads.values()
            if h.in_control_zone and h.stopped_since_s is not None and t_s - h.stopped_since_s >= wait_s
        ]
        if len(standing) < 2:  # (most heads, most ticks: no head is asked whether it is blocked)
            return None, _NONE
        # a head standing right behind a standing vehicle of its own lane could not move if it won
        free = [
            h
            for h in standing
            if not view.blocked(
                h.lane_in,
                p.spawn_distance_m - p.junction_half_m - h.distance_m,
                p.standstill_gap_m + 1.0,
                p.stopped_speed_mps,
            )
        ]
        if not free:
            return None, _NONE
        order = p.lane_order
        w = min(free, key=lambda h: (h.stopped_since_s, order.index(h.lane_in)))
        return w.vehicle_id, frozenset(h.vehicle_id for h in standing)

    def decide(
        self, ego: Ego, view: Perception, inbox: Sequence[Message], memory: Any, rng: np.random.Generator
    ) -> Decision:
        mem: RwaMemory = memory or RwaMemory()
        k = self.figures
        if not inbox and _holds_nothing(mem):
            head = view.lane_heads.get(ego.path.lane_in)
            is_head = head is not None and head.vehicle_id == ego.vehicle_id
            if not (is_head and head is not None and head.in_control_zone):
                # nobody to talk to, nothing held or awaited: every step below would leave all
                # as it is, so only the acceleration is computed (most vehicles, most ticks:
                # the queues; the result is the same to the bit — reference runs)
                return Decision(_quiet_accel(k, ego, view), (), mem)
        t = _Work(k, ego, view, dict(mem.intents), dict(mem.relations), set(mem.asked))
        t.overrides, t.expected = dict(mem.overrides), dict(mem.expected)
        t.platoons, t.own = dict(mem.platoons), mem.own
        if inbox:  # (an empty Sequence is not iterated: that builds an iterator)
            for m in inbox:  # 1. what the others said
                self._hear(t, m, rng)
        if t.expected or t.overrides:  # 1b. an override or a refusal that did not come
            _missing_deadlock_messages(t, inbox)
        if t.to_decide:  # 2. pairs this vehicle decides
            self._decide_pairs(t)
        _forget_and_release(t)  # 3. vehicles gone; pairs this one has cleared
        is_head, resolved, note = self._talk(t)  # 4. a lane head talks to the junction and the heads
        if k.platoons_on:
            self._platoon_followers(t)  # 4b. orders with the members of platoons
            self._behind_my_seconds(t)  # 4c. first over members that follow one this vehicle goes first over
        waits = _time_outs(t, mem.waits)  # 5. answers overdue: ask again; releases overdue: expire
        overdue = _overdue(t, waits, mem.overdue)
        accel = _accel(t, is_head, resolved, overdue)  # 6. acceleration
        memory_out = _memory_out(mem, t, waits, overdue)
        return Decision(accel, tuple(t.out), memory_out, note)

    def _hear(self, t: _Work, m: Message, rng: np.random.Generator) -> None:
        """Take one message in; :class:`MessageError` for one that cannot be part of a pair.

        Every message may come twice (a retransmission) or late: an intention is taken again, a
        query answered again; a reply to a pair already decided is a retransmitted one (the
        assignment was lost) and gets the pair's current order again; an assignment for a pair
        this vehicle already holds an order for, an override already applied, are old news."""
        me, x, body = t.ego.vehicle_id, m.sender, m.body
        if x == me:
            raise MessageError(f"a {m.kind} from this vehicle itself")
        platoon = isinstance(
            body, (PlatoonInvite, PlatoonJoin, PlatoonAssign, PlatoonCheck, PlatoonQuery, PlatoonReply)
        )
        if platoon and not self.figures.platoons_on:
            raise MessageError(f"a {m.kind} from vehicle {x}, but platoons are off (rwa_platoon_max = 1)")
        if isinstance(body, (PlatoonInvite, PlatoonJoin, PlatoonAssign, PlatoonCheck)):
            self._hear_platoon(t, x, body)
            return
        if isinstance(body, (PlatoonQuery, PlatoonReply)):
            t.platoons[x] = self._checked_members(t, x, body.members)
        if not isinstance(body, (IntentQuery, IntentReply)) and x not in t.intents:
            # every other message of a pair comes after both intentions were exchanged
            raise MessageError(f"a {m.kind} from vehicle {x}, whose intention this one does not know")
        rel = t.relations.get(x)
        if isinstance(body, IntentQuery):
            t.intents[x] = body.movement
            self._answer_query(t, x, rel)
        elif isinstance(body, IntentReply):
            t.intents[x] = body.movement
            if rel is not None:  # it asks again: the assignment was lost
                t.send(x, RowAssign(rel.first, rel.area), retransmission=True)
                if rel.cleared:
                    t.send(x, Release(), retransmission=True)
            elif x not in t.to_decide:
                t.to_decide.append(x)
        elif isinstance(body, RowAssign):
            if body.first not in (me, x, NO_CONFLICT):
                raise MessageError(f"a row_assign from vehicle {x} naming vehicle {body.first} first")
            if rel is None:
                negotiate = body.how == Area.NEGOTIATION.value and body.first == x
                t.set(x, Relation(body.first, body.how, pending=negotiate))
                if negotiate:  # I am B, in A's negotiation area: ask
                    t.send(x, RowRequest())
        elif isinstance(body, RowRequest):
            self._answer_request(t, x, rel, rng)
        elif isinstance(body, RowReply):
            if rel is None or rel.pending or rel.area not in ("granted", "refused"):  # else a duplicate
                t.set(x, Relation(me if body.granted else x, "granted" if body.granted else "refused"))
        elif isinstance(body, Release):
            if rel is not None:
                t.relations[x] = replace(rel, cleared=True)
        elif isinstance(body, RowOverride):
            t.expected.pop(x, None)
            if rel is None or (rel.first, rel.area) != (x, "deadlock"):
                _overridden(t, x)
        elif isinstance(body, RowOverrideRefused):
            t.overrides.pop(x, None)
            t.set(x, Relation(x, "in_junction"))

    # --- platoons [issue 13] ----------------------------------------------------------------

    def _answer_query(self, t: _Work, x: int, rel: Relation | None) -> None:
        """Answer ``x``'s intent query: once this vehicle's platoon is formed (if one is forming);
        with the order held, if ``x`` is a member of a platoon this vehicle yields to or took
        first over (it never exchanged intentions with ``x``); else with its intention."""
        own = t.own
        if own is not None and not own.formed:
            if x not in own.deferred:
                t.own = replace(own, deferred=(*own.deferred, x))
        elif rel is not None and rel.area in PLATOON_AREAS:
            t.send(x, PlatoonAssign(t.ego.path.movement, rel.first, rel.area))
        else:
            t.send(x, _intent_reply(t))

    def _checked_members(self, t: _Work, x: int, members: tuple[int, ...]) -> tuple[int, ...]:
        """The members ``x`` names that are still seen (in order); :class:`MessageError` if one is
        this vehicle, ``x`` itself, or seen elsewhere than behind ``x`` in its inbound lane."""
        r, me, records = t.view.records.get(x), t.ego.vehicle_id, t.view.records
        for f in members:
            m = records.get(f)
            if f in (x, me) or (r is not None and m is not None and (m.lane_in != r.lane_in or m.s_m >= r.s_m)):
                raise MessageError(f"vehicle {x} names vehicle {f} a member of its platoon")
        return tuple(f for f in members if f in records)

    def _hear_platoon(self, t: _Work, x: int, body: Body) -> None:
        """Take in an invitation, an answer to one, an order held with a member, or a check."""
        me, rel, own = t.ego.vehicle_id, t.relations.get(x), t.own
        if isinstance(body, PlatoonInvite):  # answered only with the same intention, once
            if body.movement == t.ego.path.movement and own is None:
                t.send(x, PlatoonJoin(t.ego.path.movement))
                t.own = OwnPlatoon(formed=True)  # in a platoon (or about to be): it forms none of its own
        elif isinstance(body, PlatoonJoin):
            if own is None or x not in own.candidates:
                raise MessageError(f"a platoon_join from vehicle {x}, which this one did not invite")
            if not own.formed and x not in dict(own.joined):  # else late, or a copy
                t.own = replace(own, joined=(*own.joined, (x, body.movement)))
        elif isinstance(body, PlatoonAssign):
            if body.first not in (me, x) or body.how not in PLATOON_AREAS:
                raise MessageError(f"a platoon_assign from vehicle {x} naming vehicle {body.first} {body.how}")
            t.intents.setdefault(x, body.movement)
            if rel is None:  # else old news (a copy), or a pair settled between the two directly
                t.set(x, Relation(body.first, body.how))
        elif isinstance(body, PlatoonCheck) and rel is not None and rel.area in PLATOON_AREAS:
            t.send(x, PlatoonAssign(t.ego.path.movement, rel.first, rel.area), retransmission=True)

    def _formed(self, t: _Work) -> bool:
        """A lane head's platoon: invite the close followers (unless another lane head in the
        control zone has stood for ``rwa_platoon_starve_s``: then no platoon, so that no crossing
        stream waits for one); formed once the joins are in (a round trip), with the run of them
        that joined (a join lost or late only makes it shorter); then answer the deferred queries."""
        own, ego, view = t.own, t.ego, t.view
        if own is None:
            starve = self.params.platoon_starve_s
            standing = any(
                h.in_control_zone and h.stopped_since_s is not None and ego.t_s - h.stopped_since_s >= starve
                for h in view.lane_heads.values()
                if h.lane_in != ego.path.lane_in
            )
            n = self.params.platoon_max - 1
            cands = (
                () if standing else close_followers(view, ego.vehicle_id, n, self.params.platoon_headway_s, self.model)
            )
            own = OwnPlatoon(cands, ego.tick, formed=not cands)
            for c in cands:
                t.send(c, PlatoonInvite(ego.path.movement))
        if not own.formed and ego.tick >= own.since + self.figures.round_trip_ticks:  # the joins are in
            own = replace(own, formed=True, members=members_of(ego.path.movement, own.candidates, own.joined))
        t.own = own
        if own.formed and own.deferred:
            t.own = replace(own, deferred=())
            for x in own.deferred:
                self._answer_query(t, x, t.relations.get(x))
        return own.formed

    def _platoon_followers(self, t: _Work) -> None:
        """Orders with the members of the platoons this vehicle holds a settled pair with: the
        head goes first → so does each member it has no pair of its own with, if this vehicle can
        still yield (told to the member: ``platoon_assign``). (The one change of such an order
        afterwards: :meth:`_behind_my_seconds`.)"""
        ego, view = t.ego, t.view
        for x, members in t.platoons.items():
            rel = t.relations.get(x)
            if rel is None or rel.pending or rel.first != x:
                continue
            c = self.conflict(ego.path.lane_in, ego.path.movement, view.records[x].lane_in, t.intents[x])
            if c is None or not before_line(ego) or self.committed_to_zone(ego.s_m, ego.speed_mps, c.a_interval[0]):
                continue
            for f in members:
                if f in view.records and f not in t.relations and f not in t.intents and f not in t.asked:
                    t.intents[f] = t.intents[x]
                    t.set(f, Relation(f, "platoon"))
                    t.send(f, PlatoonAssign(ego.path.movement, f, "platoon"))

    def _behind_my_seconds(self, t: _Work) -> None:
        """A member this vehicle yields to ("platoon") that follows, on the same path, a vehicle
        still at its line that this vehicle goes first over (an order agreed at both ends, a
        deadlock break once it can no longer be refused) reaches its zone only after that one,
        which waits for this vehicle: so this vehicle goes first over the member too, without a
        message (the member, which thinks it goes first, keeps following). Checked every tick:
        if that order turns (the vehicle ahead breaks a deadlock over this one, or is granted
        its request: both only while this one can still yield), it yields to the member again."""
        me, view = t.ego.vehicle_id, t.view
        seconds = []
        for y, rel in t.relations.items():
            r = view.records.get(y)
            if (
                rel.first == me
                and not rel.pending
                and rel.area not in PLATOON_AREAS  # an order agreed at both ends
                and r is not None
                and not (rel.area == "deadlock" and y in t.overrides)  # that can no longer be refused
            ):
                seconds.append((r.lane_in, t.intents.get(y), r.s_m, r.past_line))
        for f, fr in list(t.relations.items()):
            r = view.records.get(f)
            flipped = fr.area == "platoon_override"
            if r is None or fr.cleared or not (flipped or (fr.first, fr.area) == (f, "platoon")):
                continue
            ahead = any(
                lane == r.lane_in and mv == t.intents.get(f) and s > r.s_m and (flipped or not past)
                for lane, mv, s, past in seconds
            )
            if ahead and not flipped:
                t.set(f, Relation(me, "platoon_override"))
            elif flipped and not ahead:
                t.set(f, Relation(f, "platoon"))

    def _answer_request(self, t: _Work, x: int, rel: Relation | None, rng: np.random.Generator) -> None:
        """A's answer to B's request: drawn once (a retransmitted request gets the same answer
        again); refused, whatever the draw, once A can no longer stop before its conflict zone."""
        me = t.ego.vehicle_id
        if rel is not None and rel.area in ("granted", "refused") and not rel.pending:
            t.send(x, RowReply(rel.area == "granted"), retransmission=True)
            return
        granted = bool(rng.random() < self.params.accept_probability)
        if granted:
            r = t.view.records.get(x)
            c = None if r is None else self.conflict(t.ego.path.lane_in, t.ego.path.movement, r.lane_in, t.intents[x])
            granted = c is not None and not self.committed_to_zone(t.ego.s_m, t.ego.speed_mps, c.a_interval[0])
        t.set(x, Relation(x if granted else me, "granted" if granted else "refused"))
        t.send(x, RowReply(granted))

    def _decide_pairs(self, t: _Work) -> None:
        """Decide the pairs whose intentions came in answer to this vehicle's queries."""
        me, ego = t.ego.vehicle_id, t.ego
        mine = (ego.path.lane_in, ego.path.movement, ego.s_m, ego.speed_mps)
        for x in t.to_decide:
            r = t.view.records.get(x)
            if r is None:
                continue
            tails = (0.0, 0.0)
            if t.own is not None or x in t.platoons:  # platoons: each counts with its extent
                own = t.own.members if t.own is not None else ()
                tails = (tail_m(t.view, me, own), tail_m(t.view, x, t.platoons.get(x, ())))
            first, how = self.decide_pair(me, mine, x, (r.lane_in, t.intents[x], r.s_m, r.speed_mps), tails)
            negotiate = how == Area.NEGOTIATION.value
            t.set(x, Relation(first, how, pending=negotiate and first == x))
            t.send(x, RowAssign(first, how))
            if negotiate and first == x:  # the decider itself is B: ask at once
                t.send(x, RowRequest())

    def _talk(self, t: _Work) -> tuple[bool, bool, str]:
        """A lane head in the control zone asks the intentions of the vehicles in the junction and
        of the other lane heads, and breaks a deadlock if it is the winner. Returns whether this
        vehicle is its lane's head, whether every pair with its partners is settled, the note."""
        me, path, view = t.ego.vehicle_id, t.ego.path, t.view
        head = view.lane_heads.get(path.lane_in)
        is_head = head is not None and head.vehicle_id == me
        if head is None or not is_head or not head.in_control_zone:
            return is_head, False, ""
        if self.figures.platoons_on and not self._formed(t):  # a platoon forming: talk once it is formed
            return is_head, False, ""
        partners = [v for v in view.junction_occupants if view.records[v].lane_in != path.lane_in]
        partners += [h.vehicle_id for h in view.lane_heads.values() if h.in_control_zone and h.lane_in != path.lane_in]
        for x in partners:
            if x in t.intents or x in t.asked:
                continue
            if x in view.junction_occupants or me < x:
                t.send(x, _intent_query(t))
                t.asked.add(x)
        winner, standing = self.deadlock_winner(view, t.ego.t_s)
        note = ""
        if winner == me:  # the winner goes first over the standing partners, and tells them
            for x, rel in list(t.relations.items()):
                if x in standing and rel.binds and rel.first != me:
                    t.set(x, Relation(me, "deadlock"))
                    t.send(x, RowOverride())
                    t.overrides[x] = (t.ego.tick, False)
                    note = "deadlock_break"
        elif winner is not None and me in standing:  # the winner's override is due next tick
            held = t.relations.get(winner)
            # an order set two ticks ago or more is known alike at both ends (over an ideal channel)
            if held is not None and held.binds and held.first != winner and held.since <= t.ego.tick - 2:
                t.expected[winner] = t.ego.tick
        resolved = all(x in t.relations and not t.relations[x].pending for x in partners)
        return is_head, resolved, note


# --- the steps every vehicle holding pairs takes every tick, and what they call: functions, which
# compiled code calls natively (a method of RwaStrategy, a Python class, is looked up by name and
# called through Python); what they read of the strategy is in the native _Figures of t.k


def _intent_query(t: _Work) -> IntentQuery:
    """This vehicle's intent query: naming its platoon's members if it heads one."""
    own, mv = t.own, t.ego.path.movement
    return PlatoonQuery(mv, own.members) if own is not None and own.members else IntentQuery(mv)


def _intent_reply(t: _Work) -> IntentReply:
    """This vehicle's intent reply: naming its platoon's members if it heads one."""
    own, mv = t.own, t.ego.path.movement
    return PlatoonReply(mv, own.members) if own is not None and own.members else IntentReply(mv)


def _unheard(t: _Work) -> list[int]:
    """Partners a lane head in the control zone waits to be asked by (a lane head of a lower
    id whose intention it does not know): if one holds an order with it as a platoon member
    and its ``platoon_assign`` was lost, a ``platoon_check`` gets it again. Over an ideal
    channel the lower id asks within a tick or two, so the check never goes out."""
    if not t.k.platoons_on:
        return []
    me, view = t.ego.vehicle_id, t.view
    head = view.lane_heads.get(t.ego.path.lane_in)
    if head is None or head.vehicle_id != me or not head.in_control_zone:
        return []
    return [
        h.vehicle_id
        for h in view.lane_heads.values()
        if h.in_control_zone and h.vehicle_id < me and h.vehicle_id not in t.intents and h.vehicle_id not in t.asked
    ]


def _overridden(t: _Work, x: int) -> None:
    """``x`` broke a deadlock over this vehicle: it yields, or refuses if already inside."""
    if not before_line(t.ego):  # too late: already inside, it goes first
        t.set(x, Relation(t.ego.vehicle_id, "in_junction"))
        t.send(x, RowOverrideRefused())
    else:
        t.set(x, Relation(x, "deadlock"))


def _missing_deadlock_messages(t: _Work, inbox: Sequence[Message]) -> None:
    """Every vehicle sees the same frame, so a deadlock break is known at both ends without
    its messages: an override that was due in this inbox and did not come is applied as if it
    had; a refusal due in this inbox (the overridden vehicle was past its line the tick after
    the override, where it decided) and not come is taken as given. Over an ideal channel
    both always come, so neither stands in for anything there."""
    tick, came = t.ego.tick, {(m.sender, m.kind) for m in inbox}
    for w, seen in list(t.expected.items()):
        if seen < tick - 1:
            del t.expected[w]
        elif seen == tick - 1:
            del t.expected[w]
            if (w, ROW_OVERRIDE) not in came and w in t.intents:
                _overridden(t, w)
    for x, (sent, past) in list(t.overrides.items()):
        if tick == sent + 1:
            r = t.view.records.get(x)
            t.overrides[x] = (sent, r is not None and r.past_line)
        elif tick >= sent + 2:
            del t.overrides[x]
            if past and (x, OVERRIDE_REFUSED) not in came:
                t.set(x, Relation(x, "in_junction"))


def _forget_and_release(t: _Work) -> None:
    """Forget vehicles that are gone; tell the second of a pair when this one has cleared it."""
    me, path, records = t.ego.vehicle_id, t.ego.path, t.view.records
    relations = t.relations
    gone: list[int] = []
    for x, rel in relations.items():  # (a value replaced below keeps the dictionary's keys and order)
        if x not in records:
            gone.append(x)
        elif rel.first == me and not rel.cleared:
            c = _conflict(t.k, path.lane_in, path.movement, records[x].lane_in, t.intents[x])
            assert c is not None  # decide_pair names a first vehicle only for a conflicting pair
            if t.ego.s_m >= c.a_interval[1]:
                if rel.area not in PLATOON_AREAS:  # the other one sees a member leave its zone
                    t.send(x, Release())
                relations[x] = replace(rel, cleared=True)
        elif rel.area == "platoon" and rel.binds and _left_zone(t, x):  # a member has crossed
            relations[x] = replace(rel, cleared=True)
    for x in gone:
        del relations[x]
    # what is gone is forgotten; containers that hold nothing gone are kept (most ticks: none built)
    for x in t.intents:
        if x not in records:
            for y in [y for y in t.intents if y not in records]:
                del t.intents[y]
            break
    for x in t.asked:
        if x not in records:  # = asked & records, without a set of every record
            t.asked = {y for y in t.asked if y in records}
            break
    for x in t.platoons:
        if x not in records:
            t.platoons = {y: m for y, m in t.platoons.items() if y in records}
            break


def _time_outs(t: _Work, before: dict[int, tuple[str, int]]) -> dict[int, tuple[str, int]]:
    """What this vehicle waits for from each partner, since when; what is overdue is asked for
    again (a retransmission) — an intention (``intent_query``), an assignment (this vehicle's
    ``intent_reply`` again: the decider answers it with the pair's order), an answer to a
    request (``row_request``) — and a release overdue, once the sensors show the first past
    its conflict zone, is taken as given. Returns the waits to remember."""
    tick, records = t.ego.tick, t.view.records
    waits: dict[int, tuple[str, int]] = {}
    partners = set(t.intents)  # | relations | asked | unheard, by compiled set operations
    if t.relations:  # (each update of a set by an empty one is a call)
        partners.update(t.relations)
    if t.asked:
        partners.update(t.asked)
    if t.k.platoons_on:
        partners.update(_unheard(t))
    for x in sorted(partners):
        rel = t.relations.get(x)
        if x not in records:
            continue
        if x in t.asked and x not in t.intents:
            what: str = INTENT_REPLY
        elif rel is None and x in t.intents and x not in t.asked:
            what = ROW_ASSIGN
        elif rel is not None and rel.pending:
            what = ROW_REPLY
        elif rel is not None and rel.binds and rel.first == x and _left_zone(t, x):
            what = RELEASE
        elif rel is None and x not in t.intents and x not in t.asked:
            what = PLATOON_CHECK  # a partner of a lowerid that has not asked (below)
        else:
            continue
        was = before.get(x)
        same = was is not None and was[0] == what  # the same wait as last tick, since then
        since = was[1] if was is not None and same else tick
        if tick - since >= (t.k.release_ticks if what == RELEASE else t.k.reply_ticks):
            since = tick
            same = False
            if rel is not None and what == RELEASE:
                t.relations[x] = replace(rel, cleared=True)
                continue
            body: Body = {
                INTENT_REPLY: _intent_query(t),
                ROW_ASSIGN: _intent_reply(t),
                ROW_REPLY: RowRequest(),
                PLATOON_CHECK: PlatoonCheck(),
            }[what]
            t.send(x, body, retransmission=True)
        # an unchanged wait keeps last tick's tuple: equal, and found so by identity when the
        # memory is compared with last tick's (_memory_out)
        waits[x] = was if same and was is not None else (what, since)
    return waits


def _overdue(t: _Work, waits: dict[int, tuple[str, int]], before: frozenset[int]) -> frozenset[int]:
    """The partners whose assignment this vehicle still waits for a round trip or more after
    it answered their query (``before``: so it was last tick; a retransmission of the reply
    restarts the wait's clock, not this)."""
    if not waits:  # most vehicles, most ticks
        return _NONE
    tick = t.ego.tick
    return frozenset(
        x
        for x, (what, since) in waits.items()
        if what == ROW_ASSIGN and (x in before or tick - since >= t.k.round_trip_ticks)
    )


def _overdue_accel(t: _Work, x: int) -> float:
    """Largest acceleration keeping this vehicle able to stop before its zone with ``x``,
    whose assignment is overdue (lost or late: it was due a round trip after this vehicle
    answered the query). The decider judged this vehicle as it would be when the assignment
    came (:meth:`committed_when_told`); from then on this keeps it so, however late the
    assignment or its retransmission comes, so the verdict still holds when it does. Over
    an ideal channel no assignment is ever overdue. Past its stop line, or once it cannot stop
    before the zone (then it was judged committed, and goes first), this binds nothing."""
    k, ego, r = t.k, t.ego, t.view.records.get(x)
    c = None if r is None else _conflict(k, ego.path.lane_in, ego.path.movement, r.lane_in, t.intents[x])
    if c is None or not before_line(ego) or cannot_stop_before(ego.s_m, ego.speed_mps, c.a_interval[0], k.model):
        return k.accel_max
    return kin.accel_to_stop_comfortably(ego.s_m, ego.speed_mps, c.a_interval[0], 0.0, k.model)


def _left_zone(t: _Work, x: int) -> bool:
    """The sensors show ``x``'s front past its conflict zone with this vehicle."""
    r = t.view.records[x]
    c = _conflict(t.k, t.ego.path.lane_in, t.ego.path.movement, r.lane_in, t.intents.get(x, ""))
    return c is None or r.s_m >= c.b_interval[1]


def _accel(t: _Work, is_head: bool, resolved: bool, overdue: frozenset[int]) -> float:
    """Car following, behind the first of every pair it is second of, and at the stop line
    while it must still let someone go first or too many streams are in the junction; able
    to stop before the zone of a pair whose assignment is overdue (:func:`_overdue_accel`)."""
    k, ego, view, me = t.k, t.ego, t.view, t.ego.vehicle_id
    accel = follow_accel(ego, view, k.model)
    for x, rel in t.relations.items():
        if rel.binds and rel.first != me:
            a = _yield_accel(t, x, t.intents.get(x, ""))
            if a is not None:
                accel = min(accel, a)
    if overdue:  # (iterating a frozenset builds an iterator: most vehicles have nothing overdue)
        for x in overdue:
            accel = min(accel, _overdue_accel(t, x))
    if before_line(ego) and not cannot_stop_before(ego.s_m, ego.speed_mps, ego.path.s_entry, k.model):
        # a vehicle that still has to let someone go first waits at its line — it may follow
        # into the junction only vehicles already in it and moving. Vehicles in the junction
        # then only wait for ones that entered before them: no cycle can form inside it.
        yields = bool(t.relations) and any(
            rel.binds and rel.first != me and not _moving_inside(t, rel.first) for rel in t.relations.values()
        )
        hold = not (is_head and resolved) or yields
        if not hold:  # at most rwa_max_streams streams in the junction
            streams = {view.records[v].lane_in for v in view.junction_occupants} - {ego.path.lane_in}
            hold = len(streams) >= k.max_streams
        if hold:
            accel = min(accel, stop_line_accel(ego, k.world))
    return accel


def _quiet_accel(k: _Figures, ego: Ego, view: Perception) -> float:
    """:func:`_accel` of a vehicle that holds no pair, has nothing overdue and is not settled
    (``resolved`` False), by the same operations in the same order, without a :class:`_Work`
    (most vehicles, most ticks: the queues). Not settled, a vehicle able to stop before its line
    holds there; ``test_rwa.py`` checks it against ``_accel``."""
    accel = follow_accel(ego, view, k.model)
    if before_line(ego) and not cannot_stop_before(ego.s_m, ego.speed_mps, ego.path.s_entry, k.model):
        accel = min(accel, stop_line_accel(ego, k.world))
    return accel


def _yield_accel(t: _Work, first: int, movement: str) -> float | None:
    """Largest acceleration keeping this vehicle's image behind ``first``'s (zone) rear."""
    ego, r = t.ego, t.view.records.get(first)
    if r is None:
        return None
    c = _conflict(t.k, ego.path.lane_in, ego.path.movement, r.lane_in, movement)
    if c is None:
        return None
    return keep_behind(ego, r, c, movement == ego.path.movement, t.k.zone_margin_m, t.k.model)


def _moving_inside(t: _Work, vid: int) -> bool:
    r = t.view.records.get(vid)
    if r is None:
        return True  # gone: nothing to wait for
    return r.past_line and r.speed_mps > t.k.stopped_speed_mps


def _conflict(k: _Figures, lane_a: int, mv_a: str, lane_b: int, mv_b: str) -> Conflict | None:
    """The conflict of path (``lane_a``, ``mv_a``) with (``lane_b``, ``mv_b``), None if they do not."""
    return k.conflicts.get((lane_a, mv_a, lane_b, mv_b))


def _holds_nothing(mem: RwaMemory) -> bool:
    """Whether a vehicle's memory is empty: no intention, order, wait, platoon or deadlock held."""
    return not (
        mem.intents
        or mem.asked
        or mem.relations
        or mem.waits
        or mem.overrides
        or mem.expected
        or mem.platoons
        or mem.own is not None
        or mem.overdue
    )


def _memory_out(mem: RwaMemory, t: _Work, waits: dict[int, tuple[str, int]], overdue: frozenset[int]) -> RwaMemory:
    """The memory to keep: ``mem`` itself when every field holds what it held, dictionaries in the
    same order (most ticks of a vehicle that holds pairs), else a new one. Kept, it is neither built
    again (a dataclass's generated ``__init__``, interpreted even compiled: ~13 k instructions)
    nor packed again for the agent's checkpoint (``VehicleAgent.packed_state``)."""
    if (
        t.own is mem.own
        and t.asked == mem.asked
        and (overdue is mem.overdue or overdue == mem.overdue)
        and _same(t.intents, mem.intents)
        and _same(t.relations, mem.relations)
        and _same(waits, mem.waits)
        and _same(t.overrides, mem.overrides)
        and _same(t.expected, mem.expected)
        and _same(t.platoons, mem.platoons)
    ):
        return mem
    return RwaMemory(
        t.intents, frozenset(t.asked), t.relations, waits, t.overrides, t.expected, t.platoons, t.own, overdue
    )


def _same(new: dict[int, Any], old: dict[int, Any]) -> bool:
    """Whether two dictionaries hold equal items in the same order (the order is what a later tick
    iterates in, and what a checkpoint packs)."""
    if len(new) != len(old):
        return False
    if not new:  # both empty (most, most ticks): nothing to compare
        return True
    if new != old:
        return False
    for a, b in zip(new, old):  # (compiled, a loop over both: no lists built)
        if a != b:
            return False
    return True


class _Figures:
    """What RWA's rules read for every vehicle every tick, set once per strategy: the fields of a
    native object (compiled, a read costs a few instructions, where one of a Python object's
    attribute — RwaStrategy stays one — or of an RwaParams field is a lookup by name; ModelParams
    is compiled too, a native class, and its fields are read from ``model`` directly).
    """

    def __init__(self, world: World, params: RwaParams, table: ConflictTable) -> None:
        p = world.params
        self.world = world
        self.model = p
        #: the conflict table by flat keys (lane_a, movement_a, lane_b, movement_b): one small tuple
        #: to build and hash per lookup, not three
        self.conflicts: dict[tuple[int, str, int, str], Conflict] = {
            (a[0], a[1], b[0], b[1]): c for (a, b), c in table.items()
        }
        self.accel_max = p.accel_max_mps2
        self.stopped_speed_mps = p.stopped_speed_mps
        self.zone_margin_m = params.zone_margin_m
        self.deadlock_wait_s = params.deadlock_wait_s  # s
        self.max_streams = params.max_streams
        self.platoons_on = params.platoon_max >= 2
        # the time-outs in ticks; a reply's round trip takes 2 × the channel's delay longer
        self.reply_ticks = round(params.reply_timeout_s / p.dt_s) + 2 * max(params.channel_delay_ticks, 0)
        self.release_ticks = round(params.release_timeout_s / p.dt_s)
        self.round_trip_ticks = 2 + 2 * max(params.channel_delay_ticks, 0)  # an answer is in after this


class _Work:
    """One decision's working state: copies of the memory it updates, and what it sends.

    A plain class, not a dataclass: compiled, its ``__init__`` is native (a dataclass's generated
    one stays interpreted), and every vehicle builds one every tick.
    """

    def __init__(
        self,
        k: _Figures,
        ego: Ego,
        view: Perception,
        intents: dict[int, str],
        relations: dict[int, Relation],
        asked: set[int],
    ) -> None:
        self.k = k
        self.ego = ego
        self.view = view
        self.intents = intents
        self.relations = relations
        self.asked = asked
        self.out: list[Outgoing] = []
        self.to_decide: list[int] = []  # vehicles whose intention came in reply
        self.overrides: dict[int, tuple[int, bool]] = {}
        self.expected: dict[int, int] = {}
        self.platoons: dict[int, tuple[int, ...]] = {}
        self.own: OwnPlatoon | None = None

    def send(self, to: int, body: Body, retransmission: bool = False) -> None:
        self.out.append(_new_tuple(Outgoing, ((to,), body, retransmission)))  # Outgoing(...), cheaper

    def set(self, x: int, rel: Relation) -> None:
        """This vehicle's order with ``x`` is now ``rel``, as of this tick."""
        self.relations[x] = replace(rel, since=self.ego.tick)
