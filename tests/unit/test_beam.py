"""The beam planner (issue 16): exact where it can hold every state, a certified bound, pure."""

import itertools

import numpy as np
import pytest

from shared.config import RunConfig, parse_param
from shared.model.params import ConfigError, ModelParams
from shared.strategies.mcts.beam import _lanes, beam_order, lower_bound_to_go
from shared.strategies.mcts.params import MctsParams
from shared.strategies.mcts.schedule import Problem, _still_to_wait, exact_order, greedy_order
from shared.strategies.mcts.snapshots import random_problem

P = ModelParams()
WIDTH = MctsParams().beam_width
#: wide enough to hold every state of every level of the instances below (a level of n
#: vehicles over 4 lanes has at most C(n+3, 3) count vectors, each with few Pareto labels)
UNLIMITED = 100_000


def brute_force(problem: Problem) -> float:
    base = [q for q, n in enumerate(problem.sizes) for _ in range(n)]
    return min(problem.times(order)[1] for order in set(itertools.permutations(base)))


@pytest.mark.parametrize("n, k", [(n, k) for n in (2, 4, 6, 7) for k in range(4)])
def test_an_unlimited_beam_is_the_exact_programme(n, k):
    pr = random_problem(P, n, np.random.default_rng([n, k]))
    got = beam_order(pr, UNLIMITED, per_counts=UNLIMITED)
    assert got.delay_s == pytest.approx(brute_force(pr), abs=1e-9)
    assert got.lower_bound_s == pytest.approx(got.delay_s, abs=1e-9)  # nothing dropped: certified optimal
    assert pr.times(got.order)[1] == pytest.approx(got.delay_s, abs=1e-9)  # the order has the delay it claims


@pytest.mark.parametrize("n", [10, 14])
def test_an_unlimited_beam_matches_exact_order_on_larger_instances(n):
    for k in range(2):
        pr = random_problem(P, n, np.random.default_rng([n, k]))
        assert beam_order(pr, UNLIMITED, per_counts=UNLIMITED).delay_s == pytest.approx(exact_order(pr)[1], abs=1e-9)


@pytest.mark.parametrize("n", [8, 12, 16, 20])
def test_the_default_beam_stays_within_its_certified_bound(n):
    """At the default width the beam may miss the optimum, but the optimum always lies between
    its lower bound and its delay: the true gap is within the gap it computes."""
    for k in range(3):
        pr = random_problem(P, n, np.random.default_rng([n, k]))
        got = beam_order(pr, WIDTH)
        opt = exact_order(pr, max_labels=2_000_000, incumbent=got.order)[1]
        assert got.lower_bound_s <= opt + 1e-9 <= got.delay_s + 2e-9
        assert got.delay_s <= got.greedy_delay_s + 1e-9
        assert got.delay_s - opt <= got.delay_s - got.lower_bound_s + 1e-9


def test_a_narrow_beam_still_bounds_the_optimum_and_beats_greedy():
    pr = random_problem(P, 16, np.random.default_rng([16, 0]))
    opt = exact_order(pr)[1]
    for width in (1, 2, 5):
        got = beam_order(pr, width)
        assert got.lower_bound_s <= opt + 1e-9 <= got.delay_s + 2e-9
        assert got.delay_s <= greedy_order(pr)[1] + 1e-9


def test_the_bound_is_the_exact_programmes_bound():
    pr = random_problem(P, 12, np.random.default_rng([12, 3]))
    lanes = _lanes(pr)
    state = pr.root
    for q in [0, 1, 1, 2, 3, 0, 2]:
        if state.counts[q] < pr.sizes[q]:
            state = pr.step(state, q)[1]
        assert lower_bound_to_go(pr, lanes, state) == pytest.approx(_still_to_wait(pr, state), abs=1e-9)


def test_the_beam_is_pure_and_deterministic():
    pr = random_problem(P, 30, np.random.default_rng([30, 1]))
    a, b = beam_order(pr, 16), beam_order(pr, 16)
    assert a == b
    again = random_problem(P, 30, np.random.default_rng([30, 1]))
    assert beam_order(again, 16) == a


def test_an_incumbent_is_kept_unless_beaten():
    pr = random_problem(P, 12, np.random.default_rng([12, 0]))
    opt_order, opt = exact_order(pr)
    kept = beam_order(pr, 1, incumbent=opt_order)  # a one-wide beam cannot do better than the optimum
    assert kept.order == opt_order and kept.delay_s == pytest.approx(opt)
    with pytest.raises(ValueError):
        beam_order(pr, 0)


def test_the_planner_is_a_parameter():
    assert parse_param("mcts_planner", "beam") == "beam"
    cfg = RunConfig(strategy="mcts").with_params({"mcts_planner": "beam", "mcts_beam_width": 8}).validate()
    assert cfg.params.planner == "beam" and cfg.params.beam_width == 8
    with pytest.raises(ConfigError, match="mcts_planner"):
        RunConfig(strategy="mcts").with_params({"mcts_planner": "bean"}).validate()
    with pytest.raises(ConfigError, match="mcts_beam_width"):
        RunConfig(strategy="mcts").with_params({"mcts_beam_width": 0}).validate()


def test_the_beam_planner_plans_the_scene_like_the_exact_one_and_leaves_the_stream_alone():
    """Four vehicles: the beam holds every state, so its plans are the optimum's; it draws
    nothing from the planner's random stream (the plan is a function of the states alone)."""
    from test_mcts_strategy import play

    rec_beam, log = play(RunConfig().with_params({"mcts_planner": "beam"}))
    rec_exact, _ = play(RunConfig().with_params({"mcts_exact_up_to": 40}))
    delays = lambda rec: [
        round(r.exit_s - r.arrival_s, 6) for r in sorted(rec.vehicles.values(), key=lambda r: r.vehicle_id)
    ]
    assert rec_beam.safe and any(m.kind == "plan" for m in log)
    assert delays(rec_beam) == delays(rec_exact)


def test_the_strategy_plans_by_the_beam_without_drawing_randomness():
    from shared.model.geometry import World
    from shared.strategies.mcts.strategy import MctsStrategy, Share

    strategy = MctsStrategy(World(P), MctsParams(planner="beam"))
    shares = [
        Share(i, lane, mv, 10.0 + 8 * i, 10.0)
        for i, (lane, mv) in enumerate([(1, "S"), (3, "L"), (5, "R"), (7, "S"), (1, "L")])
    ]
    rng = np.random.default_rng(7)
    state = rng.bit_generator.state
    a = strategy.plan(10, shares, 1.0, None, rng)
    assert rng.bit_generator.state == state
    assert strategy.plan(10, shares, 1.0, None, np.random.default_rng(8)) == a
    assert sorted(s.vehicle_id for s in a.slots) == list(range(5))
