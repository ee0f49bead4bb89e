import numpy as np
import pytest

from shared.model.demand import generate, lane_arrivals


def test_poisson_rate_and_exponential_gaps():
    # 10 seeds × 10 h at 400 veh/h: 4000 expected per seed, sd 63; the mean over seeds has sd 20
    counts, cvs = [], []
    for seed in range(10):
        times = np.array([t for t, _ in lane_arrivals(seed, 5, 400.0, 36000.0)])
        counts.append(len(times))
        gaps = np.diff(times)
        cvs.append(gaps.std() / gaps.mean())
    assert abs(np.mean(counts) - 4000) < 4 * 20
    assert all(abs(c - 4000) < 5 * 63 for c in counts)
    assert np.mean(cvs) == pytest.approx(1.0, abs=0.03)  # exponential gaps: coefficient of variation 1


def test_movement_split_3_3_4():
    mvs = [m for seed in range(4) for _, m in lane_arrivals(seed, 3, 1000.0, 36000.0)]
    n = len(mvs)  # about 40 000: the sd of a share is below 0.0025
    share = {m: mvs.count(m) / n for m in "LRS"}
    assert share["L"] == pytest.approx(0.3, abs=0.01)
    assert share["R"] == pytest.approx(0.3, abs=0.01)
    assert share["S"] == pytest.approx(0.4, abs=0.01)


def test_same_seed_same_demand_and_lanes_independent():
    a = generate(7, 300.0, 600.0)
    assert a == generate(7, 300.0, 600.0)
    assert a != generate(8, 300.0, 600.0)
    # a longer window only adds arrivals at the end: each lane's stream does not depend on it
    longer = generate(7, 300.0, 1200.0)
    assert [x for x in longer if x.arrival_s < 600.0] == a
    # ids in order of arrival
    assert [x.vehicle_id for x in a] == list(range(len(a)))
    assert all(x.arrival_s <= y.arrival_s for x, y in zip(a, a[1:]))
    assert generate(7, 0.0, 600.0) == []
