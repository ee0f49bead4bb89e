"""RWA's V2X bodies, one class per kind (all one to one; see :mod:`.strategy` for who sends what)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from shared.protocol import fields
from shared.protocol.bodies import Body, checked, kinds
from shared.strategies.rwa.areas import Area

NO_CONFLICT = -1  # the "first" of a pair that does not conflict
#: how a pair was decided, as a row_assign says (an Area value or one of the rules before the areas)
#: ("granted", "refused", "deadlock": an order re-sent after it changed, when the first assignment was lost)
HOWS = (*(a.value for a in Area), "in_junction", "committed", "none", "granted", "refused", "deadlock")


@dataclass(frozen=True)
class IntentQuery(Body):
    """A lane head asks for an intention, telling its own."""

    kind: ClassVar[str] = "intent_query"
    movement: str = checked(fields.movement)


@dataclass(frozen=True)
class IntentReply(Body):
    kind: ClassVar[str] = "intent_reply"
    movement: str = checked(fields.movement)


@dataclass(frozen=True)
class RowAssign(Body):
    """The decider's verdict on a pair: who goes first (a vehicle id or NO_CONFLICT), and how."""

    kind: ClassVar[str] = "row_assign"
    first: int = checked(fields.integer)
    how: str = checked(fields.one_of(HOWS))


@dataclass(frozen=True)
class RowRequest(Body):
    """B, mapped into A's negotiation area, asks A for the right of way."""

    kind: ClassVar[str] = "row_request"


@dataclass(frozen=True)
class RowReply(Body):
    kind: ClassVar[str] = "row_reply"
    granted: bool = checked(fields.boolean)


@dataclass(frozen=True)
class Release(Body):
    """The first of a pair has left its conflict zone."""

    kind: ClassVar[str] = "release"


@dataclass(frozen=True)
class RowOverride(Body):
    """A deadlock break: the sender goes first."""

    kind: ClassVar[str] = "row_override"


@dataclass(frozen=True)
class RowOverrideRefused(Body):
    """The receiver of an override had already entered the junction: it goes first."""

    kind: ClassVar[str] = "row_override_refused"


BODIES = kinds(IntentQuery, IntentReply, RowAssign, RowRequest, RowReply, Release, RowOverride, RowOverrideRefused)
