"""What a strategy is handed and hands back every tick: :class:`Ego`, and a :class:`Decision`
with the :class:`Outgoing` transmissions it asks for.

Every vehicle-tick builds one of each, so they are plain classes compiled by mypyc (setup.py):
built in about a tenth of a NamedTuple's instructions from compiled code (a NamedTuple is built by
``tuple.__new__``, which parses its arguments and allocates two tuples on the way), and their
fields read as native attributes. They are immutable by convention: nothing assigns to a field
after ``__init__``; :meth:`Ego.replace` gives a changed copy. ``==`` compares every field, as
the NamedTuples they were did.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from shared.model.geometry import Path
from shared.protocol.bodies import RETRANSMISSION_SUFFIX, Body


class Ego:
    """A vehicle's knowledge of itself at the start of a tick."""

    __slots__ = ("vehicle_id", "path", "s_m", "speed_mps", "t_s", "tick")

    def __init__(self, vehicle_id: int, path: Path, s_m: float, speed_mps: float, t_s: float, tick: int) -> None:
        self.vehicle_id = vehicle_id
        self.path = path
        self.s_m = s_m  # front bumper's arc length along its path (m)
        self.speed_mps = speed_mps
        self.t_s = t_s  # start of the tick (s)
        self.tick = tick

    def _fields(self) -> tuple[int, Path, float, float, float, int]:
        return (self.vehicle_id, self.path, self.s_m, self.speed_mps, self.t_s, self.tick)

    def replace(
        self,
        *,
        s_m: float | None = None,
        speed_mps: float | None = None,
        t_s: float | None = None,
        tick: int | None = None,
    ) -> Ego:
        """A copy with the given fields changed (the same vehicle on the same path)."""
        return Ego(
            self.vehicle_id,
            self.path,
            self.s_m if s_m is None else s_m,
            self.speed_mps if speed_mps is None else speed_mps,
            self.t_s if t_s is None else t_s,
            self.tick if tick is None else tick,
        )

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Ego) and self._fields() == other._fields()

    def __hash__(self) -> int:
        return hash(self._fields())

    def __repr__(self) -> str:
        return (
            f"Ego(vehicle_id={self.vehicle_id!r}, path={self.path!r}, s_m={self.s_m!r}, "
            f"speed_mps={self.speed_mps!r}, t_s={self.t_s!r}, tick={self.tick!r})"
        )


class Outgoing(NamedTuple):
    """A V2X transmission a strategy asks for; the agent stamps sender, tick and sequence and
    encodes the body (``body.to_wire()``). ``retransmission``: it repeats an earlier message (sent
    and counted under the body's kind with ``.retx``: :data:`~shared.protocol.bodies.RETRANSMISSION_SUFFIX`)."""

    receivers: tuple[int, ...]
    body: Body
    retransmission: bool = False

    @property
    def kind(self) -> str:
        """The kind on the wire."""
        return self.body.kind + RETRANSMISSION_SUFFIX if self.retransmission else self.body.kind


class Decision:
    """A strategy's answer for one tick: the acceleration to hold over it, and what to send."""

    __slots__ = ("accel_mps2", "messages", "memory", "note", "tick_note")

    def __init__(
        self,
        accel_mps2: float,
        messages: tuple[Outgoing, ...] = (),
        memory: Any = None,
        note: str = "",
        tick_note: str = "",
    ) -> None:
        # float(): an int given for a float is held as one, compiled or not (as mypyc holds it)
        self.accel_mps2 = float(accel_mps2)  # m/s², held over the tick
        self.messages = messages  # the V2X transmissions to make during the tick
        #: handed back to the strategy at the next tick; it goes into the agent's checkpoints, so it
        #: must be built from plain values and types registered with shared.protocol.statecodec.register;
        #: never changed in place (a changed memory is a new object: the checkpoint re-packs it by identity)
        self.memory = memory
        self.note = note  # recorded on the vehicle's junction-entry event (e.g. a tie-break)
        self.tick_note = tick_note  # counted for this tick (a TICK_NOTE event; e.g. ZSR's "off_profile")

    def _fields(self) -> tuple[float, tuple[Outgoing, ...], Any, str, str]:
        return (self.accel_mps2, self.messages, self.memory, self.note, self.tick_note)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Decision) and self._fields() == other._fields()

    def __hash__(self) -> int:
        return hash(self._fields())

    def __repr__(self) -> str:
        return (
            f"Decision(accel_mps2={self.accel_mps2!r}, messages={self.messages!r}, memory={self.memory!r}, "
            f"note={self.note!r}, tick_note={self.tick_note!r})"
        )
