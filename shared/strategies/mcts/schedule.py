"""The scheduling problem of cooperative driving (SPEC §6.3), and its exact solution.

A **passing order** lists the vehicles to plan; vehicles of one inbound lane keep their lane
order. It is turned into junction entry times greedily: each vehicle in turn gets the earliest
entry time T that is

* no earlier than its release time r (when it could reach the stop line accelerating freely),
* such that it reaches every cell (subzone) it uses, at ``T + t_in``, at least Δ after the
  latest vehicle before it in the order reached that cell (SPEC §6.3), and
* [rowsim] not before that vehicle has left the cell (``T + t_out`` of the one before): the
  footprint must be out before the next comes in. The offsets ``t_in``, ``t_out`` come from the
  vehicle's crossing profile (:class:`shared.strategies.mcts.subzones.Crossing`): at its free speed when it gets
  the junction within ``wait_tol_s`` of its release, else from a standstill at the line.

Vehicles of one lane share their first cell, so Δ is also their minimum headway. The objective
is the total delay Σ (T − r) of the planned vehicles. Every later entry time is a non-decreasing
function of when each cell is free again — max(latest entry + Δ, latest exit), and the latest
exit is never later than the latest entry — so a partial order is summarised by (vehicles placed
per lane, that vector, delay so far), which is what both the tree search
(:mod:`shared.strategies.mcts.search`) and the exact dynamic programme below work on.

Times are in seconds on the run's clock.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from shared.strategies.mcts.draws import Draws

NEG_INF = -math.inf


Uses = tuple[tuple[int, float, float], ...]  # (cell, t_in, t_out) after crossing the line (s)


class Vehicle(NamedTuple):
    """One vehicle to plan."""

    vehicle_id: int
    lane_in: int
    movement: str
    release_s: float  # earliest junction entry (s)
    flying: Uses  # its cells when it crosses the line at its free speed
    standing: Uses  # its cells when it starts from the line


class Placement(NamedTuple):
    """A partial order summarised: enough to continue it exactly."""

    counts: tuple[int, ...]  # vehicles placed, per queue
    #: when each cell is free for the next vehicle: max(latest entry + Δ, latest exit) (s)
    last: tuple[float, ...]
    delay_s: float  # total delay of the vehicles placed so far


class Problem:
    """Queues of vehicles (one per inbound lane, in lane order) after a fixed prefix.

    ``prefix`` are vehicles whose order is already fixed (committed), placed first in the given
    order. ``interval_s`` is Δ; a vehicle planned more than ``wait_tol_s`` after its release
    is planned to start from a standstill.
    """

    def __init__(
        self,
        queues: Sequence[Sequence[Vehicle]],
        n_cells: int,
        interval_s: float,
        wait_tol_s: float,
        prefix: Sequence[Vehicle] = (),
    ):
        self.queues = tuple(tuple(q) for q in queues)
        self.interval_s = interval_s
        self.wait_tol_s = wait_tol_s
        self.n_cells = n_cells
        self.sizes = tuple(len(q) for q in self.queues)
        self._rows = tuple([_Row(v, wait_tol_s) for v in q] for q in self.queues)  # for rollout
        self.n_vehicles = sum(self.sizes)
        state = Placement(tuple(0 for _ in self.queues), tuple(NEG_INF for _ in range(n_cells)), 0.0)
        self.prefix = tuple(prefix)
        self.prefix_times: dict[int, float] = {}
        for v in prefix:
            t, last = self._place(state.last, v)
            self.prefix_times[v.vehicle_id] = t
            state = Placement(state.counts, last, state.delay_s + t - v.release_s)
        self.root = state

    def _earliest(self, last: Sequence[float], v: Vehicle) -> tuple[float, Uses]:
        """Entry time and crossing profile of ``v`` after the vehicles summarised by ``last``."""
        return _earliest_in(list(last), v, self.wait_tol_s)

    def _place(self, last: tuple[float, ...], v: Vehicle) -> tuple[float, tuple[float, ...]]:
        new = list(last)
        t, uses = _earliest_in(new, v, self.wait_tol_s)
        gap = self.interval_s
        for cell, t_in, t_out in uses:
            # the previous exit is no later than this entry (t + t_in >= last[cell]): only this
            # vehicle's entry and exit matter from now on
            new[cell] = max(t + t_in + gap, t + t_out)
        return t, tuple(new)

    def step(self, state: Placement, q: int) -> tuple[float, Placement]:
        """Place the next vehicle of queue ``q``: its entry time and the new summary."""
        k = state.counts[q]
        v = self.queues[q][k]
        t, last = self._place(state.last, v)
        counts = state.counts[:q] + (k + 1,) + state.counts[q + 1 :]
        return t, Placement(counts, last, state.delay_s + t - v.release_s)

    def reach_time(self, state: Placement, q: int) -> float:
        """When the next vehicle of queue ``q`` would reach the last of its cells (s)."""
        t, uses = self._earliest(state.last, self.queues[q][state.counts[q]])
        return t + uses[-1][1]

    def complete(
        self, state: Placement, rng: np.random.Generator | Draws | None = None, greedy_prob: float = 1.0
    ) -> tuple[list[int], Placement]:
        """Complete an order from ``state``: each step places the candidate whose next vehicle
        reaches its last cell earliest (ties: the first queue) — or, with ``rng`` and only when
        more than one queue is left, a seeded random candidate when a draw is ≥ ``greedy_prob``
        (``rng``: a Generator over PCG64, drawn from through :class:`shared.strategies.mcts.draws.Draws`
        — the same values, the stream left alike — or a Draws).
        Returns the queue indices placed and the final summary.

        Exactly the greedy rule and :meth:`step` in a loop, the same float expressions in
        the same order (tests/unit/test_schedule.py compares them bit for bit): :meth:`rollout`
        on a copy of ``state``."""
        lanes = self.lanes()
        for q in range(len(lanes)):
            lanes[q].placed = state.counts[q]
        cells = [Cell(x) for x in state.last]
        if rng is None or isinstance(rng, Draws):
            order, delay = self.rollout(lanes, cells, state.delay_s, rng, greedy_prob)
        else:
            draws = Draws(rng, self.n_vehicles + 1)  # at most one raw output and a half per step
            try:
                order, delay = self.rollout(lanes, cells, state.delay_s, draws, greedy_prob)
            finally:
                draws.close()
        return order, Placement(tuple([ln.placed for ln in lanes]), tuple([c.free_s for c in cells]), delay)

    def lanes(self) -> list[Lane]:
        """A partial order's queues, as :meth:`place` and :meth:`rollout` work on them: one
        :class:`Lane` per queue, none of its vehicles placed."""
        return [Lane(q, rows) for q, rows in enumerate(self._rows)]

    def place(self, lanes: list[Lane], cells: list[Cell], delay_s: float, q: int) -> float:
        """:meth:`step` in place: the next vehicle of queue ``q`` placed on ``lanes`` and
        ``cells`` (a partial order: each queue as a :class:`Lane`, each cell as a
        :class:`Cell`), and the new total delay (s) after ``delay_s``."""
        lane = lanes[q]
        r = lane.rows[lane.placed]
        t, held = _earliest_of(cells, r)
        gap = self.interval_s
        for u in r.stand if held else r.fly:
            cells[u.cell].free_s = max(t + u.t_in + gap, t + u.t_out)
        lane.placed += 1
        return delay_s + t - r.release

    def rollout(
        self, lanes: list[Lane], cells: list[Cell], delay_s: float, draws: Draws | None, greedy_prob: float
    ) -> tuple[list[int], float]:
        """:meth:`complete` in place, from the partial order ``lanes``, ``cells``, ``delay_s``
        (as in :meth:`place`) and with the draws of ``draws``: the queue indices placed and
        the final total delay (s). The tree search's rollouts, most of its time: the vehicles'
        figures as native objects (:class:`_Row`), each queue's count and each cell's time kept
        unboxed in its :class:`Lane` and :class:`Cell`, and the chosen vehicle's entry time
        kept from the comparison instead of computed again."""
        gap = self.interval_s
        delay = delay_s
        cands = [lane for lane in lanes if lane.placed < lane.size]
        order: list[int] = []
        while cands:
            if draws is not None and len(cands) > 1 and draws.random_at_least(greedy_prob):
                i = draws.integers(len(cands))
                lane = cands[i]
                r = lane.rows[lane.placed]
                t, held = _earliest_of(cells, r)
            else:  # the first of the earliest to reach their last cells
                i, best_reach = -1, math.inf
                lane = cands[0]
                r = lane.rows[lane.placed]
                t, held = 0.0, False
                for j in range(len(cands)):
                    c = cands[j]
                    rc = c.rows[c.placed]
                    tc, hc = _earliest_of(cells, rc)
                    reach = tc + (rc.stand_reach if hc else rc.fly_reach)
                    if reach < best_reach or i < 0:
                        i, lane, r, best_reach, t, held = j, c, rc, reach, tc, hc
            for u in r.stand if held else r.fly:
                cells[u.cell].free_s = max(t + u.t_in + gap, t + u.t_out)
            delay = delay + t - r.release
            lane.placed += 1
            if lane.placed == lane.size:
                cands.pop(i)  # the lane, found by index
            order.append(lane.q)
        return order, delay

    def candidates(self, state: Placement) -> list[int]:
        """Queues that still have a vehicle to place."""
        return [q for q, n in enumerate(self.sizes) if state.counts[q] < n]

    def times(self, order: Sequence[int]) -> tuple[dict[int, float], float]:
        """Entry time of every vehicle for an order of queue indices, and the total delay of
        the planned (non-prefix) vehicles."""
        if sorted(order) != sorted(q for q, n in enumerate(self.sizes) for _ in range(n)):
            raise ValueError("an order must name each queue once per vehicle in it")
        state = self.root
        out = {}
        for q in order:
            v = self.queues[q][state.counts[q]]
            out[v.vehicle_id], state = self.step(state, q)
        return out, state.delay_s - self.root.delay_s

    def vehicles(self, order: Sequence[int]) -> list[Vehicle]:
        """The vehicles of an order of queue indices."""
        counts = [0] * len(self.queues)
        out = []
        for q in order:
            out.append(self.queues[q][counts[q]])
            counts[q] += 1
        return out


class Cell:
    """One cell (subzone) of a partial order as :meth:`Problem.rollout` reads and writes it: when
    it is free again for the next vehicle, max(latest entry + Δ, latest exit) (s) — a float kept
    unboxed in a compiled object, changed in place."""

    __slots__ = ("free_s",)

    def __init__(self, free_s: float) -> None:
        self.free_s = free_s


class Lane:
    """One queue of a partial order as :meth:`Problem.rollout` reads and changes it: its index,
    its vehicles (as :class:`_Row`), how many there are and how many are placed."""

    __slots__ = ("q", "rows", "size", "placed")

    def __init__(self, q: int, rows: list[_Row]) -> None:
        self.q = q
        self.rows = rows
        self.size = len(rows)
        self.placed = 0


class _Use:
    """One cell of a crossing profile: the cell, and when the vehicle reaches and leaves it after
    crossing the line (s)."""

    __slots__ = ("cell", "t_in", "t_out")

    def __init__(self, cell: int, t_in: float, t_out: float) -> None:
        self.cell = cell
        self.t_in = t_in
        self.t_out = t_out


class _Row:
    """One vehicle as :meth:`Problem.rollout` reads it: its release, the latest entry at which
    it still crosses flying (release + wait tolerance, s), and per profile (flying, standing) its
    cells (:class:`_Use`) and the last cell's t_in (s) — the same floats as its
    :class:`Vehicle`, laid out for the compiled rollouts."""

    __slots__ = ("release", "latest_flying", "fly", "fly_reach", "stand", "stand_reach", "stand_within")

    def __init__(self, v: Vehicle, wait_tol_s: float) -> None:
        if not v.flying or not v.standing:
            raise ValueError(f"vehicle {v.vehicle_id}: a crossing uses at least one cell")
        self.release: float = v.release_s
        self.latest_flying: float = v.release_s + wait_tol_s
        self.fly: list[_Use] = [_Use(c, t_in, t_out) for c, t_in, t_out in v.flying]
        self.fly_reach: float = v.flying[-1][1]
        self.stand: list[_Use] = [_Use(c, t_in, t_out) for c, t_in, t_out in v.standing]
        self.stand_reach: float = v.standing[-1][1]
        #: every standing cell is a flying one reached no later flying: then no standing term
        #: last[cell] − t_in exceeds that cell's flying term (rounding is monotone), and the
        #: entry time of a held vehicle is the flying loop's (as from rest, the usual case)
        fly_in = {c: t_in for c, t_in, _ in v.flying}
        self.stand_within: bool = all(c in fly_in and fly_in[c] <= t_in for c, t_in, _ in v.standing)


def _earliest_of(cells: list[Cell], r: _Row) -> tuple[float, bool]:
    """:func:`_earliest_in` on a :class:`_Row` and :class:`Cell` objects: the entry time (s) and
    whether the vehicle is held (crosses from its line) — the same comparisons on the same floats."""
    t = r.release
    for u in r.fly:
        x = cells[u.cell].free_s - u.t_in
        if x > t:
            t = x
    if t <= r.latest_flying:
        return t, False
    if r.stand_within:  # held, and no standing term can raise t
        return t, True
    for u in r.stand:  # held: it will start from its line
        x = cells[u.cell].free_s - u.t_in
        if x > t:
            t = x
    return t, True


def _earliest_in(last: list[float], v: Vehicle, wait_tol_s: float) -> tuple[float, Uses]:
    """Entry time (s) and crossing profile of ``v`` when its cells are free again at ``last``
    (s): at its free speed if that is within ``wait_tol_s`` of its release, else from its line.
    (``last`` a list and the vehicle's fields read once: compiled, the rollouts' inner loop.)"""
    release, flying = v.release_s, v.flying
    t = release
    for cell, t_in, _ in flying:
        x = last[cell] - t_in
        if x > t:
            t = x
    if t <= release + wait_tol_s:
        return t, flying
    standing = v.standing
    for cell, t_in, _ in standing:  # held: it will start from its line
        x = last[cell] - t_in
        if x > t:
            t = x
    return t, standing


def greedy_order(problem: Problem, state: Placement | None = None) -> tuple[list[int], float]:
    """Complete an order by always placing the candidate that reaches its last cell earliest
    (ties: the first queue). Returns the queue indices and the planned vehicles' total delay."""
    order, final = problem.complete(problem.root if state is None else state)
    return order, final.delay_s - problem.root.delay_s


