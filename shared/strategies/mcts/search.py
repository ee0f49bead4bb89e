"""Monte Carlo tree search over passing orders (SPEC §6.3, after Xu et al., arXiv 1902.01024).

One tree level per vehicle; the children of a node are the next unplanned vehicle of each lane
(vehicles of one lane keep their order). Selection by UCT, rollouts completing the order with the
rule "the candidate that reaches all its cells earliest, else (with probability
1 − ``greedy_prob``) a seeded random one". The budget is a number of iterations, so a search is a
pure function of the problem and the random stream. The best complete order met is returned; the
first rollout is the deterministic greedy order, so the search is never worse than it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from shared.strategies.mcts.draws import Draws
from shared.strategies.mcts.schedule import Cell, Lane, Problem, greedy_order


class SearchResult(NamedTuple):
    order: list[int]  # queue indices
    delay_s: float  # total delay of the planned vehicles
    greedy_delay_s: float  # the greedy order's, for comparison
    iterations: int


class _Node:
    """A tree node: the queue placed to reach it (-1 at the root) and the partial order there —
    vehicles placed per queue, when each cell is free again (s), total delay (s) — as
    :meth:`Problem.place` works on them."""

    __slots__ = ("action", "counts", "last", "delay_s", "untried", "children", "visits", "reward")

    def __init__(self, action: int, counts: list[int], last: list[float], delay_s: float, untried: list[int]):
        self.action = action
        self.counts = counts
        self.last = last
        self.delay_s = delay_s
        self.untried = untried
        self.children: list[_Node] = []  # in the order expanded
        self.visits = 0
        self.reward = 0.0


def search(
    problem: Problem,
    iterations: int,
    rng: np.random.Generator,
    uct_c: float = 1.0,
    greedy_prob: float = 0.8,
    incumbent: Sequence[int] | None = None,
) -> SearchResult:
    """Search ``iterations`` times from the problem's root and return the best order found.

    ``incumbent`` (an order of queue indices, e.g. the previous plan carried over) is kept unless
    the search finds a strictly better one, so that plans change only for a gain.
    """
    greedy, greedy_delay = greedy_order(problem)
    best_order, best_delay = greedy, greedy_delay
    if incumbent is not None:
        inc_delay = problem.times(incumbent)[1]
        if inc_delay <= greedy_delay + 1e-9:
            best_order, best_delay = list(incumbent), inc_delay
    if problem.n_vehicles <= 1 or iterations <= 0:
        return SearchResult(best_order, best_delay, greedy_delay, 0)
    # rewards near 1 for the greedy order; padding by one second per vehicle keeps them finite
    scale = greedy_delay + problem.n_vehicles
    start = problem.root
    root = _Node(-1, list(start.counts), list(start.last), start.delay_s, problem.candidates(start))
    # the rollouts' scratch, loaded from a node each iteration
    lanes, cells = problem.lanes(), [Cell(x) for x in start.last]
    # the same draws as from rng, taken in blocks (a rollout step takes at most about one: in
    # runs at λ 800, 0.83 per iteration and vehicle on average, 0.96 at most); rng is left where
    # the same calls on it would leave it
    draws = Draws(rng, iterations * problem.n_vehicles)
    try:
        for _ in range(iterations):
            best_order, best_delay = _iterate(
                problem, root, lanes, cells, draws, uct_c, greedy_prob, scale, best_order, best_delay
            )
    finally:
        draws.close()
    return SearchResult(best_order, best_delay, greedy_delay, iterations)


def _iterate(
    problem: Problem,
    root: _Node,
    lanes: list[Lane],
    cells: list[Cell],
    draws: Draws,
    uct_c: float,
    greedy_prob: float,
    scale: float,
    best_order: list[int],
    best_delay: float,
) -> tuple[list[int], float]:
    """One iteration — selection, expansion, rollout, backpropagation — and the best order so far."""
    node, path, actions = root, [root], []
    while not node.untried and node.children:  # selection: the first child of highest UCT value
        log_n = math.log(float(node.visits))  # as math.log of the int (compiled: no call through the module)
        children = node.children
        node = children[0]
        best_uct = node.reward / node.visits + uct_c * math.sqrt(log_n / node.visits)
        for i in range(1, len(children)):
            child = children[i]
            uct = child.reward / child.visits + uct_c * math.sqrt(log_n / child.visits)
            if uct > best_uct:
                node, best_uct = child, uct
        path.append(node)
        actions.append(node.action)
    counts, last = node.counts, node.last
    for i in range(len(lanes)):
        lanes[i].placed = counts[i]
    for i in range(len(cells)):
        cells[i].free_s = last[i]
    delay_s = node.delay_s
    if node.untried:  # expansion
        q = node.untried.pop(draws.integers(len(node.untried)))
        delay_s = problem.place(lanes, cells, delay_s, q)
        untried = [lane.q for lane in lanes if lane.placed < lane.size]
        child = _Node(q, [lane.placed for lane in lanes], [c.free_s for c in cells], delay_s, untried)
        node.children.append(child)
        node = child
        path.append(node)
        actions.append(q)
    # rollout: the rule of the module docstring (Problem.complete), on the scratch
    tail, final_delay_s = problem.rollout(lanes, cells, delay_s, draws, greedy_prob)
    delay = final_delay_s - problem.root.delay_s
    if delay < best_delay - 1e-9:
        best_order, best_delay = actions + tail, delay
    reward = scale / (delay + problem.n_vehicles)
    for n in path:  # backpropagation
        n.visits += 1
        n.reward += reward
    return best_order, best_delay
