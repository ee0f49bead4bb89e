"""AIM's V2I bodies: a vehicle and the intersection manager (``base.MANAGER_ID``), one to one.

* ``aim_request`` (vehicle → manager): cross my stop line at ``arrival_s`` (s) with
  ``arrival_speed_mps`` (m/s), coming from ``lane_in`` going ``movement``, then a_max up to the limit.
* ``aim_confirm`` (manager → vehicle): booked; echoes the reservation's arrival time and speed.
* ``aim_reject`` (manager → vehicle): not booked, and why (a ``manager.Reason`` value).
* ``aim_done`` (vehicle → manager): ``exit`` (its rear has left the junction: release) or
  ``cancel`` (it will not drive the reservation it holds or may hold: release).

On the wire each is the tuple of its fields inside the V2X envelope (a request is ~40 bytes).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from shared.protocol import fields
from shared.protocol.bodies import Body, checked, kinds
from shared.strategies.reservations import Reason

#: a speed no vehicle of the model reaches (m/s): an arrival speed beyond it is not one
MAX_SPEED_MPS = 100.0
REJECT_REASONS = tuple(r.value for r in Reason if r is not Reason.CONFIRMED)
DONE_EXIT, DONE_CANCEL = "exit", "cancel"


@dataclass(frozen=True)
class AimRequest(Body):
    """A reservation request: the arrival at the stop line the vehicle will really drive."""

    kind: ClassVar[str] = "aim_request"
    arrival_s: float = checked(fields.number)
    arrival_speed_mps: float = checked(fields.at_least(0.0, MAX_SPEED_MPS))
    lane_in: int = checked(fields.lane)
    movement: str = checked(fields.movement)


@dataclass(frozen=True)
class AimConfirm(Body):
    """The request was booked: the reservation's arrival time (s) and speed (m/s)."""

    kind: ClassVar[str] = "aim_confirm"
    arrival_s: float = checked(fields.number)
    arrival_speed_mps: float = checked(fields.at_least(0.0, MAX_SPEED_MPS))


@dataclass(frozen=True)
class AimReject(Body):
    """The request was not booked, and why."""

    kind: ClassVar[str] = "aim_reject"
    reason: str = checked(fields.one_of(REJECT_REASONS))


@dataclass(frozen=True)
class AimDone(Body):
    """Release whatever the sender holds: it has left the junction (``exit``) or gives it up (``cancel``)."""

    kind: ClassVar[str] = "aim_done"
    why: str = checked(fields.one_of((DONE_EXIT, DONE_CANCEL)))


BODIES = kinds(AimRequest, AimConfirm, AimReject, AimDone)
