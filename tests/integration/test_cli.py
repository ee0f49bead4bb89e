"""``rowsim run`` as a user calls it."""

import csv
import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.integration

SUMMARY_KEYS = {
    "strategy",
    "rate_veh_per_lane_h",
    "seed",
    "duration_s",
    "generated",
    "ideal_throughput",
    "throughput",
    "avg_delay_exited_s",
    "avg_delay_all_s",
    "safe",
    "v2x",
    "sensing",
    "v2x_messages_per_vehicle",
    "v2x_bytes_per_vehicle",
    "wall_s",
}


def rowsim(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "rowsim.cli", *args], capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--rate", "-5"], "rate_veh_per_lane_h must be a number in [0, 3600]"),
        (["--strategy", "teleport"], "unknown strategy"),
        (["--agents", "0"], "agents must be an integer in [1, 64]"),
        (["--duration", "0"], "duration_s must be a number in (0, 86400] s"),
        (["--param", "vehicle_length_m=-1"], "vehicle_length_m must be a number in [1, 20] m"),
        (["--param", "warp=1"], "--param takes NAME=VALUE"),
    ],
)
def test_bad_arguments_exit_2_with_a_clear_message(tmp_path, args, message):
    res = rowsim("run", "--out", str(tmp_path / "x"), *args)
    assert res.returncode == 2
    assert message in res.stderr
    assert not (tmp_path / "x").exists()


def test_run_over_zenoh_writes_the_documented_files(tmp_path):
    out = tmp_path / "run"
    res = rowsim(
        "run",
        "--strategy",
        "rss",
        "--rate",
        "300",
        "--duration",
        "60",
        "--seed",
        "5",
        "--agents",
        "2",
        "--out",
        str(out),
        "--quiet",
    )
    assert res.returncode == 0, res.stderr
    assert "throughput / ideal" in res.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert summary["transport"] == "zenoh" and summary["agents"] == 2
    assert summary["safe"]["safe"] is True
    assert summary["sensing"]["state"]["messages"] > 0
    with open(out / "vehicles.csv") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == [
        "vehicle_id",
        "lane_in",
        "movement",
        "arrival_s",
        "insert_s",
        "exit_s",
        "path_length_m",
        "free_flow_s",
        "delay_s",
    ]
    assert len(rows) == summary["generated"]
    assert {r["lane_in"] for r in rows} <= {"1", "3", "5", "7"} and {r["movement"] for r in rows} <= {"S", "L", "R"}
    for r in rows:
        if r["exit_s"]:
            delay = float(r["exit_s"]) - float(r["arrival_s"]) - float(r["free_flow_s"])
            assert float(r["delay_s"]) == pytest.approx(delay, abs=1e-5)
            assert float(r["delay_s"]) >= -1e-6
    with open(out / "trace.csv") as f:
        header = next(csv.reader(f))
    assert header == ["t_s", "vehicle_id", "x_m", "y_m", "heading_rad", "speed_mps", "accel_mps2"]
