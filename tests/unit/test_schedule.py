"""The scheduling problem of cooperative driving: subzones, order-to-times, exact and tree search."""

import itertools

import numpy as np
import pytest

from shared.model.params import ModelParams
from shared.strategies.mcts.params import MctsParams
from shared.strategies.mcts.schedule import Problem, Vehicle, exact_order, follow_order, greedy_order
from shared.strategies.mcts.search import search
from shared.strategies.mcts.snapshots import random_problem
from shared.strategies.mcts.subzones import Crossing, subzone_table

P = ModelParams()


def brute_force(problem: Problem) -> float:
    base = [q for q, n in enumerate(problem.sizes) for _ in range(n)]
    return min(problem.times(order)[1] for order in set(itertools.permutations(base)))


# --- subzones -------------------------------------------------------------------------------
def test_subzones_follow_from_the_footprints():
    table = subzone_table(P, 2)
    entry_cell = {1: 0, 3: 1, 5: 3, 7: 2}  # NW, NE, SE, SW: the quadrant each inbound lane enters
    for (lane, mv), uses in table.items():
        assert uses[0].cell == entry_cell[lane] and uses[0].offset_s == pytest.approx(0.0, abs=0.01)
        # a right turn of radius 1.5 m stays in its quadrant; a straight body (1.8 m wide on a
        # centreline 1.5 m off the axis) crosses two; a left turn's body sweeps all four
        assert len(uses) == {"R": 1, "S": 2, "L": 4}[mv]
    # a straight vehicle reaches its second cell when its front has covered half the junction
    second = table[(1, "S")][1]
    assert second.cell == 2 and second.offset_s == pytest.approx(3.0 / P.speed_limit_straight_mps, abs=0.01)


# --- order to times ---------------------------------------------------------------------------
def toy_problem(wait_tol_s: float = 100.0) -> Problem:
    """Two cells, Delta = 2 s, bodies that leave a cell as they reach it (no clearance). A (lane
    1) uses cell 0 at +0 and cell 1 at +0.5; C follows A in lane 1 on cell 0 only; B (lane 3)
    uses cell 1 at +0. Moving or standing, the same."""

    def v(vid, lane, mv, release, uses):
        return Vehicle(vid, lane, mv, release, uses, uses)

    a = v(0, 1, "S", 10.0, ((0, 0.0, 0.0), (1, 0.5, 0.5)))
    c = v(2, 1, "R", 10.5, ((0, 0.0, 0.0),))
    b = v(1, 3, "R", 10.2, ((1, 0.0, 0.0),))
    return Problem([[a, c], [b]], n_cells=2, interval_s=2.0, wait_tol_s=wait_tol_s)


def test_order_to_times_by_hand():
    pr = toy_problem()
    # A, B, C: A at its release 10; B reaches cell 1 >= 10.5 + 2 -> 12.5; C on cell 0 >= 10 + 2 -> 12
    times, delay = pr.times([0, 1, 0])
    assert times == {0: 10.0, 1: 12.5, 2: 12.0}
    assert delay == pytest.approx(0.0 + 2.3 + 1.5)
    # B, A, C: B at 10.2; A reaches cell 1 at T + 0.5 >= 12.2 -> 11.7; C >= 11.7 + 2 = 13.7
    times, delay = pr.times([1, 0, 0])
    assert times == {1: 10.2, 0: pytest.approx(11.7), 2: pytest.approx(13.7)}
    assert delay == pytest.approx(0.0 + 1.7 + 3.2)
    # A, C, B: C and B share no cell, so the same times as A, B, C; the exact solver finds 3.8
    assert pr.times([0, 0, 1])[0] == {0: 10.0, 2: 12.0, 1: 12.5}
    order, best = exact_order(pr)
    assert order in ([0, 1, 0], [0, 0, 1]) and best == pytest.approx(3.8)
    with pytest.raises(ValueError):
        pr.times([0, 0])


def test_order_to_times_on_the_real_subzones():
    crossing = Crossing(P, 2)
    n = crossing.vehicle(0, 1, "S", 5.0, 10.0)
    e = crossing.vehicle(1, 3, "S", 5.0, 10.0)
    s = crossing.vehicle(2, 5, "S", 5.0, 10.0)
    pr = Problem([[n], [e], [s], []], 4, 2.0, wait_tol_s=100.0)
    times, _ = pr.times([0, 2, 1])
    # opposite straights share no cell: both at their release. The crossing straight from E
    # enters NE at T + 0 and NW at T + 0.3: NE after the S straight (there at 5.0 + 0.3) by 2 s
    # binds (T >= 7.3), NW after the N straight (there at 5.0) would only ask T >= 6.7; both are
    # long gone by then (a straight at 10 m/s leaves a cell 0.65 or 0.95 s after the line)
    assert times[0] == times[2] == 5.0
    s_ne, e_ne = s.flying[1], e.flying[0]
    assert s_ne[0] == e_ne[0] == 1 and s_ne[2] == pytest.approx(0.95, abs=0.01)
    assert times[1] == pytest.approx(5.0 + s_ne[1] + 2.0 - e_ne[1]) == pytest.approx(7.3, abs=0.01)


