"""RSS (SPEC §6.1, paper II.B.1): one vehicle in the junction at a time, first come first served.

Information is sensing only. Among the lead vehicles of the four inbound lanes inside the control
zone, priority goes to (1) a vehicle that can no longer stop before its line, (2) vehicles standing
at their line, the one that stopped first, (3) the smaller distance to the line, (4) a fixed lane
order — a tie settled by the lane order is reported on the winner's junction entry so runs can
count them (the paper notes RSS deadlocks on exact ties). Only the priority vehicle, and only while
the junction is clear of every other body, is released from having to be able to stop at the line
("right of way is given, not taken"); every other vehicle keeps that ability, braking comfortably
where that suffices and harder only when it must.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from shared.model.geometry import World
from shared.model.perception import LaneHead, Perception
from shared.strategies.base import Message
from shared.strategies.driving import before_line, follow_accel, stop_line_accel
from shared.strategies.rss.params import RssParams
from shared.strategies.step import Decision, Ego


def at_line(head: LaneHead, window_m: float) -> bool:
    """Standing with its front within ``window_m`` of its stop line."""
    return head.stopped_since_s is not None and head.distance_m <= window_m


def priority_key(head: LaneHead, lane_order: tuple[int, ...], window_m: float) -> tuple:
    """Sort key of a lane head in the RSS priority (smaller first), lane order last."""
    stopped = at_line(head, window_m)
    return (
        0 if head.committed else 1,
        0 if stopped else 1,
        head.stopped_since_s if stopped else head.distance_m,
        lane_order.index(head.lane_in),
    )


def priority_vehicle(view: Perception, lane_order: tuple[int, ...], window_m: float = 0.5) -> tuple[int | None, bool]:
    """The lane head with priority, and whether the fixed lane order decided it."""
    heads = sorted(
        (h for h in view.lane_heads.values() if h.in_control_zone), key=lambda h: priority_key(h, lane_order, window_m)
    )
    if not heads:
        return None, False
    tie = (
        len(heads) > 1
        and priority_key(heads[0], lane_order, window_m)[:3] == priority_key(heads[1], lane_order, window_m)[:3]
    )
    return heads[0].vehicle_id, tie


class RssStrategy:
    name = "rss"

    def __init__(self, world: World, params: RssParams):
        self.world = world
        self.model = world.params
        self.params = params
        # RssParams' fields, read for every lane head every tick: fields of this (compiled, native)
        # object are C struct reads, a dataclass's are lookups by name
        self.stopped_window_m = params.stopped_window_m  # m
        self.stop_before_entry = params.stop_before_entry

    def decide(self, ego: Ego, view: Perception, inbox: Sequence[Message], memory: Any, rng=None) -> Decision:
        p = self.model
        path = ego.path
        accel = follow_accel(ego, view, p)
        note = ""
        if before_line(ego):  # not yet in the junction
            head = view.lane_heads.get(path.lane_in)
            released, tie = False, False
            if head is not None and head.vehicle_id == ego.vehicle_id:
                winner, tie = priority_vehicle(view, p.lane_order, self.stopped_window_m)
                others_inside = any(v != ego.vehicle_id for v in view.junction_occupants)
                released = winner == ego.vehicle_id and not others_inside
                if self.stop_before_entry and not at_line(head, self.stopped_window_m):
                    released = False
            if not released:
                accel = min(accel, stop_line_accel(ego, self.world))
            elif tie:
                note = "lane_order_tie"
        return Decision(accel, (), None, note)
