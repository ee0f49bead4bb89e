"""MCTS's V2X bodies: ``state_share`` (a vehicle to the planner) and ``plan`` (the planner to all)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, NamedTuple

from shared.protocol import fields
from shared.protocol.bodies import Body, checked, kinds


class Slot(NamedTuple):
    vehicle_id: int
    lane_in: int
    movement: str
    entry_s: float  # planned junction entry time (s)


#: a speed no vehicle of the model reaches (m/s): a state share beyond it is not one
MAX_SPEED_MPS = 100.0


@dataclass(frozen=True)
class StateShare(Body):
    """A vehicle's state and intention at the start of a planning round, for the planner."""

    kind: ClassVar[str] = "state_share"
    round_tick: int = checked(fields.integer)
    lane_in: int = checked(fields.lane)
    movement: str = checked(fields.movement)
    s_m: float = checked(fields.number)
    speed_mps: float = checked(fields.at_least(0.0, MAX_SPEED_MPS))


@dataclass(frozen=True)
class PlanBody(Body):
    """A round's plan: the passing order, each vehicle with its planned entry time."""

    kind: ClassVar[str] = "plan"
    round_tick: int = checked(fields.integer)
    slots: tuple[Slot, ...] = checked(
        fields.array_of(fields.structure(Slot, fields.vehicle_id, fields.lane, fields.movement, fields.number))
    )

    def to_wire(self) -> tuple:
        return (self.round_tick, tuple(tuple(s) for s in self.slots))


BODIES = kinds(StateShare, PlanBody)
