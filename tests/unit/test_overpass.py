"""The overpass floor (issue 12): a reference, labelled as such, below every strategy's delay."""

import pytest

from rowsim.inprocess import run_inprocess
from shared.config import RunConfig
from shared.model.records import VehicleRecord as R
from shared.results.outputs import build_summary
from shared.results.safety import SafetyChecker
from shared.strategies import REGISTRY


def test_a_reference_checker_counts_crossing_overlaps_apart_and_still_fails_on_the_rest(world):
    c = SafetyChecker(world, cross_lane_expected=True)
    # N straight and E straight overlapping in the junction (as in test_safety): expected on bridges
    c.check(1.0, [R(1, 1, "S", 199.5, 5.0, 0.0, None), R(2, 3, "S", 202.5, 5.0, 0.0, None)])
    assert c.safe and c.cross_lane == {"collision": 1}
    # two vehicles of one inbound lane 3 m apart front to front: a real rear-end collision
    c.check(1.1, [R(3, 5, "S", 50.0, 0.0, 0.0, None), R(4, 5, "L", 53.0, 0.0, 0.0, None)])
    assert not c.safe and c.counts == {"collision": 1, "gap": 1}  # overlapping, so below g0 too
    assert c.verdict()["cross_lane"] == {"collision": 1}
    assert "cross_lane" not in SafetyChecker(world).verdict()  # strategies' verdicts are as before


def test_overpass_runs_are_labelled_as_the_reference():
    assert REGISTRY["overpass"].reference and not any(REGISTRY[s].reference for s in ("rss", "rwa", "mcts"))
    cfg = RunConfig(strategy="overpass", rate_veh_per_lane_h=600, duration_s=120, seed=2, agents=1, max_drain_s=120)
    s = build_summary(run_inprocess(cfg), wall_s=0.0)
    assert s["reference"] is True and s["safe"]["safe"]
    assert s["safe"]["cross_lane"].get("collision", 0) > 0  # movements did cross "through" each other
    assert s["v2x_messages"] == 0
    rss = build_summary(run_inprocess(RunConfig(**{**cfg.__dict__, "strategy": "rss"})), wall_s=0.0)
    assert rss["reference"] is False and "cross_lane" not in rss["safe"]


@pytest.mark.parametrize("seed", [1, 4])
def test_no_strategy_beats_the_floor(seed):
    """Same demand: the overpass's average delay over every arrived vehicle is the lowest."""
    delays = {}
    for strategy in ("overpass", "rss", "rwa"):
        cfg = RunConfig(
            strategy=strategy, rate_veh_per_lane_h=500, duration_s=120, seed=seed, agents=1, max_drain_s=300
        )
        s = build_summary(run_inprocess(cfg), wall_s=0.0)
        assert s["drained"]
        delays[strategy] = s["avg_delay_all_s"]
    assert delays["overpass"] <= min(delays["rss"], delays["rwa"]), delays
