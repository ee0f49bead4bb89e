"""VehicleRecord, a plain compiled class (not a NamedTuple): what a decoded frame holds, one per
vehicle-tick in every process that decodes it. It must compare, pack and decode as the record it
stands for, whether compiled or run as Python."""

from typing import Any

import msgpack
import pytest

from shared.model.records import VehicleRecord, record_fields
from shared.protocol.messages import Encoder, Frame, decode, encode, packb, same_message


def _record(**kw) -> VehicleRecord:
    fields: dict[str, Any] = dict(
        vehicle_id=7, lane_in=3, movement="L", s_m=12.5, speed_mps=9.8, accel_mps2=-2.0, stopped_since_s=None
    )
    fields.update(kw)
    return VehicleRecord(**fields)


def test_fields_are_its_values_in_order_and_it_packs_as_them():
    r = _record(stopped_since_s=4.5)
    assert r.fields() == (7, 3, "L", 12.5, 9.8, -2.0, 4.5)
    assert packb(r) == msgpack.packb((7, 3, "L", 12.5, 9.8, -2.0, 4.5), use_bin_type=True)
    assert Encoder().pack([r, r]) == packb([r.fields(), r.fields()])


def test_equality_and_hash_compare_every_field():
    assert _record() == _record() and hash(_record()) == hash(_record())
    for change in (
        dict(vehicle_id=8),
        dict(lane_in=1),
        dict(movement="S"),
        dict(s_m=12.0),
        dict(speed_mps=0.0),
        dict(accel_mps2=0.0),
        dict(stopped_since_s=1.0),
    ):
        assert _record(**change) != _record(), change
    assert _record() != _record().fields()  # a record is not the tuple of its fields


def test_an_int_given_for_a_float_is_held_as_a_float():
    """As the compiled class holds it, so does the Python one: the same packed bytes either way."""
    r = _record(s_m=12, speed_mps=0, accel_mps2=-1, stopped_since_s=3)
    assert [type(x) for x in r.fields()[3:]] == [float, float, float, float]
    assert r == _record(s_m=12.0, speed_mps=0.0, accel_mps2=-1.0, stopped_since_s=3.0)


def test_repr_names_every_field():
    assert repr(_record()) == (
        "VehicleRecord(vehicle_id=7, lane_in=3, movement='L', s_m=12.5, speed_mps=9.8, accel_mps2=-2.0, "
        "stopped_since_s=None)"
    )


def test_the_pack_hook_refuses_what_msgpack_refuses_without_it():
    with pytest.raises(OverflowError):
        record_fields(2**70)
    with pytest.raises(TypeError, match="set"):
        record_fields({1, 2})
    with pytest.raises(TypeError):
        packb(object())


def test_a_frame_of_records_round_trips_to_equal_records_of_exact_types():
    frame = Frame(3, "agent-0", (_record(), _record(vehicle_id=9, stopped_since_s=2.0)), (), 0)
    got = decode(encode(frame))
    assert got == frame and same_message(got, frame)
    assert all(type(r) is VehicleRecord for r in got.records)
    assert not same_message(got, frame._replace(records=(_record(), _record(vehicle_id=9, stopped_since_s=-2.0))))