def follow_order(problem: Problem, vehicle_ids: Sequence[int]) -> tuple[list[int], float]:
    """An earlier order carried over: the vehicles of ``vehicle_ids`` that are still to plan, in
    that order (one that is not its lane's next is skipped), then completed greedily."""
    state = problem.root
    order = []
    for vid in vehicle_ids:
        for q in problem.candidates(state):
            if problem.queues[q][state.counts[q]].vehicle_id == vid:
                _, state = problem.step(state, q)
                order.append(q)
                break
    tail, _ = greedy_order(problem, state)
    order += tail
    return order, problem.times(order)[1]


def exact_order(
    problem: Problem, max_labels: int = 200_000, incumbent: Sequence[int] | None = None
) -> tuple[list[int], float]:
    """An order of least total delay, by dynamic programming over how many vehicles of each
    lane have passed (after Pei et al., IEEE T-ITS 2022).

    The state of the programme is the vector of counts; on each state it keeps the Pareto set of
    (delay so far, free-again time per cell) labels, since a label no better in delay and no
    earlier in any cell than another can never lead to a better order (every later entry time is
    monotone in those). Labels whose delay plus a lower bound on what is left (each lane's
    vehicles one Δ apart behind its cell's free time) exceeds the greedy order's delay are
    dropped too (or the ``incumbent`` order's, if better: a good one speeds this up). Exact; its
    cost grows with the number of labels kept, bounded by ``max_labels`` in total
    (``RuntimeError`` beyond, rather than a silent approximation).
    """
    root = problem.root
    greedy, greedy_delay = greedy_order(problem)
    if incumbent is not None and (inc := problem.times(incumbent)[1]) < greedy_delay:
        greedy, greedy_delay = list(incumbent), inc
    bound = root.delay_s + greedy_delay + 1e-9
    # a label: (delay, last, parent label, queue placed)
    layer: dict[tuple[int, ...], list[tuple]] = {root.counts: [(root.delay_s, root.last, None, -1)]}
    total = 1
    for _ in range(problem.n_vehicles):
        nxt: dict[tuple[int, ...], list[tuple]] = {}
        for counts, labels in layer.items():
            for label in labels:
                state = Placement(counts, label[1], label[0])
                for q in problem.candidates(state):
                    _, child = problem.step(state, q)
                    if child.delay_s + _still_to_wait(problem, child) > bound:
                        continue
                    bucket = nxt.setdefault(child.counts, [])
                    if _dominated(child.delay_s, child.last, bucket):
                        continue
                    bucket[:] = [b for b in bucket if not (child.delay_s <= b[0] and _le(child.last, b[1]))]
                    bucket.append((child.delay_s, child.last, label, q))
        layer = nxt
        total += sum(len(b) for b in layer.values())
        if total > max_labels:
            raise RuntimeError(f"exact solver: more than {max_labels} labels; the instance is too large")
    labels = next(iter(layer.values()), [])
    if not labels:  # rounding pruned the bound's own order: it is optimal
        return greedy, greedy_delay
    best = min(labels, key=lambda b: b[0])
    order = []
    node = best
    while node[2] is not None:
        order.append(node[3])
        node = node[2]
    return order[::-1], best[0] - root.delay_s


def _still_to_wait(problem: Problem, state: Placement) -> float:
    """A lower bound on the delay of the vehicles not yet placed: each waits at least for its
    first cell to be free, and for the one before it in its lane to enter that cell Δ earlier."""
    lb = 0.0
    gap = problem.interval_s
    for q, queue in enumerate(problem.queues):
        prev = None
        for v in queue[state.counts[q] :]:
            cell, a_in, _ = v.flying[0]
            b_in = max(a_in, v.standing[0][1])
            t = max(v.release_s, state.last[cell] - b_in)
            if prev is not None and prev[0] == cell:
                t = max(t, prev[1] + gap + prev[2] - b_in)
            lb += t - v.release_s
            prev = (cell, t, min(a_in, v.standing[0][1]))
    return lb


def _le(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return all(x <= y for x, y in zip(a, b))


def _dominated(delay: float, last: tuple[float, ...], bucket: list[tuple]) -> bool:
    return any(b[0] <= delay and _le(b[1], last) for b in bucket)
