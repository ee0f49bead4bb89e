"""What a node believes of a run's traffic: who may send what, and the protocol violations.

Every key names the process that published it (:mod:`shared.protocol.topics`): ``frame/<P>``,
``v2x/<P>/<kind>/<sender>``, ``ckpt/<P>``; the control channels (``tick``, ``info``, ``end``,
``takeover``) are the clock's. Every consumer (agent hosts, the intersection manager, the clock,
the recorder) passes what it receives through one :class:`Acceptance`, which applies these rules
(issue 17):

- the key and the payload agree: the channel carries its message type, a V2X key names the
  message's kind and sender, a checkpoint's key its sender;
- a part of process X of tick t (its frame, its vehicles' V2X messages) is accepted from the
  publisher P only if P is X or the clock's ``Takeover`` of tick t named P the adopter of X;
- a V2X message of tick t is accepted only from a sender among the vehicles its publisher holds
  at t: those of the frames of tick t-1 of its own part and of the parts it adopted at t-1 or t
  (a frame of t-1 holds the vehicles the clock spawned in t-1); the intersection manager's only
  sender is its own id;
- ticks come in turn: ``Tick k`` only right after ``Tick k-1``; a second, *different* ``Tick k``
  contradicts the lockstep;
- a frame is accepted only for a part its ``Tick`` lists; a second, *different* frame of a part
  and tick contradicts the lockstep (an identical copy is harmless: a takeover redoes a part bit
  for bit), and so does a second, different V2X message of one (tick, sender, sequence);
- nothing is accepted for a tick more than ``future_ticks`` beyond the last ``Tick`` seen.

A message that breaks a rule is a *protocol violation*: counted by kind, logged, and never
handed to the node. What cannot be decided yet (nodes never rely on arrival order: a frame may
come before its ``Tick``, an adopter's frame before the ``Takeover``, a V2X message before the
frames that say who holds its sender) is held and handed over once it is accepted; what is still
held of a tick when its node forgets it (:meth:`Acceptance.forget_before`) is a violation. Without the
router's access control a forged copy under a real process's key cannot be told from the true
one: the first is believed, and the contradiction is what reveals the forgery (``contradicted``
lists those ticks; the nodes do not step on them, and a run with any violation fails).
"""

from __future__ import annotations

import logging
from collections import Counter, defaultdict
from typing import Any, Final

from shared.protocol.messages import V2X, Checkpoint, End, Frame, Message, RunInfo, Takeover, Tick
from shared.protocol.topics import CKPT, END, FRAME, INFO, MANAGER_HOST, TAKEOVER, TICK, Key, Topics, parse
from shared.protocol.topics import V2X as V2X_CHANNEL

#: The name the control channels' publisher goes by (its Zenoh user, see docs/architecture.md).
CLOCK: Final = "clock"
#: Ticks beyond the last ``Tick`` seen from which a frame or V2X message may honestly arrive
#: early at a process of the lockstep (Zenoh gives no order across publishers, but the clock
#: cannot get a tick ahead of a process that has not sent its frame: one tick is the most);
#: anything later is from the future.
FUTURE_TICKS: Final = 20
#: The same for a passive watcher (the recorder), which the lockstep does not wait for: over Zenoh
#: its ``Tick`` messages were seen 21 ticks behind the frames (a 120 s run, 2 busy cores).
WATCHER_FUTURE_TICKS: Final = 1_000

KEY_MISMATCH: Final = "key_mismatch"  # the key's channel, publisher, kind or sender disagree with the payload
UNAUTHORIZED: Final = "unauthorized"  # a part of X published by a process neither X nor its adopter
UNHOSTED_SENDER: Final = "unhosted_sender"  # a V2X sender its publisher does not host at that tick
UNLISTED_FRAME: Final = "unlisted_frame"  # a frame of a part the tick does not list
CONTRADICTING_FRAME: Final = "contradicting_frame"  # a part's second, different frame of a tick
CONTRADICTING_V2X: Final = "contradicting_v2x"  # a second, different message of one (tick, sender, seq)
TICK_OUT_OF_TURN: Final = "tick_out_of_turn"  # a Tick that is not the next one
CONTRADICTING_TICK: Final = "contradicting_tick"  # a second, different Tick of a number
FUTURE_TICK: Final = "future_tick"  # a frame or V2X message of a tick far beyond the last Tick
HELD_OVERFLOW: Final = "held_overflow"  # more messages waiting to be judged than MAX_HELD (a flood)
LATE: Final = "late"  # a new frame or V2X message of a tick its node has closed (more than was reported)

