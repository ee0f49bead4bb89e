"""Cooperative driving by Monte Carlo tree search (SPEC §6.3; paper II.B.3, its ref. [12]).

Who plans. No roadside unit: a vehicle elected by a rule every vehicle applies to the same
sensing frame — the lowest vehicle id among those not about to leave the model — plans for all
(V2X range, 300 m, covers the whole model).

A planning round, every ``mcts_replan_period_s`` (tick k with k a multiple of the period):

1. tick k — every vehicle that has not yet cleared the junction sends its state and intention
   (``state_share``: round, lane, movement, s, v) to the planner; the planner keeps its own;
2. tick k+1 — the planner builds the scheduling problem (:mod:`shared.strategies.mcts.schedule`): vehicles that
   can no longer stop before the junction once the plan arrives (two ticks later) keep their
   place, in the previous plan's order; the others, up to ``mcts_max_per_lane`` per lane, are
   ordered by the tree search (:mod:`shared.strategies.mcts.search`, budget ``mcts_iterations``, the planner's own
   seeded stream; or with ``mcts_planner = "beam"`` the beam search of :mod:`shared.strategies.mcts.beam`,
   budget ``mcts_beam_width``) or exactly (:func:`shared.strategies.mcts.schedule.exact_order`) when there are at most
   ``mcts_exact_up_to`` of them. It broadcasts the ``plan`` — the whole order with entry times —
   in one message to every vehicle in range (the next planner must know it);
3. tick k+2 — every vehicle drives by the newest plan it holds.

A vehicle enters the model between rounds and joins the next one; until it has a slot it keeps
able to stop at its stop line.

How a vehicle drives by the plan. Car following as always; behind every vehicle earlier in the
plan whose path conflicts with its own it keeps the first's image, mapped through their conflict
zone, ahead (:func:`shared.strategies.driving.keep_behind`), so the order is kept by the
footprint-derived conflict zones whatever the timing; and it slows so as not to reach its stop
line before its planned entry time (``mcts_track_entry_times``). The plan is a total order, so no
one ever waits for someone behind it: no deadlock. Subzones and Δ only shape the planned times.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from shared.model import kinematics as kin
from shared.model.conflicts import Conflict, conflict_table
from shared.model.geometry import INBOUND_LANES, MOVEMENTS, World
from shared.model.perception import Perception
from shared.protocol.statecodec import register
from shared.strategies.base import Message, Outgoing
from shared.strategies.driving import (
    before_line,
    cannot_stop_before,
    follow_accel,
    image_accel_in,
    stop_line_accel,
    zone_wait_accel,
)
from shared.strategies.mcts.beam import beam_order
from shared.strategies.mcts.bodies import PlanBody, Slot, StateShare
from shared.strategies.mcts.params import MctsParams
from shared.strategies.mcts.schedule import Problem, Vehicle, exact_order, follow_order
from shared.strategies.mcts.search import search
from shared.strategies.mcts.subzones import Crossing
from shared.strategies.step import Decision, Ego

# message kinds, as counted (the bodies are in .bodies)
STATE_SHARE = StateShare.kind
PLAN = PlanBody.kind

#: A round's states reach the planner one tick later and its plan the vehicles one more: the plan
#: is first driven by two ticks after the states it was made from.
PLAN_LATENCY_TICKS = 2
#: The planner is never a vehicle this close to its exit point (m): it must outlive the round.
PLANNER_EXIT_GUARD_M = 5.0
#: The exact solver gives up (and the tree search plans) beyond this many partial orders.
EXACT_MAX_LABELS = 20_000


class Plan(NamedTuple):
    round_tick: int
    slots: tuple[Slot, ...]  # the passing order


class Share(NamedTuple):
    vehicle_id: int
    lane_in: int
    movement: str
    s_m: float
    speed_mps: float


class MyPart(NamedTuple):
    """What a plan asks of one vehicle."""

    entry_s: float  # planned junction entry (s)
    ahead: tuple[tuple[int, int, str], ...]  # (id, lane, movement) of earlier conflicting vehicles


class MctsMemory(NamedTuple):
    plan: Plan | None = None
    #: (round, own state or None): the round this vehicle was elected to plan, -1 if none
    pending: tuple[int, Share | None] = (-1, None)
    part: MyPart | None = None  # this vehicle's part of ``plan``, kept up to date
    joined: int = -1  # the first round this vehicle took part in (it takes part in every one until it clears)
    shares: tuple[Share, ...] = ()  # the planner: states of its round come so far (late ones wait)
    #: ``plan`` has no slot for this vehicle (it was looked for: not again until a new plan)
    absent: bool = False


# what a checkpoint may carry of this strategy's memory (agent takeover, shared.protocol.statecodec)
register(Slot, "mcts.slot", version=1)
register(Plan, "mcts.plan", version=1)
register(Share, "mcts.share", version=1)
register(MyPart, "mcts.mypart", version=1)
# 3: ``joined``, ``shares`` (a lossy, late channel); 4: ``absent`` (issue 16, speed)
register(MctsMemory, "mcts.memory", version=4)


class MctsStrategy:
    name = "mcts"

    def __init__(self, world: World, params: MctsParams):
        self.world = world
        self.model = world.params
        self.params = params
        self.table = conflict_table(world.params)
        self.crossing = Crossing(world.params, params.subzone_grid)
        self.period_ticks = int(round(params.replan_period_s / world.params.dt_s))
        delay = max(params.channel_delay_ticks, 0)  # -1 (follow the channel) unresolved: the ideal one
        self.plan_tick = 1 + delay  # a round's planner plans this many ticks after the round
        self.due_ticks = PLAN_LATENCY_TICKS + 2 * delay  # a round's plan is due this many ticks after it
        self._elected: tuple[Perception, int | None] | None = None  # planner()'s last view and answer
        # per movement, per other inbound lane, per movement from there whose path conflicts with
        # it: their conflict (the conflict table's pairs, vehicles of its own lane left to car
        # following; dictionaries of plain keys, looked up every tick for every vehicle ahead)
        self.conflicting: dict[tuple[int, str], dict[int, dict[str, Conflict]]] = {}
        for (a, (lane, mv)), c in self.table.items():
            if lane != a[0]:
                self.conflicting.setdefault(a, {}).setdefault(lane, {})[mv] = c
        #: the same conflicts by the two ends plan_accel reads, as floats: where the zone starts on
        #: the movement's path and where it ends on the other's (m)
        self.zone_ends: dict[tuple[int, str], dict[int, dict[str, tuple[float, float]]]] = {
            a: {lane: {mv: (c.a_interval[0], c.b_interval[1]) for mv, c in by_mv.items()} for lane, by_mv in by.items()}
            for a, by in self.conflicting.items()
        }
        # past this front position a movement's body can no longer touch anyone's conflict zone
        self.clear_s = {
            key: max(
                [world.junction_occupancy(*key)[1]] + [c.a_interval[1] for (a, _), c in self.table.items() if a == key]
            )
            for key in ((lane, mv) for lane in INBOUND_LANES for mv in MOVEMENTS)
        }

    # --- who plans ---------------------------------------------------------------------------
    def planner(self, view: Perception) -> int | None:
        """The elected planner: lowest id among the vehicles not about to leave the model.

        A pure function of ``view``: the answer for the last view asked about is kept (every
        vehicle a host steps in a tick asks about the same one), with the view itself so that
        it is never mistaken for another."""
        held = self._elected
        if held is not None and held[0] is view:
            return held[1]
        elected = None
        for vid in sorted(view.records):  # the lowest first: the others need not be asked
            if not view.leaving(vid, PLANNER_EXIT_GUARD_M):
                elected = vid
                break
        self._elected = (view, elected)
        return elected

    def cleared(self, lane_in: int, movement: str, s_m: float) -> bool:
        return s_m >= self.clear_s[(lane_in, movement)]

    # --- planning ----------------------------------------------------------------------------
    def problem(self, shares: Sequence[Share], t_s: float, previous: Plan | None) -> Problem:
        """The scheduling problem of one round, from states taken at ``t_s``."""
        p = self.model
        lookahead = self.due_ticks * p.dt_s
        by_lane: dict[int, list[tuple[Share, Vehicle, bool]]] = {lane: [] for lane in INBOUND_LANES}
        for sh in shares:
            path = self.world.path(sh.lane_in, sh.movement)
            v_lim = path.speed_limit_mps
            d = path.s_entry - sh.s_m
            if d > 0:
                release = t_s + kin.earliest_arrival_s(d, sh.speed_mps, v_lim, p.accel_max_mps2)
                v_free = min(v_lim, math.sqrt(sh.speed_mps**2 + 2 * p.accel_max_mps2 * d))
            elif sh.speed_mps >= 1.0:  # already in and moving: as if it had crossed at its speed now
                v_free = sh.speed_mps
                release = t_s + d / v_free
            else:  # standing inside: as if it started from its line now (its cells stay taken longer)
                v_free, release = 0.0, t_s
            # where it may be when the plan reaches it, at worst; committed if it cannot stop there
            v_la = min(v_lim, sh.speed_mps + p.accel_max_mps2 * lookahead)
            s_la = sh.s_m + 0.5 * (sh.speed_mps + v_la) * lookahead
            committed = cannot_stop_before(s_la, v_la, path.s_entry, p)
            vehicle = self.crossing.vehicle(sh.vehicle_id, sh.lane_in, sh.movement, release, v_free)
            by_lane[sh.lane_in].append((sh, vehicle, committed))
        rank = {slot.vehicle_id: i for i, slot in enumerate(previous.slots)} if previous else {}
        prefix, queues = [], []
        for lane in INBOUND_LANES:
            lst = sorted(by_lane[lane], key=lambda x: (-x[0].s_m, x[0].vehicle_id))  # nearest the line first
            last_committed = max((i for i, x in enumerate(lst) if x[2]), default=-1)
            prefix.extend(lst[: last_committed + 1])
            queues.append([v for _, v, _ in lst[last_committed + 1 :][: self.params.max_per_lane]])
        prefix.sort(key=lambda x: (rank.get(x[0].vehicle_id, math.inf), x[1].release_s, x[0].vehicle_id))
        return Problem(
            queues,
            self.params.subzone_grid**2,
            self.params.subzone_interval_s,
            self.params.wait_tolerance_s,
            prefix=[v for _, v, _ in prefix],
        )

    def plan(
        self, round_tick: int, shares: Sequence[Share], t_s: float, previous: Plan | None, rng: np.random.Generator
    ) -> Plan:
        """Order and time every vehicle of a round."""
        p = self.params
        problem = self.problem(shares, t_s, previous)
        n_free = problem.n_vehicles
        order = None
        if n_free <= p.exact_up_to:
            try:
                order, _ = exact_order(problem, max_labels=EXACT_MAX_LABELS)
            except RuntimeError:  # too many undominated partial orders: search instead
                order = None
        if order is None:
            carried = follow_order(problem, [s.vehicle_id for s in previous.slots])[0] if previous else None
            if p.planner == "beam":  # deterministic: the random stream is left alone
                order = beam_order(problem, p.beam_width, carried).order
            else:
                order = search(problem, p.iterations, rng, p.uct_c, p.rollout_greedy_prob, carried).order
        times, _ = problem.times(order)
        times.update(problem.prefix_times)
        slots = [
            Slot(v.vehicle_id, v.lane_in, v.movement, round(times[v.vehicle_id], 6))
            for v in (*problem.prefix, *problem.vehicles(order))
        ]
        return Plan(round_tick, tuple(slots))

    # --- the decision ------------------------------------------------------------------------
    def decide(
        self, ego: Ego, view: Perception, inbox: Sequence[Message], memory: Any, rng: np.random.Generator
    ) -> Decision:
        path = ego.path
        mem: MctsMemory = memory or MctsMemory()
        out: list[Outgoing] = []
        # 1. what arrived: the newest plan, and the states of the round this vehicle plans
        pending, own = mem.pending
        plan, shares = self._hear(ego, inbox, mem.plan, pending)
        collected = (*mem.shares, *shares) if shares else mem.shares
        # 2. plan the round this vehicle was elected for (once its late states had their time)
        if pending >= 0 and ego.tick >= pending + self.plan_tick:
            everyone = self._carried([*collected, *(() if own is None else (own,))], view, plan)
            plan = self._plan_round(ego, view, pending, everyone, plan, rng, out)
            pending, own, collected = -1, None, ()
        joined = mem.joined
        # 3. a round starts: share state and intention with the planner (elected from the frame)
        if ego.tick % self.period_ticks == 0:
            sent = len(out)
            pending, own = self._join_round(ego, view, out)
            collected = ()
            if (len(out) > sent or own is not None) and joined < 0:  # it takes part from now on
                joined = ego.tick
        # 4. drive
        accel = follow_accel(ego, view, self.model)
        part, absent = (mem.part, mem.absent) if plan is mem.plan else (None, False)
        if not self.cleared(path.lane_in, path.movement, ego.s_m):  # (once cleared, the plan binds no more)
            if part is None and not absent:
                part = self.my_part(ego, plan)
                absent = part is None
            a, part = self.plan_accel(ego, view, part)
            accel = min(accel, a)
            if self._plan_missing(ego, plan, joined) and before_line(ego):  # no current plan: wait at the line
                accel = min(accel, stop_line_accel(ego, self.world))
        memory = self._memory(mem, plan, pending, own, part, joined, collected, absent)
        return Decision(accel, tuple(out), memory)

    @staticmethod
    def _memory(
        mem: MctsMemory,
        plan: Plan | None,
        pending: int,
        own: Share | None,
        part: MyPart | None,
        joined: int,
        shares: tuple[Share, ...],
        absent: bool,
    ) -> MctsMemory:
        """The memory to keep: ``mem`` itself when every field is the one it holds (most ticks)."""
        if (
            plan is mem.plan
            and pending == mem.pending[0]
            and own is mem.pending[1]
            and part is mem.part
            and joined == mem.joined
            and shares is mem.shares
            and absent == mem.absent
        ):
            return mem
        return MctsMemory(plan, (pending, own), part, joined, shares, absent)

    def _plan_missing(self, ego: Ego, plan: Plan | None, joined: int) -> bool:
        """The plan of the newest round that is due (this vehicle takes part in every round from
        ``joined`` until it clears) is not here — lost, or late: the order it holds may no longer
        be everyone's, so it covers nothing any more."""
        due = (ego.tick - self.due_ticks) // self.period_ticks * self.period_ticks  # newest round due
        return 0 <= joined <= due and (plan is None or plan.round_tick < due)

    def _carried(self, shares: list[Share], view: Perception, previous: Plan | None) -> list[Share]:
        """A round's states, and for every vehicle of the previous plan whose state did not come
        (lost) but the sensors still see short of clearing its zones, its state as sensed with the
        intention of its slot: a committed vehicle must keep its place whatever the channel did.
        Over an ideal channel every such vehicle's state comes, and this adds nothing."""
        if previous is None:
            return shares
        have = {sh.vehicle_id for sh in shares}
        for slot in previous.slots:
            r = view.records.get(slot.vehicle_id)
            if slot.vehicle_id in have or r is None or self.cleared(slot.lane_in, slot.movement, r.s_m):
                continue
            shares.append(Share(slot.vehicle_id, slot.lane_in, slot.movement, r.s_m, r.speed_mps))
        return shares

    def _hear(
        self, ego: Ego, inbox: Sequence[Message], plan: Plan | None, pending: int
    ) -> tuple[Plan | None, list[Share]]:
        """The newest plan of a past round, and the states shared for the round this vehicle
        plans (``pending``; -1 none) — a late plan of an older round than the one held, or a state
        of another round, is old news."""
        shares: list[Share] = []
        for m in inbox:
            body = m.body
            if isinstance(body, PlanBody):
                if body.round_tick < ego.tick and (plan is None or body.round_tick > plan.round_tick):
                    plan = Plan(body.round_tick, body.slots)
            elif isinstance(body, StateShare):
                if body.round_tick == pending and ego.tick - 1 >= pending:
                    shares.append(Share(m.sender, body.lane_in, body.movement, body.s_m, body.speed_mps))
        return plan, shares

    def _plan_round(
        self,
        ego: Ego,
        view: Perception,
        round_tick: int,
        shares: list[Share],
        previous: Plan | None,
        rng: np.random.Generator,
        out: list[Outgoing],
    ) -> Plan:
        """Plan the round this vehicle was elected for and tell every vehicle in range."""
        me = ego.vehicle_id
        shares.sort(key=lambda sh: sh.vehicle_id)
        plan = self.plan(round_tick, shares, (round_tick - 1) * self.model.dt_s, previous, rng)
        # to every vehicle in range, whether it takes part or not: whoever plans next round
        # must hold this order
        receivers = tuple(vid for vid in view.records if vid != me)
        if receivers and any(sh.vehicle_id != me for sh in shares):  # alone: nothing to tell
            out.append(Outgoing(receivers, PlanBody(plan.round_tick, plan.slots)))
        return plan

    def _join_round(self, ego: Ego, view: Perception, out: list[Outgoing]) -> tuple[int, Share | None]:
        """At a round's tick: send this vehicle's state to the planner, or keep it if it plans
        itself; returns what to remember — (the round it plans, its own state), or (-1, None)."""
        path, me = ego.path, ego.vehicle_id
        planner = self.planner(view)
        share = None
        if not self.cleared(path.lane_in, path.movement, ego.s_m):
            share = Share(me, path.lane_in, path.movement, ego.s_m, ego.speed_mps)
        if planner is None or planner == me:
            return ego.tick, share
        if share is not None:
            out.append(Outgoing((planner,), StateShare(ego.tick, path.lane_in, path.movement, ego.s_m, ego.speed_mps)))
        return -1, None

    def my_part(self, ego: Ego, plan: Plan | None) -> MyPart | None:
        """This vehicle's slot in a plan: its entry time and the earlier vehicles whose paths
        conflict with its own (vehicles of its own lane are left to car following)."""
        if plan is None:
            return None
        me, path = ego.vehicle_id, ego.path
        conflicting = self.conflicting.get((path.lane_in, path.movement), {})
        nothing: dict[str, Conflict] = {}
        ahead: list[tuple[int, int, str]] = []
        for vid, lane, mv, entry_s in plan.slots:
            if vid == me:
                return MyPart(entry_s, tuple(ahead))
            if mv in conflicting.get(lane, nothing):
                ahead.append((vid, lane, mv))
        return None

    def plan_accel(self, ego: Ego, view: Perception, part: MyPart | None) -> tuple[float, MyPart | None]:
        """Largest acceleration that keeps the plan — behind every earlier conflicting vehicle,
        not at the line before the planned entry time, at the line without a slot — and the part
        still binding (vehicles that have left their conflict zone are dropped for good)."""
        p = self.model
        path = ego.path
        waiting = before_line(ego)
        if part is None:
            # no slot yet (or any more): wait at the line; a vehicle in the junction has one
            return (stop_line_accel(ego, self.world) if waiting else math.inf), None
        accel = math.inf
        zone_ends = self.zone_ends.get((path.lane_in, path.movement), {})
        margin = self.params.zone_margin_m
        records = view.records  # read once: a property
        still = []
        # keep_behind vehicle by vehicle, the wait short of a zone computed once per zone (it
        # depends on the zone's start only, and earlier vehicles of a lane share their zone)
        waits: dict[float, float] = {}
        for entry in part.ahead:
            vid, lane, mv = entry
            r = records.get(vid)
            if r is None:
                continue  # gone
            zone_start, its_end = zone_ends[lane][mv]  # of self.table[((path.lane_in, path.movement), (lane, mv))]
            follow = image_accel_in(ego, r, zone_start, its_end, mv == path.movement, p)
            if follow is None:
                continue  # it has left its zone
            wait = waits.get(zone_start)
            if wait is None:
                wait = waits[zone_start] = zone_wait_accel(ego, zone_start, margin, p)
            accel = min(accel, max(follow, wait))
            still.append(entry)
        if self.params.track_entry_times and waiting:
            accel = min(
                accel,
                kin.accel_to_arrive_not_before(
                    ego.s_m, ego.speed_mps, path.s_entry, ego.t_s, part.entry_s, path.speed_limit_mps, p
                ),
            )
        if len(still) == len(part.ahead):  # none dropped: the part as it was
            return accel, part
        return accel, MyPart(part.entry_s, tuple(still))
