"""runs.csv and the report's tables over hand-made runs: exact round trip, unsafe runs left out,
onsets, and communication ratios for whichever strategies a sweep holds."""

import pytest

from rowsim import runs_csv, tables
from rowsim.report import write_report


def summary(strategy, rate, seed, *, delay=10.0, ratio=1.0, msgs=None, safe=True, ideal=100):
    """A summary.json as build_summary writes it, with the figures given."""
    msgs = msgs or {}
    generated = 120
    throughput = round(ratio * ideal)
    v2x = {k: {"messages": n, "bytes": 30 * n, "receivers": n} for k, n in msgs.items()}
    total = sum(msgs.values())
    return {
        "strategy": strategy,
        "rate_veh_per_lane_h": float(rate),
        "seed": seed,
        "duration_s": 1200.0,
        "generated": generated,
        "ideal_throughput": ideal,
        "throughput": throughput,
        "throughput_ratio": throughput / ideal,
        "avg_delay_exited_s": delay,
        "avg_delay_all_s": None if delay is None else delay * 1.5,
        "avg_delay_all_is_lower_bound": False,
        "exited_total": generated,
        "drained": True,
        "end_s": 1300.1,
        "safe": {
            "safe": safe,
            "ticks_checked": 13001,
            "violations": {} if safe else {"overlap": 3, "gap": 1},
            "first_violations": [],
        },
        "rss_lane_order_ties": 0,
        "rwa_deadlock_breaks": 2 if strategy == "rwa" else 0,
        "v2x": v2x,
        "v2x_messages": total,
        "v2x_bytes": 30 * total,
        "v2x_messages_per_vehicle": total / generated,
        "v2x_bytes_per_vehicle": 30 * total / generated,
        "sensing": {"state": {"messages": 5000, "bytes": 160000}},
        "transport_messages": {},
        "malformed_messages": 0,
        "checks": {"ok": True},
        "agents": 1,
        "transport": "inprocess",
        "wall_s": 3.25,
        "config": {"max_drain_s": 1800.0},
    }


def rows_of(*summaries):
    return [runs_csv.flatten(s, f"{s['strategy']}/rate{s['rate_veh_per_lane_h']:g}/seed{s['seed']}") for s in summaries]


def test_runs_csv_reads_back_every_value_exactly(tmp_path):
    rows = rows_of(
        summary("rss", 200, 1, delay=1 / 3),
        summary("rwa", 200, 1, msgs={"intent_query": 7, "release": 3}),
        summary("rwa", 200, 2, delay=None, msgs={"intent_query": 5}, safe=False),
    )
    runs_csv.write(tmp_path / "runs.csv", rows)
    back = runs_csv.read(tmp_path / "runs.csv")
    assert back == runs_csv.with_all_kinds(rows)
    assert back[0]["avg_delay_exited_s"] == 1 / 3 and back[2]["avg_delay_exited_s"] is None
    assert back[0]["v2x.release.messages"] == 0 and back[1]["v2x.release.messages_per_vehicle"] == 3 / 120
    assert back[2]["safe"] is False and back[2]["safety_violations"] == 4


def test_a_runs_csv_written_before_a_column_existed_reads_with_its_old_value(tmp_path):
    rows = rows_of(summary("rwa", 200, 1, msgs={"intent_query": 7}))
    runs_csv.write(tmp_path / "runs.csv", rows)
    lines = (tmp_path / "runs.csv").read_text().splitlines()
    header = lines[0].split(",")
    gone = [header.index(c) for c in ("zsr_off_profile_ticks", "v2x_retransmissions")]  # newer columns
    old = [",".join(x for i, x in enumerate(line.split(",")) if i not in gone) for line in lines]
    (tmp_path / "runs.csv").write_text("\n".join(old) + "\n")
    back = runs_csv.read(tmp_path / "runs.csv")
    assert back[0]["zsr_off_profile_ticks"] == 0 and back[0]["v2x_retransmissions"] == 0
    assert back[0]["v2x.intent_query.messages"] == 7


def test_a_runs_csv_of_another_shape_is_refused(tmp_path):
    (tmp_path / "runs.csv").write_text("a,b\n1,2\n")
    with pytest.raises(runs_csv.RunsCsvError, match="unexpected header"):
        runs_csv.read(tmp_path / "runs.csv")


def test_unsafe_runs_are_never_averaged_in():
    cs = tables.cells(
        rows_of(
            summary("rwa", 400, 1, delay=10.0),
            summary("rwa", 400, 2, delay=20.0),
            summary("rwa", 400, 3, delay=1000.0, ratio=0.1, safe=False),
        )
    )
    (c,) = cs
    assert len(c.runs) == 3 and [r["seed"] for r in c.unsafe_runs] == [3]
    assert c.delay_exited_s.mean == 15.0 and c.delay_exited_s.sd == pytest.approx(50**0.5)
    assert c.throughput_ratio.mean == 1.0
    assert "| rwa | 400 | 2 | 15.0 ± 7.1 | 22.5 ± 10.6 | 100 / 100 (100%) |" in tables.main_table(cs)
    assert tables.unsafe_lines(cs) == ["- rwa λ = 400 seed 3: 4 violations (`rwa/rate400/seed3/summary.json`)"]