_CHANNEL_TYPES: Final[dict[str, type]] = {
    TICK: Tick,
    INFO: RunInfo,
    END: End,
    TAKEOVER: Takeover,
    FRAME: Frame,
    V2X_CHANNEL: V2X,
    CKPT: Checkpoint,
}
#: Messages a node holds at most while they wait to be judged (an honest run holds a few, briefly:
#: those that arrive before the Tick, frame or Takeover that decides them); beyond, a violation.
MAX_HELD = 100_000
_LOGGED_PER_KIND: Final = 10  # violations logged in full per kind; then one in every 1000
#: Keys a node keeps read back (:func:`~shared.protocol.topics.parse`): a run's keys recur every
#: tick (``frame/<P>``, ``tick``, a vehicle's ``v2x/<P>/<kind>/<id>``); past this many distinct
#: ones (vehicles come and go; or a flood of forged keys) the memo starts again, never larger.
KEY_MEMO = 4096
#: the most ticks :meth:`Acceptance.forget_before` forgets one by one, by key; beyond, it scans
_FORGET_BY_KEY: Final = 64


class Violations:
    """Protocol violations seen by one node, by kind, with the first few described."""

    def __init__(self, log: logging.Logger):
        self.log = log
        self.by_kind: Counter[str] = Counter()
        self.first: list[str] = []
        self._total = 0  # counted as they are added: read for every relay in-process (parts.RelayMemo)

    @property
    def total(self) -> int:
        return self._total

    def add(self, kind: str, what: str) -> None:
        self._total += 1
        self.by_kind[kind] += 1
        n = self.by_kind[kind]
        if len(self.first) < 20:
            self.first.append(f"{kind}: {what}")
        if n <= _LOGGED_PER_KIND or n % 1000 == 0:
            self.log.error("protocol violation (%s, #%d of its kind): %s", kind, n, what)

    def to_dict(self, extra: Counter[str] | None = None) -> dict:
        by_kind = self.by_kind + (extra or Counter())
        return {"total": sum(by_kind.values()), "by_kind": dict(sorted(by_kind.items())), "first": list(self.first)}

    def describe(self) -> str:
        """One line naming them: ``3 protocol violations (contradicting_frame: 1, ...); first: ...``."""
        kinds = ", ".join(f"{k}: {n}" for k, n in sorted(self.by_kind.items()))
        return f"{self.total} protocol violation(s) ({kinds}); first: {self.first[0] if self.first else '-'}"


class _Held:
    """Frames and V2X messages of one tick not decided yet, each with its publisher and payload."""

    __slots__ = ("frames", "v2x")

    def __init__(self) -> None:
        self.frames: list[tuple[str, Frame, bytes]] = []
        self.v2x: list[tuple[str, V2X, bytes]] = []


