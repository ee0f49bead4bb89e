import math

import numpy as np
import pytest

from shared.model.geometry import (
    INBOUND_LANES,
    MOVEMENTS,
    Path,
    _divergence,
    footprint_corners,
    outbound_lane,
    overlapping_samples,
    rectangle_pair_overlaps,
    rectangles_overlap,
)
from shared.model.params import ModelParams


def test_outbound_lanes_follow_spec_numbering():
    # right-hand traffic: from N (lane 1, heading south) straight to S (6), left to E (4), right to W (8)
    assert [outbound_lane(1, m) for m in "SLR"] == [6, 4, 8]
    assert [outbound_lane(3, m) for m in "SLR"] == [8, 6, 2]
    assert [outbound_lane(5, m) for m in "SLR"] == [2, 8, 4]
    assert [outbound_lane(7, m) for m in "SLR"] == [4, 2, 6]


@pytest.mark.parametrize("lane", INBOUND_LANES)
def test_path_lengths(world, lane):
    # 197 m inbound (spawn at 200, junction edge at 3), junction piece, 97 m outbound to the exit at 100
    assert world.path(lane, "S").length == pytest.approx(197 + 6 + 97)
    assert world.path(lane, "L").length == pytest.approx(197 + math.pi / 2 * 4.5 + 97)
    assert world.path(lane, "R").length == pytest.approx(197 + math.pi / 2 * 1.5 + 97)


def test_spawn_and_exit_points(world):
    # lane 1 comes from the north on x = -1.5 heading south; a left turn leaves east on y = -1.5
    p = world.path(1, "L")
    x, y, h = p.pose([0.0, p.s_entry, p.s_exit, p.length])
    assert (x[0], y[0]) == pytest.approx((-1.5, 200.0))
    assert h[0] == pytest.approx(-math.pi / 2)
    assert (x[1], y[1]) == pytest.approx((-1.5, 3.0))
    assert (x[2], y[2]) == pytest.approx((3.0, -1.5))
    assert (x[3], y[3], h[3]) == pytest.approx((100.0, -1.5, 0.0))
    # from W (lane 7, y = -1.5 heading east) a right turn goes south on x = -1.5
    q = world.path(7, "R")
    x, y, h = q.pose([q.s_exit, q.length])
    assert (x[0], y[0]) == pytest.approx((-1.5, -3.0))
    assert (x[1], y[1], h[1]) == pytest.approx((-1.5, -100.0, -math.pi / 2))


@pytest.mark.parametrize("lane", INBOUND_LANES)
@pytest.mark.parametrize("mv", MOVEMENTS)
def test_paths_are_continuous_unit_speed_curves(world, lane, mv):
    p = world.path(lane, mv)
    s = np.arange(-5, p.length + 5, 0.01)
    x, y, h = p.pose(s)
    step = np.hypot(np.diff(x), np.diff(y))
    # arc length parametrisation: each 1 cm step moves at most 1 cm, and nearly exactly on straights
    assert step.max() <= 0.01 + 1e-9
    assert step.min() > 0.01 * 0.999
    # heading turns by at most a quarter turn, smoothly
    turn = np.diff(np.unwrap(h))
    assert abs(np.unwrap(h)[-1] - np.unwrap(h)[0]) == pytest.approx({"S": 0, "L": math.pi / 2, "R": math.pi / 2}[mv])
    assert np.abs(turn).max() < 0.01 / 1.5 + 1e-9


@pytest.mark.parametrize("lane", INBOUND_LANES)
@pytest.mark.parametrize("mv", MOVEMENTS)
def test_scalar_pose_matches_vectorised(world, lane, mv):
    p = world.path(lane, mv)
    s = np.linspace(-3, p.length + 3, 997)
    x, y, h = p.pose(s)
    for i in range(0, len(s), 7):
        assert p.pose_at(float(s[i])) == pytest.approx((x[i], y[i], h[i]), abs=1e-9)


def test_footprint_is_centred_behind_the_front(world):
    p = world.path(5, "S")  # heading north on x = +1.5
    x, y, h = p.body_pose([100.0])
    corners = footprint_corners(x, y, h, 3.5, 1.8)[0]
    assert sorted({round(c, 6) for c in corners[:, 1]}) == [-100.0 - 3.5 + 0.0, -100.0]
    assert sorted({round(c, 6) for c in corners[:, 0]}) == [0.6, 2.4]