def test_a_held_vehicle_starts_from_rest_and_clears_later():
    crossing = Crossing(P, 2)
    table = subzone_table(P, 2)
    # from rest at 2 m/s², a straight body leaves its far cell 9.5 m past the line after sqrt(9.5)
    # s (the 10 m/s limit is not reached); moving at 10 m/s it takes 0.95 s
    far = table[(1, "S")][1]
    assert far.d_out_m == pytest.approx(9.5, abs=0.02)
    assert crossing.uses(1, "S", 0.0)[1][2] == pytest.approx((2 * far.d_out_m / P.accel_max_mps2) ** 0.5)
    assert crossing.uses(1, "S", 10.0)[1][2] == pytest.approx(far.d_out_m / 10.0)
    # N straight first at 5.0, then the W straight (lane 7: SW at +0, SE at +0.3) must wait for
    # SW — where the N straight is from +0.3 to +0.95 — for Delta after 5.3: far beyond its
    # release, so it is planned from rest. From rest it would touch SW 0.1 s after the line, a
    # looser bound; an entry is never planned earlier than the moving bound, T = 7.3
    n = crossing.vehicle(0, 1, "S", 5.0, 10.0)
    w = crossing.vehicle(1, 7, "S", 5.0, 10.0)
    pr = Problem([[n], [], [], [w]], 4, 2.0, wait_tol_s=1.0)
    times, delay = pr.times([0, 3])
    assert w.standing[0][1] > w.flying[0][1]
    assert times[1] == pytest.approx(5.0 + n.flying[1][1] + 2.0 - w.flying[0][1], abs=1e-9)
    last = pr.step(pr.step(pr.root, 0)[1], 3)[1].last
    # SW is free again once W has left it, as if from rest (3.1 s: later than its entry + Delta)
    assert last[2] == pytest.approx(times[1] + w.standing[0][2])
    # with a tolerance that lets it count as moving, the same entry but an earlier exit
    pr_moving = Problem([[n], [], [], [w]], 4, 2.0, wait_tol_s=100.0)
    assert pr_moving.times([0, 3])[0] == times
    last_moving = pr_moving.step(pr_moving.step(pr_moving.root, 0)[1], 3)[1].last
    assert last_moving[2] < last[2]


def test_a_committed_prefix_comes_first():
    pr = toy_problem()
    pre = Problem([[pr.queues[0][1]], pr.queues[1]], 2, 2.0, 100.0, prefix=[pr.queues[0][0]])
    assert pre.prefix_times == {0: 10.0}
    times, delay = pre.times([1, 0])
    assert times == {1: 12.5, 2: 12.0} and delay == pytest.approx(2.3 + 1.5)


def test_clearance_holds_the_next_vehicle_until_a_cell_is_left():
    """A body in a cell for 3 s holds the next one 3 s, more than Delta."""
    a = Vehicle(0, 1, "S", 0.0, ((0, 0.0, 3.0),), ((0, 0.0, 3.0),))
    b = Vehicle(1, 3, "S", 0.0, ((0, 0.0, 1.0),), ((0, 0.0, 1.0),))
    pr = Problem([[a], [b]], 1, 2.0, 100.0)
    assert pr.times([0, 1])[0] == {0: 0.0, 1: 3.0}
    # b first: b leaves at 1.0, but Delta holds a until 2.0 — the better order, delay 2 not 3
    assert exact_order(pr) == ([1, 0], pytest.approx(2.0))


# --- solvers ------------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [3, 5, 7])
def test_exact_solver_equals_enumeration(n):
    for k in range(6):
        pr = random_problem(P, n, np.random.default_rng([n, k]))
        order, best = exact_order(pr)
        assert best == pytest.approx(brute_force(pr), abs=1e-9)
        assert pr.times(order)[1] == pytest.approx(best, abs=1e-9)
        # a bound from a good order prunes, it never changes the optimum
        assert exact_order(pr, incumbent=order)[1] == pytest.approx(best, abs=1e-9)


@pytest.mark.parametrize("n", [4, 6, 8])
def test_mcts_finds_the_optimum_of_small_instances(n):
    for k in range(5):
        pr = random_problem(P, n, np.random.default_rng([n, k]))
        res = search(pr, 1000, np.random.default_rng(k), MctsParams().uct_c, MctsParams().rollout_greedy_prob)
        assert res.delay_s == pytest.approx(exact_order(pr)[1], abs=1e-9)
        assert pr.times(res.order)[1] == pytest.approx(res.delay_s, abs=1e-9)


