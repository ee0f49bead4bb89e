"""The conflict table derived from footprints (SPEC §2), checked against hand geometry."""

from collections import Counter

import pytest

from shared.model.conflicts import SAMPLE_M, conflict_table
from shared.model.geometry import INBOUND_LANES, MOVEMENTS, outbound_lane

ROTATE = {5: 3, 3: 1, 1: 7, 7: 5}  # a quarter turn counter-clockwise: S -> E -> N -> W -> S


@pytest.fixture(scope="module")
def table(params):
    return conflict_table(params)


def unordered(table):
    return {tuple(sorted(k)): v for k, v in table.items()}


def test_counts_by_kind(table):
    pairs = unordered(table)
    kinds = Counter(c.kind for c in pairs.values())
    # every outbound lane receives one movement from each of the three other branches: 3 pairs each
    assert kinds["merge"] == 4 * 3
    merges = [k for k, c in pairs.items() if c.kind == "merge"]
    assert all(outbound_lane(*a) == outbound_lane(*b) for a, b in merges)
    # as derived with 3.5 m × 1.8 m bodies: 18 crossings, 12 merges, 4 corner contacts
    assert kinds == {"cross": 18, "merge": 12, "near": 4}


def test_table_is_symmetric_and_rotation_invariant(table):
    for (a, b), c in table.items():
        back = table[(b, a)]
        assert back.a_interval == c.b_interval and back.b_interval == c.a_interval
        ra, rb = (ROTATE[a[0]], a[1]), (ROTATE[b[0]], b[1])
        rc = table[(ra, rb)]
        assert rc.kind == c.kind
        assert rc.a_interval == pytest.approx(c.a_interval, abs=SAMPLE_M + 1e-9)
        assert rc.b_interval == pytest.approx(c.b_interval, abs=SAMPLE_M + 1e-9)


def test_pairs_that_never_meet(table):
    for lane, opposite in [(1, 5), (3, 7)]:
        assert ((lane, "S"), (opposite, "S")) not in table  # opposite straights pass side by side
        assert ((lane, "R"), (opposite, "R")) not in table
        assert ((lane, "S"), (opposite, "R")) not in table
    # a right turn and the straight from the branch to its left end on different lanes, far apart
    assert ((5, "R"), (1, "S")) not in table
    # same inbound lane is car following, not a conflict
    assert all(a[0] != b[0] for a, b in table)


def test_straight_crossing_by_hand(table):
    # N straight (x = -1.5, heading south) against E straight (y = +1.5, heading west).
    c = table[((1, "S"), (3, "S"))]
    assert c.kind == "cross"
    assert c.point_xy == pytest.approx((-1.5, 1.5), abs=1e-3)
    assert c.a_point_s == pytest.approx(197 + 1.5, abs=1e-3)  # 1.5 m into the junction from the north
    assert c.b_point_s == pytest.approx(197 + 4.5, abs=1e-3)  # 4.5 m in from the east
    # the N body (|x + 1.5| <= 0.9) meets the E lane's band 0.6 <= y <= 2.4: its front reaches
    # y = 2.4 at s = 200 - 2.4 and its rear leaves y = 0.6 at s = 200 - 0.6 + 3.5
    assert c.a_interval == pytest.approx((197.6, 202.9), abs=SAMPLE_M + 1e-9)
    # the E body meets the N band -2.4 <= x <= -0.6: front at x = -0.6, rear past x = -2.4
    assert c.b_interval == pytest.approx((200.6, 205.9), abs=SAMPLE_M + 1e-9)


def test_merge_points_are_the_lane_start(table, world):
    c = table[((1, "L"), (7, "S"))]  # both end on lane 4, to the east, y = -1.5
    assert c.kind == "merge"
    assert c.point_xy == pytest.approx((3.0, -1.5))
    assert c.a_point_s == pytest.approx(world.path(1, "L").s_exit, abs=1e-3)


def test_every_movement_conflicts_with_something(table):
    moves = {a for a, _ in table}
    assert moves == {(lane, mv) for lane in INBOUND_LANES for mv in MOVEMENTS}
