"""The vehicle agent applies what its strategy asks within the kinematic bounds."""

import pytest

from services.vehicle_agent.agent import VehicleAgent
from shared.model.perception import Perception
from shared.model.records import VehicleRecord
from shared.protocol.messages import V2X
from shared.strategies import Decision
from shared.strategies.rwa.bodies import BODIES


class Brake:
    name = "brake"

    def decide(self, ego, view, inbox, memory, rng=None):
        return Decision(accel_mps2=-6.0)


@pytest.mark.parametrize("v0", [0.6001, 0.59995, 0.3, 1e-4])
def test_settling_to_a_stop_never_exceeds_hard_braking(world, v0):
    agent = VehicleAgent(1, 5, "S", 0.0, v0, world, Brake(), seed=1)
    agent.s = 100.0
    res = agent.step(10, 1.0, Perception([], world), ())
    assert VehicleRecord(*res[0]).accel_mps2 >= -6.0 - 1e-12
    assert VehicleRecord(*res[0]).speed_mps >= 0.0


def test_exit_is_interpolated_inside_the_tick(world):
    class Cruise:
        def decide(self, ego, view, inbox, memory, rng=None):
            return Decision(accel_mps2=0.0)

    path = world.path(5, "S")
    agent = VehicleAgent(1, 5, "S", 0.0, 10.0, world, Cruise(), seed=1)
    agent.s = path.length - 0.25  # 0.25 m short of the exit at 10 m/s: exits 0.025 s into the tick
    res = agent.step(10, 1.0, Perception([], world), ())
    assert res[0] is None
    (ev,) = [e for e in res[1] if e.kind == "exit"]
    assert ev.t_s == pytest.approx(1.025)


class Picky:
    """Draws once per message, then fails on a message from vehicle 666 (as RWA's intents[x] did)."""

    name = "picky"

    def decide(self, ego, view, inbox, memory, rng):
        seen = [m.sender for m in inbox if rng.random() >= 0.0]
        if 666 in seen:
            raise KeyError(666)
        return Decision(accel_mps2=0.0, memory=(memory or ()) + tuple(seen))


def v2x(kind, sender, seq, body):
    return V2X(kind, 9, sender, (1,), seq, body)


def test_a_message_that_makes_decide_raise_is_dropped_and_the_rest_decided_on(world):
    def agent():
        return VehicleAgent(1, 5, "S", 0.0, 10.0, world, Picky(), seed=1, bodies=BODIES)

    good = [v2x("intent_query", 2, 0, ("L",)), v2x("release", 7, 1, ())]
    bad = [
        v2x("intent_query", 666, 0, ("S",)),  # well formed, but decide raises on it
        v2x("intent_query", 3, 0, ()),  # does not decode
        v2x("plan", 4, 0, (1, ())),  # not a kind of this strategy
    ]
    inbox = sorted(good + bad, key=lambda m: (m.sender, m.seq))
    a, clean = agent(), agent()
    res = a.step(10, 1.0, Perception([], world), inbox)
    ref = clean.step(10, 1.0, Perception([], world), good)
    assert a.memory == clean.memory == (2, 7)
    assert a.rng.bit_generator.state == clean.rng.bit_generator.state  # as if the bad ones never came
    assert res[0] == ref[0]
    dropped = sorted(e.detail for e in res[1] if e.kind == "v2x_dropped")
    assert dropped == ["intent_query", "intent_query", "plan"]


def test_a_strategy_that_raises_on_an_empty_inbox_is_not_hidden(world):
    class Broken:
        name = "broken"

        def decide(self, ego, view, inbox, memory, rng=None):
            raise ZeroDivisionError("a bug")

    agent = VehicleAgent(1, 5, "S", 0.0, 10.0, world, Broken(), seed=1)
    with pytest.raises(ZeroDivisionError):
        agent.step(10, 1.0, Perception([], world), ())
