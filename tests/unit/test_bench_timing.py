"""The figures the speed benchmarks compute from their samples (bench/timing.py): medians, ratios,
the least-squares line and the per-vehicle growth. Timings themselves are never asserted."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))

from timing import fit_line, growth, measure, per_vehicle_us, ratio, spread  # noqa: E402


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
