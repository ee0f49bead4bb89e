"""The overpass floor: every movement crosses the others on a bridge of its own.

A reference, not a strategy (issue 12): each vehicle ignores the vehicles of every other inbound
lane and keeps only car following — behind the vehicles of its own inbound lane whose bodies can
still touch its path, and on its outbound lane (``Perception.leader``). No vehicle ever waits for
a crossing stream, so the delay of an overpass run is the lowest any strategy can reach under the
SPEC's lanes, kinematics and demand: the delay of the point queues and of car following alone.
Bodies of different inbound lanes do overlap inside the junction; the safety checker reports those
overlaps apart and still fails the run on anything else (docs/model.md, "The overpass floor").
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from shared.model.geometry import World
from shared.model.perception import Perception
from shared.strategies.base import Decision, Ego, Message
from shared.strategies.driving import follow_accel
from shared.strategies.registry import NoParams


class OverpassStrategy:
    name = "overpass"

    def __init__(self, world: World, params: NoParams):
        self.model = world.params

    def decide(
        self, ego: Ego, view: Perception, inbox: Sequence[Message], memory: Any, rng: np.random.Generator
    ) -> Decision:
        return Decision(accel_mps2=follow_accel(ego, view, self.model))
