"""AIM's vehicle side: ask the intersection manager for a reservation, drive it, release it.

A vehicle goes through four phases (its memory, :class:`AimMemory`):

* **idle** — no reservation. It keeps car following and stays able to stop at its stop line
  (``driving.stop_line_accel``): it never crosses the line in this phase. When it is its lane's
  first vehicle before the line, within ``request_horizon_m`` of it, car following does not bind
  it, and its retry time has come, it sends ``aim_request`` and becomes *pending*.
* **pending** — the request of tick j reaches the manager with the V2X messages of tick j, which
  serves it at tick j + 1; the answer is in the vehicle's inbox at tick j + 2. Meanwhile it drives
  as when idle. The proposal is what it will really do: its state at tick j + 2 is predicted
  with the model's own tick update (``kinematics.tick_update``) — this tick's acceleration, then
  the stop-line acceleration of the predicted state — and the arrival (T, v) is that of driving
  freely from there (a_max up to its speed limit, ``kinematics.earliest_arrival_s``). At tick
  j + 2: a confirmation of that very (T, v), with the state as predicted (car following did not
  bind meanwhile), makes it *reserved*; a confirmation with another state is cancelled
  (``aim_done`` ``cancel``); a rejection, or no answer at all (lost: it counts as rejected, and a
  ``cancel`` frees whatever the lost answer may have booked), makes it idle again, to ask no
  sooner than ``retry_interval_s`` after the request (the manager's own rule) — after n answers
  lost in a row, 2^min(n, 4) times that: a lost confirmation holds its tiles until the cancel
  arrives, and a vehicle that keeps losing them must not keep the others out by it.
* **reserved** — it drives the reserved profile: a_max up to the limit from tick j + 2, which
  crosses the line at T with speed v (the ticks are exact; once the limit is reached inside a
  tick the tick update lags the exact profile by at most a_max·Δt²/8 = 2.5 mm). Before it is
  committed (it can still stop before the line braking at b_max), if car following binds it
  (its leader leaves it less than that), it cannot keep the profile: it cancels and holds at the
  line as an idle vehicle. Once committed, and inside the junction, it drives the profile; car
  following (paper eq. 1) is replaced by a collision guard that keeps it able to stop g0 behind
  wherever its leader could stop braking at b_max (eq. 1 without the reaction-time term). The
  manager's same-lane and merge rules check g0 at the hand-over only, not the guard's measure
  along both profiles, so the rules alone do not keep the guard free (ZSR found this and checks
  the guard itself, ``zsr/guard.py``); AIM's time buffers hide it in practice (0–1 ticks off
  profile per 20-minute run at λ = 700–800) and the checker judges every tick (docs/model.md,
  "AIM"). The guard binds too when a vehicle ahead has left its own profile. When its rear
  has left the junction it sends ``aim_done`` ``exit`` and is *done*.
* **done** — car following only, to its exit.

Every decision is a function of the state, the perception and the inbox; no random draw.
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
from shared.protocol.bodies import Body
from shared.protocol.fields import MessageError
from shared.protocol.statecodec import register
from shared.strategies.aim.bodies import DONE_CANCEL, DONE_EXIT, AimConfirm, AimDone, AimReject, AimRequest
from shared.strategies.aim.params import AimParams
from shared.strategies.base import MANAGER_ID, Decision, Ego, Message, Outgoing
from shared.strategies.driving import before_line, cannot_stop_before, follow_accel, stop_line_accel

IDLE, PENDING, RESERVED, DONE = "idle", "pending", "reserved", "done"
ANSWER_TICKS = 2  # a request of tick j is answered in the inbox of tick j + 2
_TOL = 1e-9  # acceleration tolerance of "car following binds" (m/s²)
#: after n answers lost in a row a vehicle waits retry_interval_s · 2^min(n, MAX_BACKOFF) to ask again
MAX_BACKOFF = 4


@dataclass(frozen=True)
class AimMemory:
    phase: str = IDLE
    sent_tick: int = -1  # the tick of the last request
    next_request_tick: int = 0  # no request before this tick (the retry interval)
    arrival_s: float = 0.0  # pending: proposed; reserved: booked — front at the line (s) ...
    arrival_speed_mps: float = 0.0  # ... at this speed (m/s)
    expect_s_m: float = 0.0  # pending: the state predicted for the tick the answer is read (m) ...
    expect_speed_mps: float = 0.0  # ... (m/s)
    losses: int = 0  # answers lost in a row (each doubles the wait before the next request)
    #: pending: the answer come before the tick it is due ("confirm", "reject"; "" none yet)
    early: str = ""


register(AimMemory, "aim.memory", version=2)


class AimStrategy:
    name = "aim"

    def __init__(self, world: World, params: AimParams):
        self.world = world
        self.model = world.params
        self.params = params.validate(world.params)
        self.retry_ticks = math.ceil(params.retry_interval_s / self.model.dt_s - 1e-9)
        #: a request of tick j is settled in tick j + this (its answer may come any time from j + 2)
        self.delay_ticks = max(params.channel_delay_ticks, 0)  # -1 (follow the channel) unresolved: ideal
        self.answer_ticks = ANSWER_TICKS + 2 * self.delay_ticks

    def decide(
        self, ego: Ego, view: Perception, inbox: Sequence[Message], memory: Any, rng: np.random.Generator
    ) -> Decision:
        mem = memory if isinstance(memory, AimMemory) else AimMemory()
        answer = self._answer(ego, mem, inbox)
        follow = follow_accel(ego, view, self.model)
        out: list[Body] = []
        if mem.phase == PENDING and ego.tick >= mem.sent_tick + self.answer_ticks:
            if answer is None and mem.early:  # it came early (the channel was quicker than allowed for)
                answer = AimConfirm(mem.arrival_s, mem.arrival_speed_mps) if mem.early == "confirm" else AimReject("")
            mem = self._settle(ego, mem, answer, out)
        elif answer is not None:
            mem = replace(mem, early="confirm" if isinstance(answer, AimConfirm) else "reject")
        if mem.phase == RESERVED:
            accel, mem = self._reserved(ego, view, mem, follow, out)
            if mem.phase == RESERVED or mem.phase == DONE:
                return self._decision(accel, out, mem)
        if out:  # a cancel: the next request must not reach the manager before it (a late channel)
            mem = replace(mem, next_request_tick=max(mem.next_request_tick, ego.tick + 1 + self.delay_ticks))
        if mem.phase == DONE or not before_line(ego):
            return self._decision(follow, out, mem)
        accel = min(follow, stop_line_accel(ego, self.world))
        if mem.phase == IDLE and not out and self._may_request(ego, view, mem, follow):
            mem = self._request(ego, mem, accel, out)
        return self._decision(accel, out, mem)

    @staticmethod
    def _decision(accel: float, out: list[Body], mem: AimMemory) -> Decision:
        return Decision(accel, tuple(Outgoing((MANAGER_ID,), b) for b in out), mem)

    def _answer(self, ego: Ego, mem: AimMemory, inbox: Sequence[Message]) -> AimConfirm | AimReject | None:
        """The manager's answer to the pending request; :class:`MessageError` on any other message."""
        answer = None
        for m in inbox:
            if m.sender != MANAGER_ID or not isinstance(m.body, AimConfirm | AimReject):
                raise MessageError(f"a vehicle takes only the manager's answers, got a {m.kind} from {m.sender}")
            due = mem.sent_tick + ANSWER_TICKS <= ego.tick <= mem.sent_tick + self.answer_ticks
            waiting = mem.phase == PENDING and due
            if not waiting or answer is not None or mem.early:
                raise MessageError(f"vehicle {ego.vehicle_id} has no request waiting for this {m.kind}")
            if isinstance(m.body, AimConfirm) and (m.body.arrival_s, m.body.arrival_speed_mps) != (
                mem.arrival_s,
                mem.arrival_speed_mps,
            ):
                raise MessageError(f"vehicle {ego.vehicle_id} asked for another arrival than this confirmation's")
            answer = m.body
        return answer

    def _settle(self, ego: Ego, mem: AimMemory, answer: AimConfirm | AimReject | None, out: list[Body]) -> AimMemory:
        """The pending request's outcome, at the tick its answer is due."""
        if answer is None:  # lost (either way): counts as rejected; free what a lost answer may have booked
            out.append(AimDone(DONE_CANCEL))
            wait = self.retry_ticks << min(mem.losses, MAX_BACKOFF)
            return replace(mem, phase=IDLE, next_request_tick=mem.sent_tick + wait, losses=mem.losses + 1, early="")
        retry = replace(mem, phase=IDLE, next_request_tick=mem.sent_tick + self.retry_ticks, losses=0, early="")
        if isinstance(answer, AimConfirm):
            if (ego.s_m, ego.speed_mps) == (mem.expect_s_m, mem.expect_speed_mps):
                return replace(mem, phase=RESERVED, losses=0, early="")
            out.append(AimDone(DONE_CANCEL))  # car following bound while waiting: not what was proposed
        return retry

    def _reserved(
        self, ego: Ego, view: Perception, mem: AimMemory, follow: float, out: list[Body]
    ) -> tuple[float, AimMemory]:
        """Drive the reservation: its acceleration, and the memory after (idle if it gives it up)."""
        p, path = self.model, ego.path
        a_free = min(p.accel_max_mps2, (path.speed_limit_mps - ego.speed_mps) / p.dt_s)
        committed = not before_line(ego) or cannot_stop_before(ego.s_m, ego.speed_mps, path.s_entry, p)
        if not committed:
            if follow < a_free - _TOL:  # cannot keep the profile: give it up, hold at the line
                out.append(AimDone(DONE_CANCEL))
                return follow, replace(mem, phase=IDLE, next_request_tick=ego.tick + self.retry_ticks)
            return p.accel_max_mps2, mem
        if ego.s_m >= self.world.junction_occupancy(path.lane_in, path.movement)[1]:  # the rear is out
            out.append(AimDone(DONE_EXIT))
            return follow, replace(mem, phase=DONE)
        return min(p.accel_max_mps2, self._guard(ego, view)), mem

    def _guard(self, ego: Ego, view: Perception) -> float:
        """Largest acceleration keeping a stop g0 behind wherever the leader could stop (m/s²)."""
        p = self.model
        leader = view.leader(ego.path.lane_in, ego.path.movement, ego.s_m)
        if leader is None:
            return math.inf
        s_a, v_a = kin.braking_advance(leader[0], leader[1], p.brake_max_mps2, p.dt_s)
        bound = s_a - p.vehicle_length_m - p.standstill_gap_m
        quad = 1.0 / (2.0 * p.brake_max_mps2)
        return kin.max_accel_for_bound(
            ego.s_m, ego.speed_mps, bound, quad, 0.0, v_a * v_a * quad, p.dt_s, p.brake_max_mps2
        )

    def _may_request(self, ego: Ego, view: Perception, mem: AimMemory, follow: float) -> bool:
        head = view.lane_heads.get(ego.path.lane_in)
        p, path = self.model, ego.path
        a_free = min(p.accel_max_mps2, (path.speed_limit_mps - ego.speed_mps) / p.dt_s)
        return (
            head is not None
            and head.vehicle_id == ego.vehicle_id
            and path.s_entry - ego.s_m <= self.params.request_horizon_m
            and ego.tick >= mem.next_request_tick
            and follow >= a_free - _TOL
        )

    def _request(self, ego: Ego, mem: AimMemory, accel: float, out: list[Body]) -> AimMemory:
        """Send the request of driving freely from the state the answer will find (see the module)."""
        p, path = self.model, ego.path
        v_lim = path.speed_limit_mps
        s2, v2 = kin.tick_update(ego.s_m, ego.speed_mps, accel, v_lim, p)
        for _ in range(self.answer_ticks - 1):  # what it drives while waiting
            a1 = kin.accel_to_stop_comfortably(s2, v2, path.s_entry, 0.0, p)
            s2, v2 = kin.tick_update(s2, v2, a1, v_lim, p)
        t_answer = (ego.tick + self.answer_ticks - 1) * p.dt_s  # start of the settling tick, as the agent computes it
        d = max(0.0, path.s_entry - s2)
        arrival_s = t_answer + kin.earliest_arrival_s(d, v2, v_lim, p.accel_max_mps2)
        arrival_v = min(v_lim, math.sqrt(v2 * v2 + 2.0 * p.accel_max_mps2 * d))
        out.append(AimRequest(arrival_s, arrival_v, path.lane_in, path.movement))
        return AimMemory(PENDING, ego.tick, mem.next_request_tick, arrival_s, arrival_v, s2, v2, mem.losses, "")