def test_onset_is_the_smallest_rate_below_95_percent_of_ideal():
    cs = tables.cells(
        rows_of(
            summary("rss", 200, 1, ratio=0.95),
            summary("rss", 300, 1, ratio=0.94),
            summary("rss", 400, 1, ratio=0.96),
            summary("rwa", 200, 1, ratio=1.0),
            summary("rwa", 300, 1, ratio=0.99),
        )
    )
    assert tables.onsets(cs) == {"rss": 300.0, "rwa": None}


def test_communication_ratios_only_for_pairs_the_sweep_holds():
    rwa = summary("rwa", 600, 1, delay=40.0, msgs={"intent_query": 240})
    mcts = summary("mcts", 600, 1, delay=20.0, msgs={"state_share": 960})
    rss = summary("rss", 600, 1, delay=200.0)
    rs = {(r.numerator, r.denominator): r for r in tables.comm_ratios(tables.cells(rows_of(rwa, mcts, rss)))}
    assert rs[("mcts", "rwa")].messages == 4.0 and rs[("mcts", "rwa")].bytes == 4.0
    assert rs[("mcts", "rwa")].delay_exited == 0.5
    assert rs[("rwa", "rss")].messages is None and rs[("rwa", "rss")].delay_exited == 0.2
    assert tables.comm_ratios(tables.cells(rows_of(rwa))) == []
    assert [(r.numerator, r.denominator) for r in tables.comm_ratios(tables.cells(rows_of(rwa, mcts)))] == [
        ("mcts", "rwa")
    ]


