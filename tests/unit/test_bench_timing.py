"""The figures the speed benchmarks compute from their samples (bench/timing.py): medians, ratios,
the least-squares line and the per-vehicle growth. Timings themselves are never asserted."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))

from timing import (  # noqa: E402
    fit_line,
    growth,
    measure,
    per_vehicle_us,
    ratio,
    spread,
    us_per_vehicle_step,
    vehicle_seconds,
)


def test_spread_is_the_median_and_range_of_the_samples():
    assert spread([3.0, 1.0, 2.0]) == {"median": 2.0, "min": 1.0, "max": 3.0, "n": 3}
    assert spread([4.0, 1.0])["median"] == 2.5  # even count: the mean of the middle two
    with pytest.raises(ValueError):
        spread([])


def test_ratio_is_none_when_there_is_nothing_to_divide_by():
    assert ratio(13.2, 0.97) == round(13.2 / 0.97, 2) == 13.61
    assert ratio(1.0, 0.0) is None and ratio(None, 1.0) is None and ratio(1.0, None) is None


def test_the_fitted_line_goes_through_exact_points_and_balances_noisy_ones():
    xs = [10.0, 20.0, 40.0, 80.0]
    assert fit_line(xs, [0.5 + 0.02 * x for x in xs]) == pytest.approx((0.02, 0.5))
    # residuals +1, -1, -1, +1 about y = x: symmetric, so the line stays y = x
    assert fit_line([0.0, 1.0, 2.0, 3.0], [1.0, 0.0, 1.0, 4.0]) == pytest.approx((1.0, 0.0))
    with pytest.raises(ValueError):
        fit_line([1.0, 1.0], [2.0, 3.0])
    with pytest.raises(ValueError):
        fit_line([1.0, 2.0], [2.0])


def test_per_vehicle_cost_and_its_growth():
    assert per_vehicle_us(3.0, 60.0) == pytest.approx(50.0)  # 3 ms over 60 vehicles: 50 µs each
    assert per_vehicle_us(0.2, 0.0) is None
    # a fixed 1 ms per tick plus 20 µs per vehicle: the per-vehicle cost falls as vehicles grow
    middle, top = per_vehicle_us(1.0 + 0.02 * 50, 50), per_vehicle_us(1.0 + 0.02 * 200, 200)
    assert growth(top, middle) == round(25.0 / 40.0, 2) < 1
    # linear cost (2 µs per vehicle): the same per-vehicle cost at 100 and 200 vehicles
    assert growth(per_vehicle_us(0.002 * 200, 200), per_vehicle_us(0.002 * 100, 100)) == 1.0
    # quadratic cost (0.01 µs · n² per tick): doubling the vehicles doubles the per-vehicle cost
    assert growth(per_vehicle_us(1e-5 * 200**2, 200), per_vehicle_us(1e-5 * 100**2, 100)) == 2.0
    assert growth(None, 1.0) is None


def test_measure_returns_the_value_and_nonnegative_times():
    value, wall, cpu = measure(lambda: sum(range(1000)))
    assert value == 499500 and wall >= 0 and cpu >= 0


def test_tick_cost_rows_and_the_line_through_them():
    from bench_tick_cost import fits_of, row_of

    # a tick costs 0.1 ms + 20 µs per vehicle; runs of 100 ticks with 1, 10 and 40 vehicles each
    def run(vehicles: int, cpu_s: float) -> dict:
        return {"cpu": cpu_s, "wall": 2 * cpu_s, "ticks": 100, "vehicle_ticks": 100 * vehicles}

    cost = {1: 0.1 + 0.02 * 1, 10: 0.1 + 0.02 * 10, 40: 0.1 + 0.02 * 40}  # ms per tick
    rows = [
        row_of("rss", rate, [run(n, 100 * cost[n] / 1000 * f) for f in (1.1, 1.0, 0.9)])  # median: factor 1
        for rate, n in ((100.0, 1), (400.0, 10), (800.0, 40))
    ]
    assert [r["vehicles_per_tick"] for r in rows] == [1.0, 10.0, 40.0]
    assert [r["ms_per_tick"] for r in rows] == pytest.approx([0.12, 0.3, 0.9])
    assert rows[2]["us_per_vehicle_tick"] == pytest.approx(900.0 / 40)
    (fit,) = fits_of(rows, [100.0, 400.0, 800.0])
    assert fit["slope_us_per_vehicle"] == pytest.approx(20.0) and fit["intercept_ms"] == pytest.approx(0.1)
    assert (fit["top_rate"], fit["middle_rate"]) == (800.0, 400.0)
    assert fit["growth_top_over_middle"] == round((900.0 / 40) / (300.0 / 10), 2)


def test_vs_sumo_rows_divide_each_variant_by_both_sumo_figures():
    from bench_vs_sumo import rows_of

    same, other = [(0, 1.0, 9.0, 5.0)], [(0, 1.0, 9.5, 5.0)]
    runs = {
        ("rwa", "inprocess", 1): [
            {"wall": w, "cpu": w, "safe": True, "vehicles": same, "ticks": 10, "vehicle_s": 1000.0} for w in (6, 4, 5)
        ],
        ("rwa", "zenoh", 4): [
            {"wall": 20.0, "cpu": 30.0, "safe": True, "vehicles": other, "ticks": 10, "vehicle_s": 1000.0}
        ],
        "study": [{"call": 1.5, "binary": b, "cpu": 1.0, "drained": True, "vehicle_s": 500.0} for b in (0.9, 1.0, 1.1)],
        "baseline": [{"call": 4.0, "binary": 2.0, "cpu": 4.0, "drained": True, "vehicle_s": 500.0}],
    }
    rows, sumo = rows_of(400.0, runs)
    inproc, zenoh = rows
    assert (inproc["rowsim_wall_s"], inproc["sumo_study_s"], inproc["sumo_baseline_s"]) == (5.0, 1.0, 4.0)
    assert (inproc["ratio_to_study"], inproc["ratio_to_baseline"]) == (5.0, 1.25)
    assert (zenoh["ratio_to_study"], zenoh["ratio_to_baseline"], zenoh["agents"]) == (20.0, 5.0, 4)
    assert inproc["same_as_inprocess"] and not zenoh["same_as_inprocess"]  # a different exit is flagged
    assert sumo["study"]["call"]["median"] == 1.5 and sumo["baseline"]["drained"]
    # the same work: 5 s over 1000 vehicle-seconds (10 000 steps of 0.1 s) is 500 µs a step; SUMO's
    # 1 s over 500 vehicle-seconds, 200 µs: 2.5× per vehicle-step where the wall ratio is 5×
    assert (inproc["rowsim_vehicle_s"], inproc["sumo_vehicle_s"]) == (1000.0, 500.0)
    assert (inproc["rowsim_us_per_vehicle_step"], inproc["sumo_us_per_vehicle_step"]) == (500.0, 200.0)
    assert (inproc["ratio_per_vehicle_step"], zenoh["ratio_per_vehicle_step"]) == (2.5, 10.0)
    del runs["baseline"]
    rows, _ = rows_of(400.0, runs)
    assert rows[0]["ratio_to_baseline"] is None and rows[0]["sumo_baseline_s"] is None


def test_vehicle_seconds_count_each_vehicle_from_insertion_to_exit_or_the_end():
    # inserted at 1 s and out at 11 s: 10 s; still on the road at the end (30 s) since 25 s: 5 s;
    # never inserted: nothing
    assert vehicle_seconds([(1.0, 11.0), (25.0, None), (None, None)], end_s=30.0) == pytest.approx(15.0)
    assert vehicle_seconds([], end_s=30.0) == 0.0


def test_wall_time_per_vehicle_step():
    # 2 s of wall over 1000 vehicle-seconds = 10 000 steps of 0.1 s: 200 µs each
    assert us_per_vehicle_step(2.0, 1000.0) == pytest.approx(200.0)
    assert us_per_vehicle_step(2.0, 1000.0, dt_s=0.5) == pytest.approx(1000.0)
    assert us_per_vehicle_step(None, 1000.0) is None and us_per_vehicle_step(2.0, 0.0) is None


def test_a_processes_cpu_is_read_after_its_name_and_its_role_from_its_command_line():
    from bench_process_cpu import cpu_of_stat, role_of

    # pid (name with a space and a bracket) state ppid … utime stime (fields 14 and 15 of stat(5))
    stat = "4457 (python x) y) S 4400 4457 4457 0 -1 4194560 100 0 0 0 857 110 0 0 20 0 9 0 1 2 3"
    assert cpu_of_stat(stat, 100) == (4400, 8.57, 1.10)
    assert role_of("/v/bin/python -m services.vehicle_agent --config {} --host-id agent-3") == "agent-3"
    assert role_of("/v/bin/python -m services.clock --router tcp/127.0.0.1:1") == "clock"
    assert role_of("/v/bin/python -m services.router") == "router"
    assert role_of("sumo -c x.sumocfg") == "other"
