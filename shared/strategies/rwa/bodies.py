"""RWA's V2X bodies, one class per kind (all one to one; see :mod:`.strategy` for who sends what)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Final

from shared.protocol import fields
from shared.protocol.bodies import Body, checked, kinds
from shared.protocol.fields import MessageError
from shared.strategies.rwa.areas import Area

NO_CONFLICT: Final = -1  # the "first" of a pair that does not conflict (Final: compiled code reads it as a constant)
#: how a pair was decided, as a row_assign says (an Area value or one of the rules before the areas)
#: ("granted", "refused", "deadlock": an order re-sent after it changed, when the first assignment was lost)
#: ("platoon": the sender yields to the receiver as a member of a platoon whose vehicle ahead goes
#: first; "platoon_override": the sender took first over such a member by breaking a deadlock)
HOWS = (
    *(a.value for a in Area),
    *("in_junction", "committed", "none", "granted", "refused", "deadlock", "platoon", "platoon_override"),
)
MAX_MEMBERS = 15  # a platoon's members behind its head, at most (rwa_platoon_max is at most 16)


def _members(x: object, what: str) -> tuple[int, ...]:
    got: tuple[int, ...] = fields.array_of(fields.vehicle_id)(x, what)
    if len(got) > MAX_MEMBERS or len(set(got)) != len(got):
        raise MessageError(f"{what} must be at most {MAX_MEMBERS} distinct vehicle ids, got {fields.show(x)}")
    return got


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


@dataclass(frozen=True)
class PlatoonQuery(IntentQuery):
    """An intent query from the head of a platoon: also its members behind it, in lane order."""

    kind: ClassVar[str] = "platoon_query"
    members: tuple[int, ...] = checked(_members)


@dataclass(frozen=True)
class PlatoonReply(IntentReply):
    """An intent reply from the head of a platoon: also its members behind it, in lane order."""

    kind: ClassVar[str] = "platoon_reply"
    members: tuple[int, ...] = checked(_members)


@dataclass(frozen=True)
class PlatoonInvite(Body):
    """A lane head asks a close follower of its lane for its intention, to form a platoon."""

    kind: ClassVar[str] = "platoon_invite"
    movement: str = checked(fields.movement)


@dataclass(frozen=True)
class PlatoonJoin(Body):
    """A follower's answer to an invitation: its intention."""

    kind: ClassVar[str] = "platoon_join"
    movement: str = checked(fields.movement)


@dataclass(frozen=True)
class PlatoonAssign(Body):
    """The order the sender holds with the receiver, a member of a platoon it learned of from the
    platoon's head, and the sender's intention (the member never exchanged intentions with it)."""

    kind: ClassVar[str] = "platoon_assign"
    movement: str = checked(fields.movement)
    first: int = checked(fields.integer)
    how: str = checked(fields.one_of(HOWS))


@dataclass(frozen=True)
class PlatoonCheck(Body):
    """A lane head asks a partner it has not heard from for the order it holds with it, if any."""

    kind: ClassVar[str] = "platoon_check"


BODIES = kinds(
    *(IntentQuery, IntentReply, RowAssign, RowRequest, RowReply, Release, RowOverride, RowOverrideRefused),
    *(PlatoonQuery, PlatoonReply, PlatoonInvite, PlatoonJoin, PlatoonAssign, PlatoonCheck),
)
