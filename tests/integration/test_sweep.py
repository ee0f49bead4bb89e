"""``rowsim sweep`` and ``rowsim report`` end to end, as a user calls them: a tiny grid (two
strategies, two rates, one seed, 60 s), in spawned worker processes."""

import json
import shutil
import signal
import subprocess
import sys

import pytest

from rowsim import runs_csv

pytestmark = pytest.mark.integration

GRID = ["--strategies", "rss,rwa", "--rates", "200,600", "--seeds", "1", "--duration", "60", "--max-drain", "60"]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
FIGURES = ["fig6_delay.png", "fig7_throughput.png", "v2x_cost.png", "delay_vs_messages.png"]


def rowsim(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "rowsim.cli", *args], capture_output=True, text=True, timeout=timeout)


def table_row(report: str, strategy: str, rate: float) -> list[str]:
    """The cells of the report's main-table row of (strategy, λ)."""
    section = report.split("## Delay, throughput and communication\n", 1)[1].split("\n## ", 1)[0]
    head = f"| {strategy} | {rate:g} | "
    rows = [line for line in section.splitlines() if line.startswith(head)]
    assert len(rows) == 1, rows
    return [c.strip() for c in rows[0].strip("|").split("|")]


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    res = rowsim("sweep", *GRID, "--jobs", "2", "--out", str(out))
    assert res.returncode == 0, res.stderr
    return out, res


def test_sweep_writes_every_run_and_a_csv_equal_to_their_summaries(swept):
    out, res = swept
    assert "4 runs, 0 already done, 4 to run on 2 worker processes" in res.stderr
    assert res.stderr.count(" left") + res.stderr.count(", done") == 4  # a progress line per run, with ETA
    rows = runs_csv.read(out / "runs.csv")
    assert [(r["strategy"], r["rate_veh_per_lane_h"], r["seed"]) for r in rows] == [
        ("rss", 200.0, 1),
        ("rss", 600.0, 1),
        ("rwa", 200.0, 1),
        ("rwa", 600.0, 1),
    ]
    settings = json.loads((out / "sweep.json").read_text())
    assert settings["strategies"] == ["rss", "rwa"] and settings["config"]["duration_s"] == 60.0
    for r in rows:
        folder = out / r["run_dir"]
        assert r["run_dir"] == f"{r['strategy']}/rate{r['rate_veh_per_lane_h']:g}/seed{r['seed']}"
        assert (folder / "vehicles.csv").exists() and not (folder / "trace.csv").exists()
        s = json.loads((folder / "summary.json").read_text())
        assert s["transport"] == "inprocess" and s["config"]["duration_s"] == 60.0
        for key in (
            "strategy",
            "rate_veh_per_lane_h",
            "seed",
            "generated",
            "ideal_throughput",
            "throughput",
            "throughput_ratio",
            "avg_delay_exited_s",
            "avg_delay_all_s",
            "avg_delay_all_is_lower_bound",
            "v2x_messages",
            "v2x_bytes",
            "v2x_messages_per_vehicle",
            "v2x_bytes_per_vehicle",
            "wall_s",
            "rwa_deadlock_breaks",
            "rss_lane_order_ties",
        ):
            assert r[key] == s[key], key
        assert r["safe"] is s["safe"]["safe"] is True and r["safety_violations"] == 0
        assert r["sensing_state_messages"] == s["sensing"]["state"]["messages"]
        for kind, count in s["v2x"].items():
            assert r[f"v2x.{kind}.messages"] == count["messages"]
            assert r[f"v2x.{kind}.bytes"] == count["bytes"]
            assert r[f"v2x.{kind}.messages_per_vehicle"] == count["messages"] / s["generated"]
        kinds = {c.split(".")[1] for c in r if c.startswith("v2x.")}
        assert all(r[f"v2x.{k}.messages"] == 0 for k in kinds - set(s["v2x"]))
        assert (r["v2x_messages"] > 0) == (r["strategy"] == "rwa")


