"""What a vehicle's sensors see at the start of a tick (SPEC §6.1: position and speed).

A :class:`Perception` is built from the sensing frames of the previous tick. It exposes only what
sensors can observe — where each vehicle is on the road (inbound lane and distance to the stop
line, inside the junction, or on an outbound lane), its speed, and whether it has been standing at
its stop line and since when — never a vehicle's intention. Strategies that know intentions learn
them from V2X messages. Building it is pure; one instance serves every agent of a process for a
tick, since all of them see the same world.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from typing import Iterable

from .geometry import INBOUND_LANES, World
from .messages import VehicleRecord


@dataclass(frozen=True)
class LaneHead:
    """The first vehicle of an inbound lane whose front has not crossed the stop line."""

    vehicle_id: int
    lane_in: int
    distance_m: float  # front bumper to stop line
    speed_mps: float
    stopped_since_s: float | None  # standing still since (anywhere)
    committed: bool  # cannot stop before the line even braking at b_max
    in_control_zone: bool


class Perception:
    def __init__(self, records: Iterable[VehicleRecord], world: World):
        p = world.params
        self.world = world
        self.length = p.vehicle_length_m
        self.records: dict[int, VehicleRecord] = {}
        inbound: dict[int, list[tuple[float, float, int]]] = {lane: [] for lane in INBOUND_LANES}
        outbound: dict[int, list[tuple[float, float, int]]] = {}
        occupants: list[int] = []
        heads: dict[int, LaneHead] = {}
        cz_start = p.spawn_distance_m - p.control_zone_radius_m
        for r in sorted(records, key=lambda r: r.vehicle_id):
            self.records[r.vehicle_id] = r
            path = world.path(r.lane_in, r.movement)
            s = r.s_m
            if s - self.length < path.s_entry:  # rear still on the inbound lane
                inbound[r.lane_in].append((s, r.speed_mps, r.vehicle_id))
            if s >= path.s_exit:  # front on the outbound lane
                outbound.setdefault(path.lane_out, []).append((path.outbound_coordinate(s), r.speed_mps, r.vehicle_id))
            lo, hi = world.junction_occupancy(r.lane_in, r.movement)
            if lo + 1e-9 < s < hi:
                occupants.append(r.vehicle_id)
            if s <= path.s_entry + 1e-9:
                head = heads.get(r.lane_in)
                if head is None or s > path.s_entry - head.distance_m:
                    dist = max(0.0, path.s_entry - s)
                    heads[r.lane_in] = LaneHead(
                        r.vehicle_id, r.lane_in, dist, r.speed_mps, r.stopped_since_s,
                        committed=r.speed_mps**2 / (2 * p.brake_max_mps2) > dist + 1e-9,
                        in_control_zone=s >= cz_start,
                    )
        for lst in inbound.values():
            lst.sort()
        for lst in outbound.values():
            lst.sort()
        self._inbound = inbound
        self._outbound = outbound
        self.junction_occupants: tuple[int, ...] = tuple(occupants)
        self.lane_heads: dict[int, LaneHead] = heads

    def leader(self, lane_in: int, movement: str, s: float) -> tuple[float, float, int] | None:
        """Nearest vehicle ahead on the path (lane_in, movement) of a front bumper at ``s``.

        Returns (leader's front in this path's arc length, its speed, its id). Candidates are the
        vehicles of the same inbound lane whose rear is still on it, and the vehicles whose front
        is on this path's outbound lane: the two stretches a sensor attributes to the path.
        """
        path = self.world.path(lane_in, movement)
        best = None
        lst = self._inbound[lane_in]
        i = bisect.bisect_right(lst, (s, float("inf"), 1 << 62))
        if i < len(lst):
            best = lst[i]
        out = self._outbound.get(path.lane_out)
        if out:
            u = path.outbound_coordinate(s)
            j = bisect.bisect_right(out, (u, float("inf"), 1 << 62))
            if j < len(out):
                cand_s = path.s_at_outbound_coordinate(out[j][0])
                if best is None or cand_s < best[0]:
                    best = (cand_s, out[j][1], out[j][2])
        return best
