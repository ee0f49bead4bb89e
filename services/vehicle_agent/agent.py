"""One vehicle as an agent: its own state, its own random stream, a strategy that decides for it.

The agent knows about other vehicles only through the :class:`~shared.model.perception.Perception`
built from sensing frames and the V2X messages in its inbox. It decodes every message's body by
its strategy's table (``StrategySpec.bodies``) before the strategy sees it, and encodes the bodies
the strategy sends. A message it cannot take — a body that does not decode, a kind the strategy
does not know, or one that makes ``decide`` raise — is *dropped*: logged at WARNING and reported
in the frame as a ``v2x_dropped`` event (detail: the message's kind), never a dead process.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, MutableMapping, Sequence
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Final, NamedTuple, cast

from shared.model import kinematics as kin
from shared.model.demand import STREAM_VEHICLE, stream
from shared.model.geometry import World
from shared.model.perception import Perception
from shared.model.records import TICK_NOTE, V2X_DROPPED, RecordFields, VehicleEvent
from shared.model.watched_stream import WatchedStream
from shared.protocol.bodies import Body, decode_body
from shared.protocol.fields import MessageError
from shared.protocol.messages import V2X, Encoder
from shared.protocol.statecodec import StateError, to_wire
from shared.strategies import Strategy
from shared.strategies.base import Message
from shared.strategies.step import Decision, Ego

if TYPE_CHECKING:
    import numpy as np

log = logging.getLogger("rowsim.vehicle_agent")

#: Layout of :meth:`VehicleAgent.state`; bump when a field is added or changes meaning.
AGENT_STATE_VERSION: Final = 1
#: the msgpack fixarray headers of :meth:`VehicleAgent._state_head` (9 items) and of the whole
#: state (those and the memory and the random stream's state): a constant, where ``bytes((n,))``
#: would cost a call of the type per vehicle-tick
_HEAD_ARRAY: Final = 0x90 | 9
_STATE_ARRAY: Final = bytes((0x90 | 11,))
#: what a fresh agent's memory bytes are cached for: no memory is ever this object
_NOT_PACKED: Final = object()
NO_BODIES: Final[Mapping[str, type[Body]]] = MappingProxyType({})

#: what a host may share between its agents in one tick: each message decoded once, by
#: (tick sent, sender, seq) — a delaying channel puts messages of several ticks in one inbox
DecodeCache = MutableMapping[tuple[int, int, int], Message | MessageError]


class Drop(NamedTuple):
    kind: str
    sender: int
    seq: int
    reason: str


_NO_MESSAGES: Final[tuple[Message, ...]] = ()  # an empty inbox, handed to a strategy
_NO_DROPS: Final[tuple[Drop, ...]] = ()


#: What :meth:`VehicleAgent.step` returns: ``(record, events, outbox)`` — the vehicle's record after
#: the tick as :data:`RecordFields` (None once it has left the model), its events in the tick, the
#: V2X messages it sent; a plain tuple too.
StepResult = tuple[RecordFields | None, tuple[VehicleEvent, ...], tuple[V2X, ...]]


class VehicleAgent:
    def __init__(
        self,
        vehicle_id: int,
        lane_in: int,
        movement: str,
        arrival_s: float,
        speed_mps: float,
        world: World,
        strategy: Strategy,
        seed: int,
        bodies: Mapping[str, type[Body]] = NO_BODIES,
    ):
        """``bodies``: the strategy's V2X kinds and their body classes (``StrategySpec.bodies``)."""
        self.vehicle_id = vehicle_id
        self.arrival_s = arrival_s
        self.world = world
        self.params = world.params
        self.path = world.path(lane_in, movement)
        self.strategy = strategy
        self.bodies = bodies
        #: its random stream, which notes any use (a checkpoint reads its state only after one)
        self.rng = WatchedStream(stream(seed, STREAM_VEHICLE, vehicle_id))
        self.s = 0.0
        self.v = speed_mps
        self.a = 0.0
        self.stopped_since: float | None = None
        self.memory: Any = None
        # the bytes of the parts of state() that change seldom, and what they are the bytes of
        self._memory_of: Any = _NOT_PACKED
        self._memory_wire = b""
        self._rng_of: Any = None
        self._rng_wire = b""

    def record_fields(self) -> RecordFields:
        """The fields of this vehicle's :class:`~shared.model.records.VehicleRecord` now, as a
        plain tuple (what a frame carries)."""
        path = self.path
        return (self.vehicle_id, path.lane_in, path.movement, self.s, self.v, self.a, self.stopped_since)

    def state(self) -> list:
        """Everything this agent needs to go on elsewhere, in values :mod:`shared.protocol.statecodec`
        encodes: its kinematic state, its strategy's memory and its random stream's state (a
        list, which msgpack packs natively: a checkpoint costs little per vehicle)."""
        return [*self._state_head(), self.memory, self.rng.generator.bit_generator.state]  # read, not a use

    def _state_head(self) -> list:
        """:meth:`state` but its last two fields (the memory and the random stream's state)."""
        path = self.path
        return [
            AGENT_STATE_VERSION,
            self.vehicle_id,
            path.lane_in,
            path.movement,
            self.arrival_s,
            self.s,
            self.v,
            self.a,
            self.stopped_since,
        ]

    def packed_state(self, encoder: Encoder | None = None) -> bytes:
        """:meth:`state`'s bytes, exactly as :func:`~shared.protocol.statecodec.to_wire` packs it,
        from the bytes of its parts:

        - the memory's are packed again only when the strategy handed back another memory object
          (a strategy never changes one in place: ``Strategy.decide``);
        - the random stream's state is read only after a use of the stream
          (:class:`~shared.model.watched_stream.WatchedStream`: reading it costs about 3 µs, and
          most ticks draw nothing), and packed again only when it changed;
        - the kinematic fields are packed every time: plain ints, a str, floats and None, which
          ``encoder``'s packer (a node's, kept) packs to the same bytes as ``to_wire``.

        ``tests/unit/test_packed_state.py`` checks it against ``to_wire(state())`` on every tick of
        a run of every strategy."""
        memory = self.memory
        if memory is not self._memory_of:
            self._memory_wire = to_wire(memory)
            self._memory_of = memory
        rng = self.rng
        if rng.used:
            rng.used = False
            rng_state = rng.generator.bit_generator.state
            if rng_state != self._rng_of:
                self._rng_wire = to_wire(rng_state)
                self._rng_of = rng_state
        head_fields = self._state_head()
        head = to_wire(head_fields) if encoder is None else encoder.pack(head_fields)
        # the head packs as a fixarray of its items; the whole state is that array with two more
        if head[0] != _HEAD_ARRAY:
            raise AssertionError(f"a state head of another length: {head[:1]!r}")
        return _STATE_ARRAY + head[1:] + self._memory_wire + self._rng_wire

    @classmethod
    def from_state(
        cls, state: list, world: World, strategy: Strategy, seed: int, bodies: Mapping[str, type[Body]] = NO_BODIES
    ) -> VehicleAgent:
        """The agent :meth:`state` describes, exactly; :class:`StateError` if it is not one."""
        if not isinstance(state, list) or len(state) != 11 or state[0] != AGENT_STATE_VERSION:
            raise StateError(f"not a vehicle agent state of version {AGENT_STATE_VERSION}")
        _, vid, lane, movement, arrival_s, s, v, a, stopped, memory, rng_state = state
        if type(vid) is not int or (lane, movement) not in world.paths:
            raise StateError(f"bad vehicle id, lane or movement in an agent state: {vid!r}, {lane!r}, {movement!r}")
        nums = (arrival_s, s, v, a) + (() if stopped is None else (stopped,))
        if any(type(x) is not float for x in nums):
            raise StateError(f"vehicle {vid}: kinematic state must be floats")
        agent = cls(vid, lane, movement, arrival_s, v, world, strategy, seed, bodies)
        agent.s, agent.a, agent.stopped_since = s, a, stopped
        agent.memory = memory
        if (
            not isinstance(rng_state, dict)
            or rng_state.get("bit_generator") != agent.rng.bit_generator.state["bit_generator"]
        ):
            raise StateError(f"vehicle {vid}: random stream state of another generator")
        try:
            agent.rng.bit_generator.state = rng_state
        except (TypeError, ValueError, KeyError) as exc:
            raise StateError(f"vehicle {vid}: bad random stream state: {exc}") from None
        return agent

    def read(self, inbox: Sequence[V2X], cache: DecodeCache | None = None) -> tuple[list[Message], list[Drop]]:
        """The inbox as the strategy sees it (typed bodies), and the messages that do not decode."""
        messages, drops = [], []
        for m in inbox:
            key = (m.tick, m.sender, m.seq)
            got = cache.get(key) if cache is not None else None
            if got is None:
                try:
                    got = Message(m.sender, m.seq, decode_body(m.kind, m.body, self.bodies), m.tick)
                except MessageError as exc:
                    got = exc
                if cache is not None:
                    cache[key] = got
            if isinstance(got, MessageError):
                drops.append(Drop(m.kind, m.sender, m.seq, str(got)))
            else:
                messages.append(got)
        return messages, drops

    def _stream(self) -> np.random.Generator:
        """The random stream as a strategy takes it: the gate that notes its use, typed as the
        generator it stands for (a strategy uses it only through its attributes)."""
        return cast("np.random.Generator", self.rng)

    def decide(self, ego: Ego, view: Perception, inbox: list[Message], drops: list[Drop]) -> Decision:
        """The strategy's decision; if it raises on this inbox, the messages that make it raise are
        dropped (appended to ``drops``) and it decides on the others.

        Which ones, deterministically: with the random stream put back each time, the messages are
        added one at a time in inbox order, and one whose addition makes ``decide`` raise is left
        out. With an empty inbox an exception is the strategy's own bug: it is not caught.
        """
        if not inbox:
            return self.strategy.decide(ego, view, inbox, self.memory, self._stream())
        rng_state = self.rng.bit_generator.state
        try:
            return self.strategy.decide(ego, view, inbox, self.memory, self._stream())
        except Exception:  # any failure on a message is a drop of that message
            pass
        accepted: list[Message] = []
        for m in inbox:
            self.rng.bit_generator.state = rng_state
            try:
                self.strategy.decide(ego, view, [*accepted, m], self.memory, self._stream())
            except Exception as exc:
                drops.append(Drop(m.kind, m.sender, m.seq, f"{type(exc).__name__}: {exc}"))
            else:
                accepted.append(m)
        self.rng.bit_generator.state = rng_state
        return self.strategy.decide(ego, view, accepted, self.memory, self._stream())

    def _tick_events(
        self, tick: int, drops: Sequence[Drop], decision: Decision, t_start: float, s0: float, s1: float
    ) -> list[VehicleEvent]:
        """This tick's events but its exit: the messages dropped, the strategy's tick note, the
        junction entry (with its note) if the front crossed the stop line in [s0, s1]."""
        events: list[VehicleEvent] = []
        for d in drops:
            log.warning(
                "vehicle %d drops a %s message from %d (tick %d, seq %d): %s",
                self.vehicle_id,
                d.kind,
                d.sender,
                tick - 1,
                d.seq,
                d.reason,
            )
            events.append(VehicleEvent(self.vehicle_id, V2X_DROPPED, t_start, d.kind, 0.0))
        if decision.tick_note:
            events.append(VehicleEvent(self.vehicle_id, TICK_NOTE, t_start, decision.tick_note, 0.0))
        s_entry = self.path.s_entry
        if s0 <= s_entry < s1:
            t_in = _crossing(t_start, self.params.dt_s, s0, s1, s_entry)
            events.append(VehicleEvent(self.vehicle_id, "enter_junction", t_in, decision.note, 0.0))
        return events

    def step(
        self, tick: int, t_start: float, view: Perception, inbox: Sequence[V2X], cache: DecodeCache | None = None
    ) -> StepResult:
        """Decide and move over the tick [t_start, t_start + dt]. ``cache``: decoded bodies shared
        by the agents a host steps in one tick (keyed by (sender, seq))."""
        p = self.params
        path = self.path
        dt = p.dt_s
        v_lim = path.speed_limit_mps
        ego = Ego(self.vehicle_id, path, self.s, self.v, t_start, tick)
        drops: Sequence[Drop]
        if inbox:
            messages, drops = self.read(inbox, cache)
            decision = self.decide(ego, view, messages, drops)
        else:  # what decide does with an empty inbox, without its frame (nor lists built)
            drops = _NO_DROPS
            decision = self.strategy.decide(ego, view, _NO_MESSAGES, self.memory, self._stream())
        self.memory = decision.memory
        s0, v0 = self.s, self.v
        s1, v1 = kin.tick_update(s0, v0, decision.accel_mps2, v_lim, p)
        self.s, self.v, self.a = s1, v1, (v1 - v0) / dt
        # most vehicles, most ticks: no event, and no list built for none
        events = (
            self._tick_events(tick, drops, decision, t_start, s0, s1)
            if drops or decision.tick_note or s0 <= path.s_entry < s1
            else None
        )
        outbox = (
            tuple(
                [
                    V2X(m.kind, tick, self.vehicle_id, m.receivers, seq, m.body.to_wire())
                    for seq, m in enumerate(decision.messages)
                ]
            )
            if decision.messages
            else ()
        )
        if s1 >= path.length:
            t_exit = _crossing(t_start, dt, s0, s1, path.length)
            delay = (t_exit - self.arrival_s) - path.free_flow_s  # the agent's own figure, cross-checked
            left = VehicleEvent(self.vehicle_id, "exit", t_exit, "", delay)
            return None, (*events, left) if events is not None else (left,), outbox
        if v1 <= p.stopped_speed_mps:
            if self.stopped_since is None:
                self.stopped_since = t_start + dt
        else:
            self.stopped_since = None
        happened = tuple(events) if events is not None else ()
        return (self.vehicle_id, path.lane_in, path.movement, s1, v1, self.a, self.stopped_since), happened, outbox


def _crossing(t_start: float, dt: float, s0: float, s1: float, mark: float) -> float:
    """Time inside the tick when the front passed ``mark``, by linear interpolation (s)."""
    return t_start + dt * (mark - s0) / (s1 - s0)
