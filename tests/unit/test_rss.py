"""RSS decisions on hand-built scenes (SPEC §6.1)."""

import pytest

from shared.model.perception import Perception
from shared.model.records import VehicleRecord as R
from shared.strategies import Ego
from shared.strategies.rss.params import RssParams
from shared.strategies.rss.strategy import RssStrategy, priority_vehicle

ORDER = (3, 7, 1, 5)


def ego_of(world, rec, t=10.0):
    return Ego(rec.vehicle_id, world.path(rec.lane_in, rec.movement), rec.s_m, rec.speed_mps, t, 100)


def test_closer_vehicle_has_priority_and_is_released(world):
    near = R(1, 5, "S", 187.0, 10.0, 0.0, None)  # 10 m from the line
    far = R(2, 3, "S", 173.0, 10.0, 0.0, None)  # 24 m: a comfortable stop (25 m) no longer fits
    view = Perception([near, far], world)
    assert priority_vehicle(view, ORDER) == (1, False)
    rss = RssStrategy(world, RssParams())
    assert rss.decide(ego_of(world, near), view, (), None).accel_mps2 > 0  # free to go
    a_far = rss.decide(ego_of(world, far), view, (), None).accel_mps2
    assert a_far == pytest.approx(-2.0, abs=0.3)  # must keep able to stop: brakes comfortably


def test_stopped_first_beats_closer_and_committed_beats_all(world):
    waiting = R(1, 5, "L", 196.9, 0.0, 0.0, 4.0)
    later = R(2, 3, "R", 196.95, 0.0, 0.0, 6.0)
    assert priority_vehicle(Perception([waiting, later], world), ORDER)[0] == 1
    # a vehicle that cannot stop any more (10 m/s, 5 m from the line: needs 8.3 m) goes first
    committed = R(3, 7, "S", 192.0, 10.0, 0.0, None)
    view = Perception([waiting, later, committed], world)
    assert view.lane_heads[7].committed
    assert priority_vehicle(view, ORDER)[0] == 3


def test_exact_tie_is_settled_by_lane_order_and_reported(world):
    a = R(1, 5, "S", 196.9, 0.0, 0.0, 4.0)
    b = R(2, 3, "S", 196.9, 0.0, 0.0, 4.0)
    view = Perception([a, b], world)
    assert priority_vehicle(view, ORDER) == (2, True)  # lane 3 before lane 5
    d = RssStrategy(world, RssParams()).decide(ego_of(world, b), view, (), None)
    assert d.note == "lane_order_tie" and d.accel_mps2 > 0


def test_no_entry_while_another_body_is_in_the_junction(world):
    inside = R(1, 1, "S", 201.0, 10.0, 0.0, None)  # 4 m past its line
    waiting = R(2, 3, "S", 197.0, 0.0, 0.0, 3.0)  # standing on its line
    view = Perception([inside, waiting], world)
    assert view.junction_occupants == (1,)
    assert RssStrategy(world, RssParams()).decide(ego_of(world, waiting), view, (), None).accel_mps2 <= 0.0


def test_vehicles_outside_the_control_zone_take_no_part(world):
    far = R(1, 5, "S", 50.0, 10.0, 0.0, None)  # 147 m from the line: outside the 100 m zone
    view = Perception([far], world)
    assert not view.lane_heads[5].in_control_zone
    assert priority_vehicle(view, ORDER) == (None, False)


def test_priority_vehicle_is_the_first_of_the_heads_sorted_by_priority_key(world):
    """The one-pass search gives what sorting the control zone's heads by ``priority_key`` gives,
    ties included, on random scenes built to have exact ties (shared distances and stop times)."""
    import random

    from shared.strategies.rss.strategy import priority_key

    rng = random.Random(16)
    line = world.path(3, "S").s_entry  # m: every inbound path reaches its line at the same s
    ties = 0
    for _ in range(400):
        records = []
        for vid, lane in enumerate(ORDER, start=1):
            if rng.random() < 0.25:
                continue
            s = line - rng.choice([0.1, 0.3, 2.0, 5.0, 40.0, 150.0, rng.uniform(0.0, 150.0)])
            speed = rng.choice([0.0, 0.0, 3.0, 12.0])
            since = rng.choice([None, 4.0, 6.0]) if speed == 0.0 else None
            records.append(R(vid, lane, rng.choice("SLR"), s, speed, 0.0, since))
        view = Perception(records, world)
        for window in (0.5, 0.2):
            heads = sorted(
                (h for h in view.lane_heads.values() if h.in_control_zone),
                key=lambda h: priority_key(h, ORDER, window),
            )
            expected = (
                (
                    heads[0].vehicle_id,
                    len(heads) > 1
                    and priority_key(heads[0], ORDER, window)[:3] == priority_key(heads[1], ORDER, window)[:3],
                )
                if heads
                else (None, False)
            )
            got = priority_vehicle(view, ORDER, window)
            assert got == expected
            ties += got[1]
    assert ties > 20  # the scenes do have exact ties
