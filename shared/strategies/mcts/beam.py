"""Beam search over passing orders: the exact programme's states, a bounded number per level.

The passing order is a merge of the four lanes' queues (a lane keeps its order), so a partial
order is summarised by the vector of counts per lane and when each cell is free again
(:class:`shared.strategies.mcts.schedule.Placement`), which is what the exact dynamic programme
(:func:`shared.strategies.mcts.schedule.exact_order`) works on. The beam search walks the same
levels (one per vehicle placed) but keeps only the ``width`` most promising states of each,
ranked by the programme's own lower bound: delay so far plus the least delay the unplaced
vehicles can still have (:func:`lower_bound_to_go`); a full level takes at most
``LABELS_PER_COUNTS`` states with the same counts per lane while others wait (diversity). Within
a level a state that is no better in delay and no earlier in any cell than another is dropped
(it can never lead to a better order), as are states whose bound already exceeds the best
complete order known (greedy, or the ``incumbent``: the previous plan carried over).

Its cost is bounded by the width: at most ``width × lanes`` states are built per level, each in
time linear in the vehicles, so the CPU time per plan grows linearly with the width (about
0.7 ms per unit at 40 vehicles, docs/benchmarks.md). No random stream: a plan is a pure
function of the problem. A width at least the number of states a level can hold makes it the
exact programme. The least bound among the states it dropped is a lower bound on the optimum
(every order passes through a kept or a dropped state of each level, or is beaten by the best
order known), so each result carries a certified gap — a loose one, as the bound ignores the
lanes' conflicts.

Times are in seconds on the run's clock.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from operator import le
from typing import NamedTuple

from shared.strategies.mcts.schedule import NEG_INF, Placement, Problem, Vehicle, greedy_order

#: slack on delay comparisons (s): floating-point ties are ties
EPS_S = 1e-9
#: A full level keeps at most this many partial orders with the same counts per lane before it
#: takes a third (the Pareto set of one state of the programme can fill a beam with near-copies;
#: on ``bench/bench_mcts.py``'s 20 snapshots at 40 vehicles, width 48: a 3.8 % gap with 2, 4.4 %
#: with 3, 5.9 % with 1, about 6 % with no limit).
LABELS_PER_COUNTS = 2


class BeamResult(NamedTuple):
    order: list[int]  # queue indices
    delay_s: float  # total delay of the planned vehicles (s)
    greedy_delay_s: float  # the greedy order's, for comparison (s)
    lower_bound_s: float  # no order of the problem has less total delay than this (s)
    states: int  # partial orders built (the work done)


class _Lane(NamedTuple):
    """What the bound needs of one queue, per vehicle: (first cell, release, latest entry offset
    into the first cell, earliest one)."""

    cell: int
    rows: tuple[tuple[float, float, float], ...]  # (release_s, b_in_s, a_min_s) per vehicle


def _lanes(problem: Problem) -> tuple[_Lane, ...]:
    out = []
    for queue in problem.queues:
        rows = tuple(_row(v) for v in queue)
        out.append(_Lane(queue[0].flying[0][0] if queue else 0, rows))
    return tuple(out)


def _row(v: Vehicle) -> tuple[float, float, float]:
    a_in, s_in = v.flying[0][1], v.standing[0][1]
    return (v.release_s, max(a_in, s_in), min(a_in, s_in))


def lower_bound_to_go(problem: Problem, lanes: Sequence[_Lane], state: Placement) -> float:
    """A lower bound on the delay of the vehicles not yet placed (s): each waits at least for
    its lane's first cell to be free, and for the one before it in its lane to have entered that
    cell Δ earlier — the bound of the exact programme, over per-vehicle figures computed once
    (vehicles of one lane share their first cell)."""
    return sum(_lane_bounds(problem, lanes, state, None, None, {}))


def _lane_bounds(
    problem: Problem,
    lanes: Sequence[_Lane],
    state: Placement,
    parent: Placement | None,
    parent_bounds: tuple[float, ...] | None,
    memo: dict,
) -> tuple[float, ...]:
    """Each lane's part of the bound; a lane whose count and first cell did not change since
    ``parent`` keeps its part of ``parent_bounds``, the others are looked up in ``memo``."""
    out = []
    gap = problem.interval_s
    for q, lane in enumerate(lanes):
        k, free = state.counts[q], state.last[lane.cell]
        if (
            parent is not None
            and parent_bounds is not None
            and parent.counts[q] == k
            and parent.last[lane.cell] == free
        ):
            out.append(parent_bounds[q])
            continue
        key = (q, k, free)
        got = memo.get(key)
        if got is None:
            got = memo[key] = _lane_bound(lane.rows[k:], free, gap)
        out.append(got)
    return tuple(out)


def _lane_bound(rows: Sequence[tuple[float, float, float]], free: float, gap: float) -> float:
    lb = 0.0
    prev_t = NEG_INF
    for r, b_in, a_min in rows:
        t = r if r > free - b_in else free - b_in
        if prev_t - b_in > t:
            t = prev_t - b_in
        lb += t - r
        prev_t = t + gap + a_min
    return lb


def beam_order(
    problem: Problem, width: int, incumbent: Sequence[int] | None = None, per_counts: int = LABELS_PER_COUNTS
) -> BeamResult:
    """The best order a beam of ``width`` states per level finds (never worse than the greedy
    order, nor than ``incumbent``, which is kept unless a strictly better order is found, so
    that plans change only for a gain). ``per_counts``: states kept per counts vector."""
    if width < 1 or per_counts < 1:
        raise ValueError(f"beam width and states per counts must be at least 1, got {width}, {per_counts}")
    root = problem.root
    greedy, greedy_delay = greedy_order(problem)
    best_order, best_delay = greedy, greedy_delay
    if incumbent is not None and (inc := problem.times(incumbent)[1]) <= greedy_delay + EPS_S:
        best_order, best_delay = list(incumbent), inc
    lanes = _lanes(problem)
    memo: dict = {}
    cutoff = root.delay_s + best_delay - EPS_S  # only states that can beat the best order known
    # a state: (bound, placement, path, the bound's part per lane), the path the queues placed
    # as nested pairs
    layer: list[tuple] = [(0.0, root, None, _lane_bounds(problem, lanes, root, None, None, memo))]
    dropped = root.delay_s + best_delay  # least bound of a dropped state (or the best order's)
    built = 0
    for _ in range(problem.n_vehicles):
        children = _expand(problem, lanes, layer, cutoff, memo)
        built += len(children)
        children.sort(key=lambda c: c[0])  # stable: ties keep the expansion order
        if len(children) > width:
            children, first_out = _select(children, width, per_counts)
            dropped = min(dropped, first_out)
        layer = children
        if not layer:
            break
    if layer:
        _, final, path, _ = min(layer, key=lambda c: c[1].delay_s)
        delay = final.delay_s
        if delay - root.delay_s < best_delay - EPS_S:
            best_order, best_delay = _unwind(path), delay - root.delay_s
    lower = min(dropped - root.delay_s, best_delay)
    return BeamResult(best_order, best_delay, greedy_delay, max(lower, 0.0), built)


def _expand(problem: Problem, lanes: Sequence[_Lane], layer: list[tuple], cutoff: float, memo: dict) -> list[tuple]:
    """The next level: every child of ``layer`` whose bound does not exceed ``cutoff``, without
    the dominated ones (same counts, no less delay, no earlier in any cell)."""
    by_counts: dict[tuple[int, ...], list[tuple]] = {}
    sizes = problem.sizes
    for _, state, path, parent_hs in layer:
        counts = state.counts
        for q, size in enumerate(sizes):
            if counts[q] == size:
                continue
            child = problem.step(state, q)[1]
            delay = child.delay_s
            hs = _lane_bounds(problem, lanes, child, state, parent_hs, memo)
            f = delay + sum(hs)
            if f > cutoff:
                continue
            bucket = by_counts.get(child.counts)
            if bucket is None:
                by_counts[child.counts] = [(f, child, (q, path), hs)]
                continue
            last = child.last
            if any(b[1].delay_s <= delay and _le(b[1].last, last) for b in bucket):
                continue
            bucket[:] = [b for b in bucket if not (delay <= b[1].delay_s and _le(last, b[1].last))]
            bucket.append((f, child, (q, path), hs))
    return [c for bucket in by_counts.values() for c in bucket]


def _select(children: list[tuple], width: int, per_counts: int) -> tuple[list[tuple], float]:
    """The first ``width`` of ``children`` (sorted by bound), at most ``per_counts`` of one
    counts vector while others wait (the rest fill what room is left, best first), and the
    least bound of those left out (inf if none)."""
    first: list[tuple] = []
    extra: list[tuple] = []
    seen: dict[tuple[int, ...], int] = {}
    for c in children:
        n = seen.get(c[1].counts, 0)
        if n < per_counts:
            first.append(c)
            seen[c[1].counts] = n + 1
        else:
            extra.append(c)
    if len(first) >= width:
        kept, left = first[:width], first[width:] + extra
    else:
        room = width - len(first)
        kept, left = first + extra[:room], extra[room:]
    return kept, min((c[0] for c in left), default=math.inf)


def _unwind(path: tuple | None) -> list[int]:
    order = []
    while path is not None:
        q, path = path
        order.append(q)
    return order[::-1]


def _le(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return all(map(le, a, b))