def test_rectangle_overlap():
    a = footprint_corners([0.0], [0.0], [0.0], 3.5, 1.8)
    near = footprint_corners([3.4], [0.0], [0.0], 3.5, 1.8)
    touching = footprint_corners([3.5], [0.0], [0.0], 3.5, 1.8)
    rotated = footprint_corners([2.5], [1.2], [math.pi / 4], 3.5, 1.8)
    # rotated by 45° off a's corner: bounding boxes overlap, the bodies are separated along b's axis
    corner_gap = footprint_corners([1.75 + 1.4], [0.9 + 1.4], [math.pi / 4], 3.5, 1.8)
    corner_hit = footprint_corners([1.75 + 1.1], [0.9 + 1.1], [math.pi / 4], 3.5, 1.8)
    assert rectangles_overlap(a, near)[0]
    assert not rectangles_overlap(a, touching)[0]
    assert rectangles_overlap(a, rotated)[0]
    assert not rectangles_overlap(a, corner_gap)[0]
    assert rectangles_overlap(a, corner_hit)[0]


@pytest.mark.parametrize("margin", [0.0, 1e-6])
def test_scalar_pair_test_agrees_with_the_array_test_bit_for_bit(margin):
    # the safety checker's plain-float test must decide every pair as the array test does, also
    # at the edge: bodies touching end to end or side by side, then moved by steps of the margin's
    # order (1e-7 m), at headings that make the projections round
    rng = np.random.default_rng(7)
    n = 4000
    x = rng.uniform(-50.0, 50.0, n)
    y = rng.uniform(-50.0, 50.0, n)
    h = rng.choice([0.0, math.pi / 2, math.pi, -math.pi / 2, math.pi / 4], n) + rng.choice([0.0, 1e-9, -1e-9], n)
    dist = rng.choice([3.5, 1.8, 3.0, 4.0], n) + rng.integers(-20, 21, n) * 1e-7
    hb = h + rng.choice([0.0, 0.0, math.pi / 2, rng.uniform(-math.pi, math.pi)], n)
    a = footprint_corners(x, y, h, 3.5, 1.8)
    b = footprint_corners(x + dist * np.cos(h), y + dist * np.sin(h), hb, 3.5, 1.8)
    expected = rectangles_overlap(a, b, margin=margin).tolist()
    got = [rectangle_pair_overlaps(ra, rb, margin=margin) for ra, rb in zip(a.tolist(), b.tolist())]
    assert got == expected
    assert 0 < sum(expected) < n  # both answers occur


def test_junction_occupancy_straight(world):
    lo, hi = world.junction_occupancy(5, "S")
    assert lo == pytest.approx(197.0)
    assert hi == pytest.approx(197.0 + 6.0 + 3.5, abs=0.02)  # rear leaves the far edge


def _divergence_by_every_pair(ahead, behind, step_m=0.05):
    """The rule ``_divergence`` keeps: every candidate pair tested, the last overlapping sample."""
    L = ahead.params.vehicle_length_m
    sa = np.arange(ahead.s_entry, ahead.s_exit + 2 * L, step_m)
    sb = np.arange(behind.s_entry - L, behind.s_exit + 2 * L, step_m)
    i, _ = overlapping_samples(ahead, sa, behind, sb)
    return float(sa[i].max() + step_m) if len(i) else ahead.s_entry


@pytest.mark.parametrize(
    "changes",
    [
        {},
        {"vehicle_length_m": 5.0, "vehicle_width_m": 2.0},
        {"left_turn_radius_m": 9.0, "right_turn_radius_m": 6.0},
        {"lane_width_m": 4.0, "junction_half_m": 8.0, "vehicle_length_m": 1.5},
    ],
)
def test_divergence_searched_from_the_far_end_is_every_pair_s(changes):
    """The search from the far end finds, bit for bit, the sample testing every pair does, for
    every lane and pair of movements (its chunks of 512 pairs cut through rows)."""
    params = ModelParams(**changes)
    paths = {(lane, mv): Path(lane, mv, params) for lane in INBOUND_LANES for mv in MOVEMENTS}
    for lane in INBOUND_LANES:
        for a in MOVEMENTS:
            for b in MOVEMENTS:
                if a != b:
                    ahead, behind = paths[(lane, a)], paths[(lane, b)]
                    assert _divergence(ahead, behind) == _divergence_by_every_pair(ahead, behind)