def test_report_of_any_subset_of_strategies(tmp_path):
    rows = rows_of(
        *(
            summary(
                "rwa",
                rate,
                seed,
                delay=rate / 40 + seed,
                ratio=1.0 if rate < 500 else 0.8,
                msgs={"intent_query": rate // 10},
            )
            for rate in (200, 600)
            for seed in (1, 2)
        )
    )
    runs_csv.write(tmp_path / "runs.csv", rows)
    written = write_report(tmp_path)
    assert sorted(p.name for p in written.files) == sorted(
        ["fig6_delay.png", "fig7_throughput.png", "v2x_cost.png", "delay_vs_messages.png", "report.md"]
    )
    assert written.unsafe == 0
    report = (tmp_path / "report.md").read_text()
    assert "| rwa | 600 | 2 | 16.5 ± 0.7 |" in report
    assert "| rwa | 600 | ≈ 400 |" in report
    assert "None: the sweep does not hold both strategies" in report and "UNSAFE" not in report


def test_delay_above_the_floor_is_each_strategy_less_the_reference_at_the_same_rate(tmp_path):
    floor = [{**summary("overpass", 400, k, delay=d), "reference": True} for k, d in ((1, 3.0), (2, 5.0))]
    rwa = [summary("rwa", 400, k, delay=d) for k, d in ((1, 10.0), (2, 12.0))]
    lonely = summary("rwa", 500, 1, delay=20.0)  # no floor at this λ: no row
    cs = tables.cells(rows_of(*floor, *rwa, lonely))
    assert [c.reference for c in cs] == [False, False, True]  # rwa 400, rwa 500, overpass 400
    table = tables.floor_table(cs)
    # exited: mean 11 − mean 4 = 7; all arrived (1.5 × delay in these summaries): 16.5 − 6 = 10.5
    assert table.splitlines()[2:] == ["| rwa | 400 | 7.00 | 10.50 |"]
    assert tables.floor_table(tables.cells(rows_of(*rwa))) is None
    # paired by seed: a third floor seed that rwa was not run on leaves the figures as they are
    more = [*floor, {**summary("overpass", 400, 3, delay=100.0), "reference": True}]
    assert tables.floor_table(tables.cells(rows_of(*more, *rwa))).splitlines()[2:] == ["| rwa | 400 | 7.00 | 10.50 |"]
    runs_csv.write(tmp_path / "runs.csv", rows_of(*floor, *rwa))
    assert [r["reference"] for r in runs_csv.read(tmp_path / "runs.csv")] == [True, True, None, None]


def test_a_runs_csv_from_before_the_reference_column_reads_and_reports_with_a_newer_one(tmp_path):
    old, new = tmp_path / "paper", tmp_path / "baselines"
    old.mkdir()
    new.mkdir()
    rows = rows_of(summary("rwa", 400, 1, delay=10.0), summary("rwa", 400, 2, delay=12.0))
    runs_csv.write(old / "runs.csv", rows)
    # as the issue-6 sweep wrote it: the same columns without "reference"
    lines = (old / "runs.csv").read_text().splitlines()
    at = lines[0].split(",").index("reference")
    (old / "runs.csv").write_text(
        "\n".join(",".join(x for i, x in enumerate(ln.split(",")) if i != at) for ln in lines)
    )
    assert [r["reference"] for r in runs_csv.read(old / "runs.csv")] == [False, False]
    runs_csv.write(new / "runs.csv", rows_of({**summary("overpass", 400, 1, delay=4.0), "reference": True}))
    written = write_report([old, new], tmp_path / "all")
    report = (tmp_path / "all" / "report.md").read_text()
    # the floor has seed 1 only, so rwa's seed 1 alone is compared: exited 10 − 4; all arrived 15 − 6
    assert "| rwa | 400 | 6.00 | 9.00 |" in report
    assert written.unsafe == 0
    runs_csv.write(new / "runs.csv", rows_of(summary("rwa", 400, 2)))
    with pytest.raises(Exception, match="in two sweeps"):
        write_report([old, new], tmp_path / "all")


def with_channel(s: dict, loss: float, latency: int, *, lost: int, retx: int = 0) -> dict:
    """A summary of a run on a channel: its parameters in the configuration, its counts."""
    receivers = 200
    return {
        **s,
        "config": {**s["config"], "model": {"v2x_loss": loss, "v2x_latency_ticks": latency}},
        "v2x_channel": {
            "receivers": receivers,
            "delivered": receivers - lost,
            "lost": lost,
            "delayed": (receivers - lost) if latency else 0,
            "loss_rate": lost / receivers,
            "load_mean_share": 0.001,
            "load_peak_share": 0.01,
        },
        "v2x_retransmissions": retx,
        "v2x_retransmissions_per_vehicle": retx / s["generated"],
    }


def channel_rows():
    return rows_of(
        *(
            with_channel(
                summary(
                    "rwa",
                    800,
                    seed,
                    delay=10 + 100 * loss + 5 * latency + seed,
                    msgs={"row_request": 60, "row_request.retx": 12},
                ),
                loss,
                latency,
                lost=int(200 * loss),
                retx=12,
            )
            for loss in (0.0, 0.1, 0.3)
            for latency in (0, 2)
            for seed in (1, 2)
        )
    )


def test_channel_columns_and_retransmission_kinds_read_back_exactly(tmp_path):
    rows = channel_rows()
    runs_csv.write(tmp_path / "runs.csv", rows)
    back = runs_csv.read(tmp_path / "runs.csv")
    assert back == runs_csv.with_all_kinds(rows)
    assert runs_csv.kinds(back) == ["row_request", "row_request.retx"]
    assert back[-1]["v2x_loss"] == 0.3 and back[-1]["v2x_latency_ticks"] == 2 and back[-1]["v2x_lost"] == 60
    assert back[0]["v2x.row_request.retx.messages"] == 12 and back[0]["v2x_retransmissions_per_vehicle"] == 0.1


def test_a_runs_csv_from_before_the_channel_reads_as_the_ideal_channel(tmp_path):
    runs_csv.write(tmp_path / "runs.csv", rows_of(summary("rwa", 400, 1)))
    lines = (tmp_path / "runs.csv").read_text().splitlines()
    header = lines[0].split(",")
    keep = [
        i
        for i, c in enumerate(header)
        if not (
            c.startswith("v2x_") and c[4:] not in ("messages", "bytes", "messages_per_vehicle", "bytes_per_vehicle")
        )
    ]
    (tmp_path / "runs.csv").write_text("\n".join(",".join(ln.split(",")[i] for i in keep) for ln in lines) + "\n")
    assert "v2x_loss" not in (tmp_path / "runs.csv").read_text()
    (row,) = runs_csv.read(tmp_path / "runs.csv")
    assert row["v2x_loss"] == 0.0 and row["v2x_latency_ticks"] == 0 and row["v2x_retransmissions"] == 0
    assert row["v2x_delivered"] is None and row["v2x_messages"] == 0


def test_report_draws_the_channel_axes_and_keeps_the_main_section_to_one_channel(tmp_path):
    runs_csv.write(tmp_path / "runs.csv", channel_rows())
    written = write_report(tmp_path)
    names = {p.name for p in written.files}
    assert {"channel_vs_loss.png", "channel_vs_latency.png"} <= names
    report = (tmp_path / "report.md").read_text()
    assert "every section but the last is of the ideal channel (2 runs)" in report
    # the main table: the ideal channel's two seeds only (delays 11 and 12), not all twelve runs
    assert "| rwa | 800 | 2 | 11.5 ± 0.7 |" in report
    section = report.split("## The V2X channel")[1]
    # loss 0.3, latency 2: delays 10 + 30 + 10 + seed → 51.5 ± 0.7; 60 of 200 pairs lost; 0.1 retransmissions/veh
    want = "| rwa | 800 | 0.3 | 2 | 2 (0) | 51.50 ± 0.71 | 77.25 ± 1.06 | 1.000 ± 0.000 | 0.60 ± 0.00 | 0.10 ± 0.00 |"
    assert want + " 0.300 ± 0.000 | 0.100 ± 0.000 | 1.000 ± 0.000 |" in section  # load: 0.1 % mean, 1 % peak
