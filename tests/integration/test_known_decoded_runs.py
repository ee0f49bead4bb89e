"""An in-process run's nodes decode nothing of what another node of the run encoded: the memo
knows what it decodes to (DecodeMemo.encode). Checked on every message of whole runs of every
strategy, against decoding the bytes; and the runs are the same bit for bit as when every payload
is decoded."""

import dataclasses

import pytest
from same_run import comparable
from test_determinism import LOSSY_LATE_CHANNEL

from rowsim.inprocess import run_inprocess
from shared.config import RunConfig
from shared.protocol.messages import DecodeMemo
from shared.results.outputs import build_summary, write_outputs
from shared.strategies import REGISTRY

pytestmark = pytest.mark.integration


def _played(tmp_path, name, cfg, memo):
    rec = run_inprocess(cfg, keep_trace=True, memo=memo)
    out = tmp_path / name
    summary = build_summary(rec, wall_s=0.0, transport="inprocess")
    write_outputs(out, rec, summary)
    return out, summary, memo


@pytest.mark.parametrize("strategy", sorted(s for s in REGISTRY if not s.startswith("sumo_")))  # SUMO plays those
@pytest.mark.parametrize("channel", [False, True], ids=["ideal", "lossy-late"])
def test_known_messages_are_what_decoding_gives_and_change_nothing(tmp_path, strategy, channel):
    cfg = RunConfig(strategy=strategy, rate_veh_per_lane_h=600, duration_s=40, seed=5, max_drain_s=20, agents=2)
    if channel:
        if strategy not in ("rwa", "mcts", "aim"):
            pytest.skip("no V2X for a channel to act on, or (zsr) a channel it refuses")
        cfg = cfg.with_params(LOSSY_LATE_CHANNEL)
    cfg = cfg.validate()
    known_dir, known, memo = _played(tmp_path, "known", cfg, DecodeMemo(verify=True))
    decoded_dir, decoded, _ = _played(tmp_path, "decoded", dataclasses.replace(cfg), DecodeMemo(known=False))
    assert known["generated"] > 10 and known["safe"]["safe"]
    assert len(memo._decoded) > 0
    for name in ("vehicles.csv", "trace.csv"):
        assert (known_dir / name).read_bytes() == (decoded_dir / name).read_bytes(), name
    assert comparable(known) == comparable(decoded)
    assert known["transport_messages"] == decoded["transport_messages"]
