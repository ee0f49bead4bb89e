"""The vehicle agent applies what its strategy asks within the kinematic bounds."""

import pytest

from services.vehicle_agent.agent import VehicleAgent
from shared.model.perception import Perception
from shared.strategies import Decision


class Brake:
    name = "brake"

    def decide(self, ego, view, inbox, memory, rng=None):
        return Decision(accel_mps2=-6.0)


@pytest.mark.parametrize("v0", [0.6001, 0.59995, 0.3, 1e-4])
def test_settling_to_a_stop_never_exceeds_hard_braking(world, v0):
    agent = VehicleAgent(1, 5, "S", 0.0, v0, world, Brake(), seed=1)
    agent.s = 100.0
    res = agent.step(10, 1.0, Perception([], world), ())
    assert res.record.accel_mps2 >= -6.0 - 1e-12
    assert res.record.speed_mps >= 0.0


def test_exit_is_interpolated_inside_the_tick(world):
    class Cruise:
        def decide(self, ego, view, inbox, memory, rng=None):
            return Decision(accel_mps2=0.0)

    path = world.path(5, "S")
    agent = VehicleAgent(1, 5, "S", 0.0, 10.0, world, Cruise(), seed=1)
    agent.s = path.length - 0.25  # 0.25 m short of the exit at 10 m/s: exits 0.025 s into the tick
    res = agent.step(10, 1.0, Perception([], world), ())
    assert res.record is None
    (ev,) = [e for e in res.events if e.kind == "exit"]
    assert ev.t_s == pytest.approx(1.025)
