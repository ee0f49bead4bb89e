"""What is true of a vehicle at the end of a tick, and what happened to it: the records the agents
publish on the sensing channel (``shared.protocol.messages.Frame``) and the recorder keeps."""

from __future__ import annotations

from typing import Final, NamedTuple

#: A :class:`VehicleRecord`'s fields as a plain tuple, in its order: what an agent builds for its
#: frame and what the frame is packed from (msgpack packs a plain tuple natively); decoding turns
#: each into a VehicleRecord.
RecordFields = tuple[int, int, str, float, float, float, float | None]


class VehicleRecord:
    """True state of one vehicle at the end of a tick (sensing channel), as a decoded frame holds it.

    A plain class compiled by mypyc, not a NamedTuple: every process that decodes a frame builds one
    per vehicle-tick, natively in a fraction of a NamedTuple's instructions, and compiled readers
    read its fields without a call. Immutable by convention; ``==`` compares every field;
    :meth:`fields` is the plain tuple it is packed as (:data:`RecordFields`).
    """

    __slots__ = ("vehicle_id", "lane_in", "movement", "s_m", "speed_mps", "accel_mps2", "stopped_since_s")

    def __init__(
        self,
        vehicle_id: int,
        lane_in: int,
        movement: str,
        s_m: float,
        speed_mps: float,
        accel_mps2: float,
        stopped_since_s: float | None,
    ) -> None:
        self.vehicle_id = vehicle_id
        self.lane_in = lane_in
        self.movement = movement
        # float(): an int given for a float is held as one, compiled or not (as mypyc holds it)
        self.s_m = float(s_m)  # front-bumper arc length on its path
        self.speed_mps = float(speed_mps)
        self.accel_mps2 = float(accel_mps2)  # realised over the tick: (v' - v)/dt
        # since when it has been standing still (anywhere), None if moving
        self.stopped_since_s = None if stopped_since_s is None else float(stopped_since_s)

    def fields(self) -> RecordFields:
        """Its fields in order, as a plain tuple: what it is packed as."""
        return (
            self.vehicle_id,
            self.lane_in,
            self.movement,
            self.s_m,
            self.speed_mps,
            self.accel_mps2,
            self.stopped_since_s,
        )

    def __eq__(self, other: object) -> bool:
        return isinstance(other, VehicleRecord) and self.fields() == other.fields()

    def __hash__(self) -> int:
        return hash(self.fields())

    def __repr__(self) -> str:
        return (
            f"VehicleRecord(vehicle_id={self.vehicle_id!r}, lane_in={self.lane_in!r}, movement={self.movement!r}, "
            f"s_m={self.s_m!r}, speed_mps={self.speed_mps!r}, accel_mps2={self.accel_mps2!r}, "
            f"stopped_since_s={self.stopped_since_s!r})"
        )


def record_fields(obj: object) -> RecordFields:
    """msgpack's ``default`` hook: a :class:`VehicleRecord` packs as its fields (the array a frame
    carries); anything else msgpack cannot pack stays refused as it refuses it without the hook
    (``OverflowError`` for an int beyond 64 bits, else ``TypeError``)."""
    if isinstance(obj, VehicleRecord):
        return obj.fields()
    if isinstance(obj, int):
        raise OverflowError("Integer value out of range")
    raise TypeError(f"can not serialize {type(obj).__name__!r} object")


class VehicleEvent(NamedTuple):
    """Something that happened to a vehicle during a tick."""

    vehicle_id: int
    kind: str  # "enter_junction" | "exit" | V2X_DROPPED | TICK_NOTE
    t_s: float  # when, interpolated inside the tick
    detail: str  # free text, e.g. "lane_order_tie" (an RSS entry won on the last tie-break); a dropped kind
    value: float  # for "exit": the delay the agent computed for itself (s); else 0


#: Event kind: a V2X message this vehicle received and dropped (detail: the message's kind) —
#: a body that did not decode, a kind its strategy does not know, or one its strategy refused.
V2X_DROPPED: Final = "v2x_dropped"

#: Event kind: a tick its strategy noted (detail: the note, ``Decision.tick_note``), counted per tick
#: (e.g. "off_profile": a ZSR vehicle held below its booked profile).
TICK_NOTE: Final = "tick_note"