def test_mcts_is_never_worse_than_greedy_and_improves_on_it():
    gains = 0
    for k in range(8):
        pr = random_problem(P, 20, np.random.default_rng([20, k]))
        res = search(pr, 200, np.random.default_rng(k))
        assert res.delay_s <= greedy_order(pr)[1] + 1e-9 == res.greedy_delay_s + 1e-9
        gains += res.delay_s < res.greedy_delay_s - 1e-6
    assert gains >= 4  # the search is not just the greedy rule


def test_search_is_deterministic_for_a_seed():
    pr = random_problem(P, 25, np.random.default_rng(3))
    a = search(pr, 300, np.random.default_rng(42))
    b = search(pr, 300, np.random.default_rng(42))
    assert a == b


def test_an_incumbent_is_kept_unless_beaten():
    pr = random_problem(P, 12, np.random.default_rng(5))
    opt_order, opt = exact_order(pr)
    res = search(pr, 10, np.random.default_rng(0), incumbent=opt_order)
    assert res.order == opt_order and res.delay_s == pytest.approx(opt)
    # an earlier plan carried over: its vehicles in its order, the rest completed greedily
    ids = [v.vehicle_id for v in pr.vehicles(opt_order)]
    order, delay = follow_order(pr, ids[:6] + [999])
    assert order[:6] == opt_order[:6] and sorted(order) == sorted(opt_order)


def test_exact_solver_refuses_rather_than_approximates():
    pr = random_problem(P, 30, np.random.default_rng(1))
    with pytest.raises(RuntimeError, match="labels"):
        exact_order(pr, max_labels=50)


def _reference_completion(problem: Problem, state, rng, greedy_prob):
    """The rollout rule written step by step, as the tree search had it before
    :meth:`Problem.complete`: the greedy choice and step per vehicle, candidates recomputed."""
    order = []
    while cands := problem.candidates(state):
        if rng is not None and len(cands) > 1 and rng.random() >= greedy_prob:
            q = cands[int(rng.integers(len(cands)))]
            _, state = problem.step(state, q)
        else:  # the candidate whose next vehicle reaches its last cell earliest (ties: the first)
            reach = {c: problem.reach_time(state, c) for c in cands}
            q = min(cands, key=lambda c: reach[c])
            _, state = problem.step(state, q)
        order.append(q)
    return order, state


@pytest.mark.parametrize("greedy_prob", [1.0, 0.8, 0.0])
def test_complete_is_the_step_by_step_rule_bit_for_bit(greedy_prob):
    """Same orders, same float summaries (== on every float, not approx), same draws left in the
    random stream — from the root and from partial states, on congested random snapshots, with
    vehicles both flying and held (wait tolerance 1 s)."""
    for n, k in itertools.product((1, 5, 12, 30, 45), range(8)):
        pr = random_problem(P, n, np.random.default_rng([n, k]))
        starts = [pr.root]
        for q in pr.candidates(pr.root)[:2]:
            starts.append(pr.step(pr.root, q)[1])
        for i, state in enumerate(starts):
            fast_rng, ref_rng = np.random.default_rng([k, i]), np.random.default_rng([k, i])
            got = pr.complete(state, fast_rng, greedy_prob)
            want = _reference_completion(pr, state, ref_rng, greedy_prob)
            assert got == want
            assert fast_rng.random() == ref_rng.random()  # as many draws taken
    # without a stream it never draws and is the greedy order
    pr = random_problem(P, 20, np.random.default_rng(7))
    assert pr.complete(pr.root) == _reference_completion(pr, pr.root, None, 1.0)


@pytest.mark.parametrize("greedy_prob", [1.0, 0.8])
def test_complete_is_the_step_by_step_rule_when_standing_is_not_the_slower(greedy_prob):
    """As above, with standing profiles that reach a cell earlier than flying or use one more
    cell, for some vehicles: entry times from both loops of the earliest-entry rule."""
    for k in range(12):
        base = random_problem(P, 20, np.random.default_rng([99, k]))
        meta = np.random.default_rng([98, k])
        queues = []
        for queue in base.queues:
            lane = []
            for v in queue:
                standing = v.standing
                if meta.random() < 0.5:  # earlier into its cells, or into one more
                    standing = tuple((c, t_in - 0.3, t_out) for c, t_in, t_out in standing)
                if meta.random() < 0.3:
                    standing = (*standing, (int(meta.integers(base.n_cells)), 0.2, 1.5))
                lane.append(v._replace(standing=standing))
            queues.append(lane)
        pr = Problem(queues, base.n_cells, base.interval_s, 1.0)
        for i, state in enumerate([pr.root, *(pr.step(pr.root, q)[1] for q in pr.candidates(pr.root)[:2])]):
            fast_rng, ref_rng = np.random.default_rng([k, i]), np.random.default_rng([k, i])
            assert pr.complete(state, fast_rng, greedy_prob) == _reference_completion(pr, state, ref_rng, greedy_prob)
            assert fast_rng.random() == ref_rng.random()
