"""ZSR's V2V bodies: broadcasts from a lane head to every vehicle before its stop line.

* ``zsr_book``: the sender books crossing its stop line at ``arrival_s`` (s) with
  ``arrival_speed_mps`` (m/s), from ``lane_in`` going ``movement``, then a_max up to the limit —
  booked in tick ``tick`` with its front ``distance_m`` (m) short of its line (the tie order).
* ``zsr_held``: the same booking, already valid (it survived its tick), told to a vehicle that
  appeared after it was made.
* ``zsr_cancel``: the sender gives up the booking it holds (it will not drive it).

On the wire each is the tuple of its fields inside the V2X envelope.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from shared.protocol import fields
from shared.protocol.bodies import Body, checked, kinds

#: a speed no vehicle of the model reaches (m/s): an arrival speed beyond it is not one
MAX_SPEED_MPS = 100.0


@dataclass(frozen=True)
class ZsrBook(Body):
    """A new booking, valid once it has survived its tick (see :mod:`.ledger`)."""

    kind: ClassVar[str] = "zsr_book"
    tick: int = checked(fields.integer)
    distance_m: float = checked(fields.at_least(0.0, 1e6))
    arrival_s: float = checked(fields.number)
    arrival_speed_mps: float = checked(fields.at_least(0.0, MAX_SPEED_MPS))
    lane_in: int = checked(fields.lane)
    movement: str = checked(fields.movement)


@dataclass(frozen=True)
class ZsrHeld(Body):
    """A valid booking, for a vehicle that was not there when it was made."""

    kind: ClassVar[str] = "zsr_held"
    arrival_s: float = checked(fields.number)
    arrival_speed_mps: float = checked(fields.at_least(0.0, MAX_SPEED_MPS))
    lane_in: int = checked(fields.lane)
    movement: str = checked(fields.movement)


@dataclass(frozen=True)
class ZsrCancel(Body):
    """The sender gives up its booking."""

    kind: ClassVar[str] = "zsr_cancel"


BODIES = kinds(ZsrBook, ZsrHeld, ZsrCancel)
