"""One vehicle as an agent: its own state, its own random stream, a strategy that decides for it.

The agent knows about other vehicles only through the :class:`~shared.perception.Perception`
built from sensing frames and the V2X messages in its inbox.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Sequence

from shared import kinematics as kin
from shared.demand import STREAM_VEHICLE, stream
from shared.geometry import World
from shared.messages import V2X, VehicleEvent, VehicleRecord
from shared.perception import Perception
from shared.strategies import Ego, Strategy


class StepResult(NamedTuple):
    record: VehicleRecord | None  # None once the vehicle has left the model
    events: tuple[VehicleEvent, ...]
    outbox: tuple[V2X, ...]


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
    ):
        self.vehicle_id = vehicle_id
        self.arrival_s = arrival_s
        self.world = world
        self.params = world.params
        self.path = world.path(lane_in, movement)
        self.strategy = strategy
        self.rng = stream(seed, STREAM_VEHICLE, vehicle_id)
        self.s = 0.0
        self.v = speed_mps
        self.a = 0.0
        self.stopped_since: float | None = None
        self.memory: Any = None

    def record(self) -> VehicleRecord:
        return VehicleRecord(
            self.vehicle_id, self.path.lane_in, self.path.movement, self.s, self.v, self.a, self.stopped_since
        )

    def step(self, tick: int, t_start: float, view: Perception, inbox: Sequence[V2X]) -> StepResult:
        """Decide and move over the tick [t_start, t_start + dt]."""
        p = self.params
        path = self.path
        dt = p.dt_s
        v_lim = path.speed_limit_mps
        ego = Ego(self.vehicle_id, path, self.s, self.v, t_start, tick)
        decision = self.strategy.decide(ego, view, inbox, self.memory, self.rng)
        self.memory = decision.memory
        a = kin.apply_limits(decision.accel_mps2, self.v, v_lim, p)
        if 0.0 < self.v + a * dt < p.creep_speed_mps and a < 0.0 and self.v <= p.brake_max_mps2 * dt:
            a = -self.v / dt  # settle instead of creeping: stops sooner, so every bound still holds
        s0, v0 = self.s, self.v
        s1, v1 = kin.advance(s0, v0, a, dt, v_lim)
        self.s, self.v, self.a = s1, v1, (v1 - v0) / dt
        events = []
        if s0 <= path.s_entry < s1:
            events.append(
                VehicleEvent(self.vehicle_id, "enter_junction", _crossing(t_start, dt, s0, s1, path.s_entry), decision.note, 0.0)
            )
        outbox = tuple(
            V2X(m.kind, tick, self.vehicle_id, m.receivers, seq, m.body) for seq, m in enumerate(decision.messages)
        )
        if s1 >= path.length:
            t_exit = _crossing(t_start, dt, s0, s1, path.length)
            delay = (t_exit - self.arrival_s) - path.free_flow_s  # the agent's own figure, cross-checked
            events.append(VehicleEvent(self.vehicle_id, "exit", t_exit, "", delay))
            return StepResult(None, tuple(events), outbox)
        if v1 <= p.stopped_speed_mps:
            if self.stopped_since is None:
                self.stopped_since = t_start + dt
        else:
            self.stopped_since = None
        return StepResult(self.record(), tuple(events), outbox)


def _crossing(t_start: float, dt: float, s0: float, s1: float, mark: float) -> float:
    """Time inside the tick when the front passed ``mark``, by linear interpolation (s)."""
    return t_start + dt * (mark - s0) / (s1 - s0)
