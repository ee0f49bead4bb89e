"""Every strategy stays collision-free under a lossy, late V2X channel (issue 14), by the
independent checker — the short CI version of bench/bench_channel_safety.py's grid.

One hard corner per strategy: 20 % loss in Gilbert–Elliott bursts of 5 ticks on average, every
message 1 tick late plus 0–2 ticks of jitter (so messages overtake each other). MCTS and AIM are
told that worst delay (``*_channel_delay_ticks`` = 3); RWA's time-outs need no setting; RSS sends
nothing. Each run must also have lost messages, and RWA must have retransmitted, so that the
test is about a lossy channel at all.
"""

from dataclasses import replace

import pytest

from rowsim.inprocess import run_inprocess
from shared.config import RunConfig, default_strategy_params
from shared.model.channel import ChannelParams
from shared.results.outputs import build_summary

pytestmark = pytest.mark.slow

CHANNEL = ChannelParams(v2x_loss=0.2, v2x_burst_ticks=5.0, v2x_latency_ticks=1, v2x_jitter_ticks=2)


@pytest.mark.parametrize("strategy", ["rss", "rwa", "mcts", "aim"])
def test_safe_under_loss_bursts_and_latency(strategy):
    sp = default_strategy_params()
    if strategy in ("mcts", "aim"):
        sp[strategy] = replace(sp[strategy], channel_delay_ticks=CHANNEL.max_delay_ticks)
    cfg = RunConfig(
        strategy=strategy,
        rate_veh_per_lane_h=600,
        duration_s=90,
        seed=2,
        agents=1,
        max_drain_s=60,
        channel=CHANNEL,
        strategy_params=sp,
    )
    rec = run_inprocess(cfg)
    assert rec.safety["safe"], rec.safety
    assert rec.safety["ticks_checked"] == rec.end.last_tick
    assert sum(1 for r in rec.vehicles.values() if r.exit_s is not None) > 0
    counts = rec.channel.to_dict(cfg)
    if strategy != "rss":
        assert counts["lost"] > 0, counts
    if strategy == "rwa":
        assert rec.channel.retransmissions > 0


@pytest.mark.parametrize("platoon_max", [4, 8])
def test_rwa_platoons_safe_under_loss_bursts_and_latency(platoon_max):
    """RWA with platoons on (issue 13), the same corner: a lost invitation, join, member list or
    platoon_assign costs time only; platoons did form, and the run stays collision-free."""
    sp = default_strategy_params()
    sp["rwa"] = replace(sp["rwa"], platoon_max=platoon_max, platoon_starve_s=600.0)
    cfg = RunConfig(
        strategy="rwa",
        rate_veh_per_lane_h=600,
        duration_s=90,
        seed=2,
        agents=1,
        max_drain_s=60,
        channel=CHANNEL,
        strategy_params=sp,
    )
    rec = run_inprocess(cfg)
    assert rec.safety["safe"], rec.safety
    assert rec.safety["ticks_checked"] == rec.end.last_tick
    assert sum(1 for r in rec.vehicles.values() if r.exit_s is not None) > 0
    assert rec.channel.to_dict(cfg)["lost"] > 0 and rec.channel.retransmissions > 0
    kinds = build_summary(rec, wall_s=0.0, transport="inprocess")["v2x"]
    assert kinds["platoon_query"]["messages"] > 0 and kinds["platoon_assign"]["messages"] > 0