class Acceptance:
    """The acceptance rules of one node (see the module's docstring), over a window of ticks.

    :meth:`admit` takes each delivery and returns what is now accepted, in order, with each one's
    payload: nothing (a duplicate, a violation, or something held), the message, and held ones it
    made acceptable.
    ``manager_id``: the intersection manager's V2X sender id. ``future_ticks``: see
    :data:`FUTURE_TICKS` (the clock, which knows the current tick, uses 0).
    """

    def __init__(self, topics: Topics, log: logging.Logger, manager_id: int, future_ticks: int = FUTURE_TICKS):
        self.topics = topics
        self.manager_id = manager_id
        self.future_ticks = future_ticks
        self.violations = Violations(log)
        self.duplicates = 0  # identical copies (takeovers redo parts bit for bit)
        self.last_tick = 0  # the last Tick accepted
        self.floor = 1  # ticks below it are forgotten: what arrives for them is ignored
        #: ticks with two different frames of one part, or two different Ticks
        self.contradicted: set[int] = set()
        self._ticks: dict[int, tuple[Tick, bytes]] = {}
        self._adopters: dict[int, dict[str, set[str]]] = defaultdict(lambda: defaultdict(set))  # t -> part -> P
        self._frames: dict[int, dict[str, tuple[Frame, bytes]]] = defaultdict(dict)
        self._senders: dict[int, dict[str, frozenset[int]]] = {}  # tick -> part -> vehicle ids of its frame
        self._v2x: dict[int, dict[tuple[int, int], bytes]] = defaultdict(dict)
        self._held: dict[int, _Held] = defaultdict(_Held)
        self._closed: set[int] = set()
        self._n_held = 0
        self._keys: dict[str, Key] = {}  # topic -> parse(topic), for the keys that parse (KEY_MEMO)

    # --- what arrives -------------------------------------------------------------------------
    def admit(self, topic: str, msg: Message, payload: bytes) -> list[tuple[Message, bytes]]:
        """What this delivery makes accepted, in order, each with its payload (see the class docstring)."""
        publisher = self.publisher(topic, msg)
        if publisher is None:
            return []
        if isinstance(msg, Tick):
            return self._tick(msg, payload)
        if isinstance(msg, Takeover):
            self.adopt(msg.tick, msg.host, msg.adopter)
            return [(msg, payload), *self._retry(msg.tick), *self._retry(msg.tick + 1)]
        if isinstance(msg, Frame):
            return self._offer_frame(publisher, msg, payload)
        if isinstance(msg, V2X):
            return self._offer_v2x(publisher, msg, payload)
        return [(msg, payload)]

    def publisher(self, topic: str, msg: Message) -> str | None:
        """The process the key names, if the key and the payload agree; else None (a violation)."""
        key = self._keys.get(topic)
        if key is None:
            key = parse(topic)
            if key is not None:
                if len(self._keys) >= KEY_MEMO:
                    self._keys.clear()
                self._keys[topic] = key
        expected = _CHANNEL_TYPES.get(key.channel) if key is not None else None
        why = None
        if key is None or key.run_id != self.topics.run_id or expected is None:
            why = "not a key of this run's layout"
        elif not isinstance(msg, expected):
            why = f"a {type(msg).__name__} on the {key.channel} channel"
        elif key.channel in (TICK, INFO, END, TAKEOVER):
            why = "a control key with more chunks" if key.rest else None
        elif key.channel in (FRAME, CKPT):
            if not key.rest or "/" in key.rest:
                why = "no single publisher chunk"
            elif isinstance(msg, Checkpoint) and msg.sender != key.rest:
                why = f"a checkpoint of sender {msg.sender!r} under {key.rest!r}"
        else:
            chunks = key.rest.split("/")
            assert isinstance(msg, V2X)
            if len(chunks) != 3 or not chunks[0] or chunks[1:] != [msg.kind, str(msg.sender)]:
                why = f"a {msg.kind} message of sender {msg.sender}"
        if why is not None:
            self.violations.add(KEY_MISMATCH, f"{why} on {topic}")
            return None
        assert key is not None
        return CLOCK if key.channel in (TICK, INFO, END, TAKEOVER) else key.rest.split("/", 1)[0]

    def sent_tick(self, tick: Tick, payload: bytes) -> None:
        """The clock's own ``Tick`` (it does not receive it)."""
        self._tick(tick, payload)

    def adopt(self, tick: int, part: str, adopter: str) -> None:
        """A takeover: ``adopter`` may publish ``part`` of ``tick`` (the clock calls it for its own).
        Of a tick already forgotten it changes nothing: what arrives for that tick is ignored."""
        if tick >= self.floor:
            self._adopters[tick][part].add(adopter)

    def _tick(self, msg: Tick, payload: bytes) -> list[tuple[Message, bytes]]:
        k = msg.tick
        if k <= self.last_tick:
            have = self._ticks.get(k)
            if have is None or have[1] == payload:
                self.duplicates += have is not None
                return []
            self.contradicted.add(k)
            self.violations.add(CONTRADICTING_TICK, f"a second, different Tick {k}")
            return []
        if k != self.last_tick + 1:
            self.violations.add(TICK_OUT_OF_TURN, f"Tick {k} right after Tick {self.last_tick}")
            return []
        self._ticks[k] = (msg, payload)
        self.last_tick = k
        return [(msg, payload), *self._retry(k), *self._retry(k + 1)]

    def _early_or_late(self, kind: str, t: int, what: str) -> bool:
        """True if a frame or V2X message of tick ``t`` is not to be looked at (counted if from the future)."""
        if t < self.floor:
            return True
        if t > self.last_tick + self.future_ticks:
            self.violations.add(FUTURE_TICK, f"{what} of tick {t}, the last Tick being {self.last_tick}")
            return True
        return False

    # --- frames -------------------------------------------------------------------------------
    def _may_publish(self, publisher: str, t: int, part: str) -> bool:
        return publisher == part or publisher in self._adopters.get(t, {}).get(part, ())

    def _offer_frame(self, publisher: str, m: Frame, payload: bytes) -> list[tuple[Message, bytes]]:
        t = m.tick
        if (t < self.floor or t > self.last_tick + self.future_ticks) and self._early_or_late(
            FRAME, t, f"a frame of {m.host} from {publisher}"
        ):  # (the description is built only for a frame out of the window)
            return []
        return self._frame(publisher, m, payload)

    def _frame(self, publisher: str, m: Frame, payload: bytes) -> list[tuple[Message, bytes]]:
        t = m.tick
        tick = self._ticks.get(t)
        if tick is not None and m.host not in tick[0].hosts:
            self.violations.add(UNLISTED_FRAME, f"a frame of {m.host} for tick {t}, which does not list it")
            return []
        if tick is None or not self._may_publish(publisher, t, m.host):
            self._hold(publisher, m, payload)  # the Tick or the Takeover may still come
            return []
        have = self._frames[t].get(m.host)
        if have is not None:
            if have[1] == payload:
                self.duplicates += 1
            else:
                self.contradicted.add(t)
                self.violations.add(CONTRADICTING_FRAME, f"a second, different frame of {m.host} for tick {t}")
            return []
        if t in self._closed:
            self.violations.add(LATE, f"a frame of {m.host} for tick {t}, already closed")
            return []
        self._frames[t][m.host] = (m, payload)
        return [(m, payload), *self._retry(t + 1)]

    # --- V2X messages -------------------------------------------------------------------------
    def _offer_v2x(self, publisher: str, m: V2X, payload: bytes) -> list[tuple[Message, bytes]]:
        t = m.tick
        if (t < self.floor or t > self.last_tick + self.future_ticks) and self._early_or_late(
            V2X_CHANNEL, t, f"a {m.kind} message of {m.sender} from {publisher}"
        ):
            return []
        return self._v2x_msg(publisher, m, payload)

    def _parts_of(self, publisher: str, t: int) -> set[str]:
        """The parts whose vehicles ``publisher`` holds in tick ``t``: its own, those it adopted
        at t-1 (hosted since) and at t (being redone)."""
        parts = {publisher}
        for k in (t - 1, t):
            parts.update(part for part, adopters in self._adopters.get(k, {}).items() if publisher in adopters)
        return parts

    def _hosts(self, publisher: str, t: int, sender: int) -> bool:
        """Whether ``sender`` is among the vehicles ``publisher`` holds in tick ``t``."""
        if publisher == MANAGER_HOST:
            tick = self._ticks.get(t)
            return sender == self.manager_id and tick is not None and MANAGER_HOST in tick[0].hosts
        frames = self._frames.get(t - 1, {})
        for part in self._parts_of(publisher, t):
            f = frames.get(part)
            if f is None:
                continue
            of_tick = self._senders.setdefault(t - 1, {})
            ids = of_tick.get(part)
            if ids is None:
                ids = of_tick[part] = frozenset(r.vehicle_id for r in f[0].records)
            if sender in ids:
                return True
        return False

    def _v2x_msg(self, publisher: str, m: V2X, payload: bytes) -> list[tuple[Message, bytes]]:
        t = m.tick
        if not self._hosts(publisher, t, m.sender):
            self._hold(publisher, m, payload)  # the frames or the Takeover may still come
            return []
        key = (m.sender, m.seq)
        have = self._v2x[t].get(key)
        if have is not None:
            if have == payload:
                self.duplicates += 1
            else:
                self.violations.add(
                    CONTRADICTING_V2X, f"a second, different {m.kind} message {key} of tick {t} from {publisher}"
                )
            return []
        if t in self._closed:
            self.violations.add(LATE, f"a {m.kind} message {key} of tick {t}, already closed (from {publisher})")
            return []
        self._v2x[t][key] = payload
        return [(m, payload)]

    # --- held, closed, forgotten ----------------------------------------------------------------
    def _retry(self, t: int) -> list[tuple[Message, bytes]]:
        """What is held of tick ``t`` and is now accepted (the rest stays held)."""
        held = self._held.get(t)
        if held is None:
            return []
        frames, v2x = held.frames, held.v2x
        held.frames, held.v2x = [], []
        self._n_held -= len(frames) + len(v2x)
        out: list[tuple[Message, bytes]] = []
        for publisher, f, payload in frames:
            out += self._frame(publisher, f, payload)
        for publisher, m, payload in v2x:
            out += self._v2x_msg(publisher, m, payload)
        if not held.frames and not held.v2x:
            self._held.pop(t, None)
        return out

    def _hold(self, publisher: str, m: Frame | V2X, payload: bytes) -> None:
        if self._n_held >= MAX_HELD:
            self.violations.add(
                HELD_OVERFLOW, f"{MAX_HELD} messages already wait to be judged; dropped one of tick {m.tick}"
            )
            return
        self._n_held += 1
        held = self._held[m.tick]
        if isinstance(m, Frame):
            held.frames.append((publisher, m, payload))
        else:
            held.v2x.append((publisher, m, payload))

    def _reason(self, publisher: str, m: Frame | V2X) -> str:
        """Why a message still held when its tick is closed was never accepted."""
        tick = self._ticks.get(m.tick)
        if isinstance(m, Frame):
            return UNLISTED_FRAME if tick is None or m.host not in tick[0].hosts else UNAUTHORIZED
        listed = tick is not None and publisher in tick[0].hosts
        return UNHOSTED_SENDER if listed or self._parts_of(publisher, m.tick) != {publisher} else UNAUTHORIZED

    def _final(self, publisher: str, m: Frame | V2X) -> None:
        what = f"frame of {m.host}" if isinstance(m, Frame) else f"{m.kind} message of sender {m.sender}"
        self.violations.add(self._reason(publisher, m), f"a {what} for tick {m.tick} from {publisher}, never accepted")

    def close(self, t: int) -> None:
        """The node has used tick ``t``: a frame or V2X message of it accepted later is a violation
        (more than its frames reported); what is held of it is judged when it is forgotten. A tick
        already forgotten is closed already: what arrives for it is ignored."""
        if t >= self.floor:
            self._closed.add(t)

    def forget_before(self, t: int) -> None:
        """Drop what is kept of the ticks before ``t``: what is still held of them was never
        accepted (a violation each); later copies are ignored.

        Nothing is ever kept of a tick below the floor: a frame or V2X message of one is ignored
        first, a Tick is kept only as the one after the last (and every node forgets only ticks it
        has had), and :meth:`adopt` and :meth:`close` skip one. So what is kept of the ticks before
        ``t`` is that of the ticks from the floor on: the tick or two since the last call, as a
        node calls it once a tick, looked up by key (a scan of every table built a list and a set
        a tick)."""
        floor = self.floor
        if t <= floor:
            return
        if self._held:
            for k in sorted([k for k in self._held if k < t]):  # a list, not a generator: compiled, cheaper
                held = self._held.pop(k)
                self._n_held -= len(held.frames) + len(held.v2x)
                for publisher, f, _ in held.frames:
                    self._final(publisher, f)
                for publisher, m, _ in held.v2x:
                    self._final(publisher, m)
        tables: tuple[dict, ...] = (self._ticks, self._adopters, self._frames, self._v2x, self._senders)
        if t - floor <= _FORGET_BY_KEY:
            for k in range(floor, t):
                key: object = k  # boxed once for the five tables (a tick above 256 is a new int each time)
                for table in tables:
                    if key in table:
                        del table[key]
                self._closed.discard(k)
        else:  # a long stretch at once: a scan of what is kept
            for table in tables:
                _forget(table, t)
            self._closed = {k for k in self._closed if k >= t}
        self.floor = t

    def held_reasons(self) -> Counter[str]:
        """What is held now, by the violation each would be if its tick were closed (a run's end)."""
        out: Counter[str] = Counter()
        for held in self._held.values():
            out.update(self._reason(publisher, f) for publisher, f, _ in held.frames)
            out.update(self._reason(publisher, m) for publisher, m, _ in held.v2x)
        return out


def _forget(table: dict[int, Any], t: int) -> None:
    """Drop the entries of ticks before ``t`` from ``table`` (keyed by tick)."""
    old = [k for k in table if k < t]
    for k in old:
        del table[k]
