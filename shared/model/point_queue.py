"""The point queue at each spawn point (SPEC §3).

An arriving vehicle waits, with no length, until the lane's last vehicle leaves room for it under
the car-following rule; it then appears at s = 0 with the highest speed that rule allows, up to its
speed limit. Time in the queue counts as delay. One vehicle at most enters a lane per tick.
"""

from __future__ import annotations

from collections import deque

from shared.model import kinematics as kin
from shared.model.demand import Arrival
from shared.model.geometry import INBOUND_LANES, World
from shared.model.records import VehicleRecord


class PointQueues:
    def __init__(self, arrivals: list[Arrival], world: World):
        self.world = world
        self._future = deque(sorted(arrivals, key=lambda a: (a.arrival_s, a.vehicle_id)))
        self.queues: dict[int, deque[Arrival]] = {lane: deque() for lane in INBOUND_LANES}

    def arrive_until(self, t_s: float) -> list[Arrival]:
        """Move the arrivals with arrival time <= ``t_s`` into their queues; return them."""
        out = []
        while self._future and self._future[0].arrival_s <= t_s:
            a = self._future.popleft()
            self.queues[a.lane_in].append(a)
            out.append(a)
        return out

    def admit(self, records: list[VehicleRecord]) -> list[tuple[Arrival, float]]:
        """Vehicles that leave the queues at the end of this tick, with their entry speeds.

        ``records`` are the states at the start of the tick; each lane's last vehicle is assumed
        to brake as hard as it can during the tick, as the car-following rule assumes.
        """
        p = self.world.params
        last: dict[int, VehicleRecord] = {}
        for r in records:
            cur = last.get(r.lane_in)
            if cur is None or r.s_m < cur.s_m:
                last[r.lane_in] = r
        admitted = []
        for lane in INBOUND_LANES:
            q = self.queues[lane]
            if not q:
                continue
            head = q[0]
            v_lim = p.speed_limit_mps(head.movement)
            leader = last.get(lane)
            speed: float | None
            if leader is None:
                speed = v_lim
            else:
                s_a, v_a = kin.braking_advance(leader.s_m, leader.speed_mps, p.brake_max_mps2, p.dt_s)
                speed = kin.insertion_speed(s_a - p.vehicle_length_m, v_a, v_lim, p)
            if speed is not None:
                q.popleft()
                admitted.append((head, speed))
        return admitted

    @property
    def empty(self) -> bool:
        return not self._future and not any(self.queues.values())

    def queued_ids(self) -> list[int]:
        return sorted(a.vehicle_id for q in self.queues.values() for a in q)
