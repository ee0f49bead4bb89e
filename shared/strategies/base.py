"""What a strategy is: a pure decision over a vehicle's own state, its perception and its inbox."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any, NamedTuple, Protocol

import numpy as np

from shared.model.perception import Perception
from shared.protocol.bodies import Body
from shared.strategies.step import Decision, Ego, Outgoing

#: The vehicle id an intersection manager sends and receives V2X messages under (no vehicle has a
#: negative id): a strategy with a manager (``StrategySpec.manager``) addresses it by this id.
MANAGER_ID = -1


class Message(NamedTuple):
    """A V2X message addressed to this vehicle, as a strategy sees it: its body already decoded by
    the strategy's table of bodies (``StrategySpec.bodies``). A message whose body did not decode,
    or of a kind the strategy does not know, never reaches the strategy (the agent drops it)."""

    sender: int
    seq: int  # the sender's sequence number in its tick
    body: Body
    #: the tick it was sent in (a delaying channel delivers it later than the next tick); -1: not told
    sent_tick: int = -1

    @property
    def kind(self) -> str:
        return self.body.kind


class Strategy(Protocol):
    name: str

    def decide(
        self, ego: Ego, view: Perception, inbox: Sequence[Message], memory: Any, rng: np.random.Generator
    ) -> Decision:
        """The acceleration (m/s²) for this tick and the V2X messages to send.

        ``inbox`` holds the V2X messages addressed to this vehicle during the previous tick, in a
        total order (sender, sequence), with typed bodies; ``rng`` is the vehicle's own seeded
        stream. No I/O, no clock, no other randomness.

        A message that makes no sense to the strategy (e.g. from a vehicle it never exchanged
        intentions with) may raise — preferably :class:`~shared.protocol.fields.MessageError`:
        the agent then drops that message, counted and logged, and decides again without it
        (:meth:`services.vehicle_agent.agent.VehicleAgent.step`); so ``decide`` must not change
        ``memory`` in place and must draw from ``rng`` only as a function of its inputs. An
        exception with an empty inbox is a bug of the strategy and ends the process.
        """


class ManagerStep(NamedTuple):
    """What an intersection manager does in one tick: the messages it sends, and the kinds of the
    messages of its inbox it could not take (each dropped and counted, as a vehicle's)."""

    messages: tuple[Outgoing, ...]
    dropped: tuple[str, ...] = ()


class Manager(Protocol):
    """The infrastructure side of a strategy (AIM's intersection manager): pure logic fed, once a
    tick, with the V2X messages addressed to :data:`MANAGER_ID`; hosted by a service of its own
    (``services/intersection_manager``), never by a vehicle's agent."""

    def serve(self, tick: int, t_s: float, inbox: Sequence[Message]) -> ManagerStep:
        """The replies to ``inbox`` (the messages of tick ``tick`` − 1, typed bodies, in (sender,
        sequence) order), served at ``t_s`` = the start of tick ``tick`` (s). Deterministic; it
        must not raise on any inbox (a message it cannot take is reported in ``dropped``)."""
        ...


class FollowsChannelDelay:
    """Mixin of a strategy's parameter dataclass with a ``channel_delay_ticks`` field (ticks): -1
    means "the run's channel's largest delay", set by :meth:`for_channel` (``RunConfig.params``)."""

    channel_delay_ticks: int

    def for_channel(self, max_delay_ticks: int) -> Any:
        """Itself with ``channel_delay_ticks`` = ``max_delay_ticks`` (ticks) if it was left to follow
        the channel (-1); as it is otherwise."""
        if self.channel_delay_ticks >= 0:
            return self
        return dataclasses.replace(self, channel_delay_ticks=max_delay_ticks)  # type: ignore[type-var]
