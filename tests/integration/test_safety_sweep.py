"""RSS, RWA, MCTS and AIM are collision-free across the demand range and several seeds (SPEC §8).

Each run is checked at every tick by the independent safety checker. The in-process path runs
the same node code as the distributed stack (proved in test_determinism); one rate is also run
over Zenoh here.
"""

import pytest

from rowsim.inprocess import run_inprocess
from rowsim.launcher import run_distributed
from shared.config import RunConfig

pytestmark = pytest.mark.slow

RATES = [100, 200, 300, 400, 500, 600, 700, 800]
SEEDS = [1, 2, 3]


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("rate", RATES)
@pytest.mark.parametrize("strategy", ["rss", "rwa"])
def test_strategy_is_safe(strategy, rate, seed):
    cfg = RunConfig(strategy=strategy, rate_veh_per_lane_h=rate, duration_s=240, seed=seed, agents=1, max_drain_s=60)
    rec = run_inprocess(cfg)
    verdict = rec.safety
    assert verdict["safe"], verdict
    assert verdict["ticks_checked"] == rec.end.last_tick
    assert sum(1 for r in rec.vehicles.values() if r.exit_s is not None) > 0


@pytest.mark.parametrize("seed", SEEDS[:2])
@pytest.mark.parametrize("rate", RATES)
def test_mcts_is_safe(rate, seed):
    """Shorter runs than the others' (a plan every second costs CPU); the 20-minute reference
    runs of docs/results.md are checked the same way."""
    cfg = RunConfig(strategy="mcts", rate_veh_per_lane_h=rate, duration_s=120, seed=seed, agents=1, max_drain_s=60)
    rec = run_inprocess(cfg)
    verdict = rec.safety
    assert verdict["safe"], verdict
    assert verdict["ticks_checked"] == rec.end.last_tick
    assert sum(1 for r in rec.vehicles.values() if r.exit_s is not None) > 0
    assert rec.v2x["plan"].messages > 0 and rec.v2x["state_share"].messages > 0


@pytest.mark.parametrize("seed", SEEDS[:2])
@pytest.mark.parametrize("rate", RATES)
def test_aim_is_safe(rate, seed):
    """120 s like MCTS's (the independent checker at every tick); every vehicle drives a
    reservation, so each one that entered asked, was confirmed and released."""
    cfg = RunConfig(strategy="aim", rate_veh_per_lane_h=rate, duration_s=120, seed=seed, agents=1, max_drain_s=60)
    rec = run_inprocess(cfg)
    verdict = rec.safety
    assert verdict["safe"], verdict
    assert verdict["ticks_checked"] == rec.end.last_tick
    entered = sum(1 for r in rec.vehicles.values() if r.enter_junction_s is not None)
    assert sum(1 for r in rec.vehicles.values() if r.exit_s is not None) > 0
    assert rec.v2x["aim_confirm"].messages >= entered and rec.v2x["aim_done"].messages >= entered


@pytest.mark.parametrize("seed", [3, 4])
@pytest.mark.parametrize("rate", RATES)
def test_zsr_is_safe(rate, seed):
    """120 s on seeds ZSR was not tuned on (1 and 2 were; the independent checker at every tick); a vehicle
    crosses only a booking it holds, so there are at least as many bookings as vehicles that entered."""
    cfg = RunConfig(strategy="zsr", rate_veh_per_lane_h=rate, duration_s=120, seed=seed, agents=1, max_drain_s=60)
    rec = run_inprocess(cfg)
    verdict = rec.safety
    assert verdict["safe"], verdict
    assert verdict["ticks_checked"] == rec.end.last_tick
    entered = sum(1 for r in rec.vehicles.values() if r.enter_junction_s is not None)
    assert entered > 0 and rec.v2x["zsr_book"].messages >= entered
    # every vehicle's book must hold every booking: a booking some receiver dropped would be unsafe
    assert sum(rec.v2x_dropped.values()) == 0, dict(rec.v2x_dropped)


@pytest.mark.integration
@pytest.mark.parametrize("strategy", ["rss", "rwa", "mcts", "aim", "zsr"])
def test_safe_over_zenoh_at_high_demand(strategy):
    cfg = RunConfig(strategy=strategy, rate_veh_per_lane_h=800, duration_s=180, seed=4, agents=2, max_drain_s=0)
    rec = run_distributed(cfg)
    assert rec.safety["safe"], rec.safety
