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


def _before(c: int, st: int, x: float, o: int, c2: int, st2: int, x2: float, o2: int) -> bool:
    """``(c, st, x, o) < (c2, st2, x2, o2)``, compared natively (no tuple is built)."""
    if c != c2:
        return c < c2
    if st != st2:
        return st < st2
    if x != x2:
        return x < x2
    return o < o2


def priority_vehicle(view: Perception, lane_order: tuple[int, ...], window_m: float = 0.5) -> tuple[int | None, bool]:
    """The lane head with priority, and whether the fixed lane order decided it.

    The first of the control zone's lane heads sorted by :func:`priority_key`, and whether the
    second's key equals it but for the lane order: found in one pass over the (at most four) heads,
    comparing the keys' parts natively instead of building a tuple per head and sorting
    (``test_rss.py`` checks it against the sort). A lane has one head, so no two keys are equal.
    """
    best: LaneHead | None = None
    b_c, b_st, b_x, b_o = 0, 0, 0.0, 0  # best's key
    second = False  # a second head was seen
    s_c, s_st, s_x = 0, 0, 0.0  # the second best's key, but for the lane order
    for h in view.lane_heads.values():
        if not h.in_control_zone:
            continue
        since = h.stopped_since_s
        stopped = since is not None and h.distance_m <= window_m  # at_line(h, window_m)
        c = 0 if h.committed else 1
        st = 0 if stopped else 1
        x = since if since is not None and stopped else h.distance_m
        o = lane_order.index(h.lane_in)
        if best is None or _before(c, st, x, o, b_c, b_st, b_x, b_o):
            if best is not None:
                second, s_c, s_st, s_x = True, b_c, b_st, b_x
            best, b_c, b_st, b_x, b_o = h, c, st, x, o
        elif not second or _before(c, st, x, 0, s_c, s_st, s_x, 0):
            second, s_c, s_st, s_x = True, c, st, x
    if best is None:
        return None, False
    return best.vehicle_id, second and b_c == s_c and b_st == s_st and b_x == s_x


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
