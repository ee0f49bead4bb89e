"""The key layout of a run on the bus: one place that builds keys and reads them back.

Every key of run ``R`` is ``rowsim/R/<channel>[/<rest>]``; channels: ``info``, ``tick``, ``end``
(control), ``frame/<process>`` (sensing), ``v2x/<kind>/<sender>``, ``ckpt/<process>`` and
``takeover`` (recovery), ``alive/<process>`` (liveliness).
"""

from __future__ import annotations

ROOT = "rowsim"


class Topics:
    """Key expressions of one run on the bus."""

    def __init__(self, run_id: str):
        if not run_id or any(c in run_id for c in "/*$?#"):
            raise ValueError(f"run id must be a non-empty key chunk, got {run_id!r}")
        self.root = f"rowsim/{run_id}"
        self.tick = f"{self.root}/tick"
        self.end = f"{self.root}/end"
        self.info = f"{self.root}/info"
        self.frames = f"{self.root}/frame"
        self.v2x = f"{self.root}/v2x"
        self.alive = f"{self.root}/alive"
        self.checkpoints = f"{self.root}/ckpt"
        self.takeover = f"{self.root}/takeover"

    def frame(self, host: str) -> str:
        return f"{self.frames}/{host}"

    def v2x_of(self, kind: str, sender: int) -> str:
        return f"{self.v2x}/{kind}/{sender}"

    def checkpoint(self, host: str) -> str:
        return f"{self.checkpoints}/{host}"

    def alive_of(self, host: str) -> str:
        return f"{self.alive}/{host}"

    @staticmethod
    def leaf(topic: str) -> str:
        return topic.rsplit("/", 1)[-1]