def test_scalar_corners_are_the_array_corners():
    """corners_at gives footprint_corners' corners, bit for bit, at the poses along every path."""
    from shared.model.geometry import World, corners_at

    world = World(ModelParams())
    for path in world.paths.values():
        poses = [path.pose_at(s - 1.75) for s in np.linspace(0.0, path.length, 701).tolist()]
        x, y, h = (np.array(c) for c in zip(*poses))
        array = footprint_corners(x, y, h, 3.5, 1.8).tolist()
        assert [[list(c) for c in corners_at(*pose, 3.5, 1.8)] for pose in poses] == array


def _pose_by_params(path, s):
    """Path.pose_at as written before it kept its parameters in native fields: every one read
    from the ModelParams, the branch's rotation and quarter turns from the tables, each call."""
    from shared.model.geometry import _BRANCH_OF_INBOUND, _ROT

    p = path.params
    half_lane = p.lane_width_m / 2
    jh = p.junction_half_m
    r = path._radius
    if s <= path.s_entry:
        x, y, h = half_lane, -p.spawn_distance_m + s, 0.5 * math.pi
    elif s >= path.s_exit:
        w = s - path.s_exit
        if path.movement == "S":
            x, y, h = half_lane, jh + w, 0.5 * math.pi
        elif path.movement == "L":
            x, y, h = half_lane - r - w, -jh + r, math.pi
        else:
            x, y, h = half_lane + r + w, -jh + r, 0.0
    else:
        u = s - path.s_entry
        if path.movement == "S":
            x, y, h = half_lane, -jh + u, 0.5 * math.pi
        elif path.movement == "L":
            th = u / r
            x, y, h = half_lane - r + r * math.cos(th), -jh + r * math.sin(th), 0.5 * math.pi + th
        else:
            th = u / r
            x, y, h = half_lane + r - r * math.cos(th), -jh + r * math.sin(th), 0.5 * math.pi - th
    k = _BRANCH_OF_INBOUND[path.lane_in]
    c, sn = _ROT[k]
    return c * x - sn * y, sn * x + c * y, (h + k * 0.5 * math.pi + math.pi) % (2 * math.pi) - math.pi


def test_scalar_pose_is_the_formula_of_the_parameters_bit_for_bit():
    """pose_at, with its parameters read once into native fields, gives the very floats of the
    formula that reads them from the ModelParams at every call (before, on and past every edge),
    and so do the outbound coordinates."""
    from shared.model.geometry import World

    other = ModelParams(junction_half_m=7.3, lane_width_m=3.3, right_turn_radius_m=1.65, left_turn_radius_m=8.95)
    for params in (ModelParams(), other):
        world = World(params)
        for path in world.paths.values():
            edges = [path.s_entry, path.s_exit, 0.0, path.length]
            for s in np.linspace(-5.0, path.length + 5.0, 1501).tolist() + edges:
                assert path.pose_at(s) == _pose_by_params(path, s)
                assert path.outbound_coordinate(s) == params.junction_half_m + (s - path.s_exit)
                assert path.s_at_outbound_coordinate(s) == path.s_exit + (s - params.junction_half_m)


def test_world_lane_tables_are_its_paths_and_facts():
    """World.lane_paths, lane_occupancy and lane_divergence hold what paths, junction_occupancy
    and divergence give, for every lane and movement (pairs)."""
    from shared.model.geometry import World

    world = World(ModelParams())
    for lane in INBOUND_LANES:
        assert list(world.lane_paths[lane]) == list(MOVEMENTS)
        for mv in MOVEMENTS:
            assert world.lane_paths[lane][mv] is world.paths[(lane, mv)]
            assert world.lane_occupancy[lane][mv] == world.junction_occupancy(lane, mv)
            for ahead in MOVEMENTS:
                assert world.lane_divergence[lane][mv][ahead] == world.divergence(lane, ahead, mv)


def test_a_worlds_paths_carry_its_facts():
    """Each path of a World holds its junction span and its divergences from the vehicles ahead
    (read by car following without a lookup), as the World's methods give them; a path built on
    its own has none yet."""
    from shared.model.geometry import Path, World

    world = World(ModelParams())
    for (lane, mv), path in world.paths.items():
        assert path.junction_span == world.junction_occupancy(lane, mv)
        assert path.divergence_from == {ahead: world.divergence(lane, ahead, mv) for ahead in MOVEMENTS}
    alone = Path(1, "S", ModelParams())
    assert alone.divergence_from == {} and alone.junction_span == (0.0, 0.0)
