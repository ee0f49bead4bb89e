"""Ego, Decision and Sensed: plain classes compiled by mypyc (not NamedTuples) that keep the
NamedTuples' behaviour the rest of the code relies on: fields by name, equality of every field,
defaults, and a changed copy of an Ego."""

import random

from shared.model.geometry import World
from shared.model.params import ModelParams
from shared.model.perception import Perception, Sensed, by_id
from shared.model.records import VehicleRecord
from shared.strategies import Decision, Ego

WORLD = World(ModelParams())


def test_ego_fields_equality_and_a_changed_copy():
    path = WORLD.path(1, "S")
    ego = Ego(4, path, 120.0, 9.5, 10.0, 101)
    assert (ego.vehicle_id, ego.path, ego.s_m, ego.speed_mps, ego.t_s, ego.tick) == (4, path, 120.0, 9.5, 10.0, 101)
    assert ego == Ego(4, path, 120.0, 9.5, 10.0, 101) and ego != Ego(4, path, 120.0, 9.5, 10.0, 102)
    later = ego.replace(s_m=121.0, tick=102)
    assert later == Ego(4, path, 121.0, 9.5, 10.0, 102) and ego.s_m == 120.0  # the original unchanged
    assert "s_m=120.0" in repr(ego)


def test_decision_defaults_and_equality():
    d = Decision(-1.5)
    assert (d.accel_mps2, d.messages, d.memory, d.note, d.tick_note) == (-1.5, (), None, "", "")
    assert d == Decision(accel_mps2=-1.5) and d != Decision(-1.5, note="lane_order_tie")
    assert Decision(0).accel_mps2 == 0.0 and isinstance(Decision(0).accel_mps2, float)


def test_sensed_records_are_what_the_sensors_see():
    view = Perception([VehicleRecord(2, 3, "L", 10.0, 5.0, 0.0, None)], WORLD)
    (r,) = view.records.values()
    assert r == Sensed(2, 3, 10.0, 5.0, None, False, False) and r.s_m == 10.0 and not r.past_line
    assert r != Sensed(2, 3, 10.0, 5.0, None, False, True)


def test_records_in_any_order_give_the_same_perception():
    """A frame's records come in id order (by_id hands them back as they are); records of several
    frames, in any order, are sorted: the perception is the same either way."""
    recs = [VehicleRecord(vid, 1 + 2 * (vid % 4), "S", 20.0 + 7 * vid, 5.0, 0.0, None) for vid in range(6)]
    assert by_id(recs) is recs and by_id(recs[::-1]) == recs and by_id([]) == [] and by_id(recs[:1]) == recs[:1]
    ordered, shuffled = Perception(recs, WORLD), Perception([recs[3], recs[0], *recs[4:], *recs[1:3]], WORLD)
    assert list(ordered.records.items()) == list(shuffled.records.items())
    assert ordered.lane_heads == shuffled.lane_heads


def test_by_id_is_a_stable_sort_by_vehicle_id():
    """Merging the runs gives what sorted() gives, ties (a repeated id) in their first order, for
    runs as frames bring them (each in id order) and for any order at all."""
    rng = random.Random(4)
    for case in range(300):
        n = rng.randrange(0, 40)
        ids = [rng.randrange(0, 25) for _ in range(n)]
        if case % 2:  # a few frames' runs, each in id order, one after the other
            cuts = sorted(rng.sample(range(n + 1), min(n + 1, rng.randrange(1, 5))))
            ids = [i for a, b in zip([0, *cuts], [*cuts, n]) for i in sorted(ids[a:b])]
        recs = [VehicleRecord(vid, 3, "S", float(k), 0.0, 0.0, None) for k, vid in enumerate(ids)]  # s_m: first order
        assert [(r.vehicle_id, r.s_m) for r in by_id(recs)] == [
            (r.vehicle_id, r.s_m) for r in sorted(recs, key=lambda r: r.vehicle_id)
        ], ids
