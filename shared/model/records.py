"""What is true of a vehicle at the end of a tick, and what happened to it: the records the agents
publish on the sensing channel (``shared.protocol.messages.Frame``) and the recorder keeps."""

from __future__ import annotations

from typing import NamedTuple


class VehicleRecord(NamedTuple):
    """True state of one vehicle at the end of a tick (sensing channel)."""

    vehicle_id: int
    lane_in: int
    movement: str
    s_m: float  # front-bumper arc length on its path
    speed_mps: float
    accel_mps2: float  # realised over the tick: (v' - v)/dt
    stopped_since_s: float | None  # since when it has been standing still (anywhere), None if moving


class VehicleEvent(NamedTuple):
    """Something that happened to a vehicle during a tick."""

    vehicle_id: int
    kind: str  # "enter_junction" | "exit" | V2X_DROPPED | TICK_NOTE
    t_s: float  # when, interpolated inside the tick
    detail: str  # free text, e.g. "lane_order_tie" (an RSS entry won on the last tie-break); a dropped kind
    value: float  # for "exit": the delay the agent computed for itself (s); else 0


#: Event kind: a V2X message this vehicle received and dropped (detail: the message's kind) —
#: a body that did not decode, a kind its strategy does not know, or one its strategy refused.
V2X_DROPPED = "v2x_dropped"

#: Event kind: a tick its strategy noted (detail: the note, ``Decision.tick_note``), counted per tick
#: (e.g. "off_profile": a ZSR vehicle held below its booked profile).
TICK_NOTE = "tick_note"
