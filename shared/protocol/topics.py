"""The key layout of a run on the bus: one place that builds keys and reads them back.

Every key of run ``R`` is ``ROOT/R/<channel>[/<rest>]``; channels: ``info``, ``tick``, ``end``
(control, the clock's), ``frame/<process>`` (sensing), ``v2x/<process>/<kind>/<sender>``,
``ckpt/<process>`` and ``takeover`` (recovery), ``alive/<process>`` (liveliness), and
``part/<process>``: what one part of a tick sends (its V2X messages, frame and checkpoint) as one
sample, each message under its own key of the layout inside (:mod:`shared.protocol.parts`). Every key a
process writes names that process (its Zenoh user, so that the router's access control can make
keys unforgeable): an adopter redoing a failed process's part publishes under its own keys, the
payload saying whose part it is (:mod:`shared.protocol.acceptance`). Subscribing to :data:`ROOT`
sees every run; :func:`parse` reads a key back.
"""

from __future__ import annotations

from typing import Final, NamedTuple

#: The first chunk of every key; a subscription to it covers every run.
ROOT: Final = "rowsim"

#: The process name of a run's intersection manager (frames, checkpoints, liveliness), for the
#: strategies that have one (``StrategySpec.manager``); no agent process may take it.
MANAGER_HOST: Final = "intersection-manager"

#: the channels (a key's third chunk); Final: compiled code reads each as a constant, not by name
INFO: Final = "info"
TICK: Final = "tick"
END: Final = "end"
FRAME: Final = "frame"
V2X: Final = "v2x"
ALIVE: Final = "alive"
CKPT: Final = "ckpt"
TAKEOVER: Final = "takeover"
PART: Final = "part"

#: a NamedTuple from a tuple of its fields, without the class's generated __new__ (every key a
#: node receives is read back)
_new_tuple: Final = tuple.__new__


class Key(NamedTuple):
    """A key of the layout, read back: ``ROOT/run_id/channel[/rest]``."""

    run_id: str
    channel: str
    rest: str  # "" when the key ends at the channel

    @property
    def publisher(self) -> str:
        """The process a frame, V2X, checkpoint or liveliness key names ("" on a control key)."""
        return self.rest.split("/", 1)[0] if self.channel in (FRAME, V2X, CKPT, ALIVE, PART) else ""


def parse(topic: str) -> Key | None:
    """The run, channel and rest of a key of this layout; None for any other key."""
    parts = topic.split("/", 3)
    if len(parts) < 3 or parts[0] != ROOT or not parts[1] or not parts[2]:
        return None
    return _new_tuple(Key, (parts[1], parts[2], parts[3] if len(parts) > 3 else ""))  # Key(...), cheaper


class Topics:
    """Key expressions of one run on the bus."""

    def __init__(self, run_id: str):
        if not run_id or any(c in run_id for c in "/*$?#"):
            raise ValueError(f"run id must be a non-empty key chunk, got {run_id!r}")
        self.run_id = run_id
        self.root = f"{ROOT}/{run_id}"
        self.tick = f"{self.root}/{TICK}"
        self.end = f"{self.root}/{END}"
        self.info = f"{self.root}/{INFO}"
        self.frames = f"{self.root}/{FRAME}"
        self.v2x = f"{self.root}/{V2X}"
        self.alive = f"{self.root}/{ALIVE}"
        self.checkpoints = f"{self.root}/{CKPT}"
        self.takeover = f"{self.root}/{TAKEOVER}"
        self.parts = f"{self.root}/{PART}"

    def frame(self, host: str) -> str:
        return f"{self.frames}/{host}"

    def v2x_of(self, publisher: str, kind: str, sender: int) -> str:
        """The key of a V2X message of vehicle ``sender``, published by the process ``publisher``."""
        return f"{self.v2x}/{publisher}/{kind}/{sender}"

    def part(self, host: str) -> str:
        """The key of the parts ``host`` publishes (its own and those it redoes)."""
        return f"{self.parts}/{host}"

    def checkpoint(self, host: str) -> str:
        return f"{self.checkpoints}/{host}"

    def alive_of(self, host: str) -> str:
        return f"{self.alive}/{host}"

    @staticmethod
    def leaf(topic: str) -> str:
        return topic.rsplit("/", 1)[-1]