def test_report_draws_the_figures_and_its_tables_agree_with_the_csv(swept, tmp_path):
    out, _ = swept
    res = rowsim("report", str(out), "--out", str(tmp_path))
    assert res.returncode == 0, res.stderr
    for name in FIGURES:
        data = (tmp_path / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 10_000, name
    report = (tmp_path / "report.md").read_text()
    rows = runs_csv.read(out / "runs.csv")
    for r in rows:  # one seed: the cell's figures are the run's own
        cells = table_row(report, r["strategy"], r["rate_veh_per_lane_h"])
        assert cells[2] == "1" and cells[8] == "1/1"
        assert cells[3] == f"{r['avg_delay_exited_s']:.1f}"
        assert cells[4].startswith(f"{r['avg_delay_all_s']:.1f}")
        assert cells[4].endswith("(lower bound)") == r["avg_delay_all_is_lower_bound"]
        assert cells[5] == f"{r['throughput']} / {r['ideal_throughput']} ({r['throughput_ratio']:.0%})"
        assert cells[6] == f"{r['v2x_messages_per_vehicle']:.1f}" and cells[7] == f"{r['v2x_bytes_per_vehicle']:.0f}"
    for strategy in ("rss", "rwa"):
        congested = [
            r["rate_veh_per_lane_h"] for r in rows if r["strategy"] == strategy and r["throughput_ratio"] < 0.95
        ]
        onset = f"{min(congested):g}" if congested else "none in the grid"
        assert f"| {strategy} | {onset} | ≈ " in report
    assert "| rwa / rss | 600 | — (rss sends none) |" in report and "mcts / rwa" not in report
    assert "UNSAFE" not in report


def test_a_finished_sweep_resumes_with_nothing_to_do_and_refuses_other_settings(swept):
    out, _ = swept
    before = {p: p.stat().st_mtime_ns for p in out.glob("*/*/*/summary.json")}
    csv_before = (out / "runs.csv").read_bytes()
    res = rowsim("sweep", *GRID, "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert "4 runs, 4 already done, 0 to run" in res.stderr
    assert {p: p.stat().st_mtime_ns for p in out.glob("*/*/*/summary.json")} == before
    assert (out / "runs.csv").read_bytes() == csv_before
    res = rowsim("sweep", *GRID[:-4], "--duration", "30", "--max-drain", "60", "--out", str(out))
    assert res.returncode == 2
    assert "duration_s is 30.0 now, 60.0 there" in res.stderr
    assert (out / "runs.csv").read_bytes() == csv_before


def test_an_unsafe_run_is_flagged_in_the_csv_and_left_out_of_the_report(swept, tmp_path):
    out, _ = swept
    # a copy of the sweep in which one run is marked as the safety checker marks a broken run
    copy = tmp_path / "sweep"
    shutil.copytree(out, copy)
    p = copy / "rwa/rate600/seed1/summary.json"
    s = json.loads(p.read_text())
    s["safe"] = {**s["safe"], "safe": False, "violations": {"overlap": 2}}
    p.write_text(json.dumps(s))
    res = rowsim("sweep", *GRID, "--out", str(copy))
    assert res.returncode == 3
    assert "UNSAFE RUNS" in res.stderr and "rwa λ=600 seed 1" in res.stderr
    flagged = {r["run_dir"]: (r["safe"], r["safety_violations"]) for r in runs_csv.read(copy / "runs.csv")}
    assert flagged["rwa/rate600/seed1"] == (False, 2) and sum(not ok for ok, _ in flagged.values()) == 1
    res = rowsim("report", str(copy))
    assert res.returncode == 0 and "UNSAFE" in res.stderr
    report = (copy / "report.md").read_text()
    assert "**UNSAFE RUNS: 1" in report and "rwa λ = 600 seed 1: 2 violations" in report
    cells = table_row(report, "rwa", 600)
    assert cells[2] == "0" and cells[3] == "—" and cells[8] == "0/1"


def test_an_interrupted_sweep_resumes_where_it_stopped(tmp_path):
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "rowsim.cli", "sweep", *GRID, "--jobs", "1", "--out", str(out)]
    proc = subprocess.Popen(
        cmd, stderr=subprocess.PIPE, text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)
    )
    try:
        for line in proc.stderr:  # interrupt once the first run is in, as Ctrl-C would
            if line.strip().startswith("[1/4]"):
                proc.send_signal(signal.SIGINT)
                break
        rest = proc.stderr.read()
        assert proc.wait(timeout=60) == 130, rest
    finally:
        if proc.poll() is None:
            proc.kill()
    assert "interrupted" in rest
    finished = {p.parent.relative_to(out).as_posix() for p in out.glob("*/*/*/summary.json")}
    assert 1 <= len(finished) < 4
    assert [r["run_dir"] for r in runs_csv.read(out / "runs.csv")] == sorted(finished)
    res = rowsim("sweep", *GRID, "--jobs", "1", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert f"4 runs, {len(finished)} already done, {4 - len(finished)} to run" in res.stderr
    assert len(runs_csv.read(out / "runs.csv")) == 4 and not list(out.glob("*/*/*.partial"))
