"""The summary ``rowsim run`` prints: a V2X channel line exactly when the channel did anything."""

from __future__ import annotations

import io
from pathlib import Path

from rowsim.cli import print_summary
from rowsim.inprocess import run_inprocess
from shared.config import RunConfig
from shared.model.channel import ChannelParams
from shared.results.outputs import build_summary


def printed(channel: ChannelParams) -> str:
    cfg = RunConfig(strategy="rwa", rate_veh_per_lane_h=600, duration_s=40, seed=2, max_drain_s=60, channel=channel)
    summary = build_summary(run_inprocess(cfg))
    out = io.StringIO()
    print_summary(summary, Path("runs/x"), stream=out)
    return out.getvalue()


def test_the_channel_line_says_what_was_lost_late_and_repeated():
    text = printed(ChannelParams(v2x_loss=0.2, v2x_latency_ticks=1))
    line = next(x for x in text.splitlines() if "V2X channel" in x)
    assert "deliveries lost" in line and "late" in line and "retransmissions" in line and "load" in line


def test_no_channel_line_over_the_ideal_channel():
    assert "V2X channel" not in printed(ChannelParams())
