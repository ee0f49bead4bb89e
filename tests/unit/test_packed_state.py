"""A vehicle agent's checkpoint bytes, assembled from cached parts, are exactly those of packing
its whole state afresh (``VehicleAgent.packed_state``, ``statecodec.join_states``).

The cache is keyed by the memory object's identity, which is sound only because no strategy
changes a memory in place (``Strategy.decide``'s contract); the runs below check that every
registered strategy keeps it, on every tick of every vehicle, with checkpoints on as in a
distributed run."""

from __future__ import annotations

from collections.abc import Callable

import msgpack
import pytest

from rowsim.inprocess import host_ids
from services.clock.core import ClockCore
from services.intersection_manager.core import ManagerNode
from services.vehicle_agent.host import AgentHost
from shared.bus import Delivery, MemoryBus, MemoryNetwork
from shared.config import RunConfig
from shared.protocol.messages import Encoder
from shared.protocol.statecodec import join_states, pack_states, to_wire, unpack_states
from shared.results.recording import Recorder
from shared.strategies import REGISTRY

AGENT_STRATEGIES = sorted(name for name, spec in REGISTRY.items() if spec.engine != "sumo")


@pytest.mark.parametrize("n", [0, 1, 2, 14, 15, 16, 17, 65534, 65535, 65536])
def test_joined_states_are_packed_states_at_every_array_header_size(n):
    # n states make an array of n + 1 items (the codec version first): fixarray up to 15 items,
    # array 16 up to 65535, array 32 beyond
    states = [[i, float(i) / 3, (i, "x"), None] if i % 1000 == 0 else i for i in range(n)]
    joined = join_states([to_wire(s) for s in states])
    assert joined == pack_states(states)
    assert len(unpack_states(joined)) == n


def test_the_array_headers_are_msgpacks():
    for n in (0, 15, 16, 65535, 65536):
        assert join_states([b"\xc0"] * n) == msgpack.packb([1] + [None] * n)


def _run_checking(cfg: RunConfig, check: Callable[[AgentHost], None]) -> Recorder:
    """run_inprocess's nodes with checkpoints on; ``check`` sees each host after each delivery."""
    net = MemoryNetwork()
    rec_bus = net.bus()
    rec = Recorder(cfg, "local")
    rec.subscribe(rec_bus)
    clock_bus = net.bus()
    clock = ClockCore(cfg, clock_bus, "local", expect_hosts=cfg.agents)
    clock.start()
    handlers: dict[MemoryBus, Callable[[Delivery], None]] = {clock_bus: clock.handle, rec_bus: rec.handle}
    for hid in host_ids(cfg.agents):
        bus = net.bus()
        host = AgentHost(cfg, bus, "local", hid)
        host.start()

        def handle(d: Delivery, host: AgentHost = host) -> None:
            host.handle(d)
            check(host)

        handlers[bus] = handle
    if REGISTRY[cfg.strategy].manager is not None:
        bus = net.bus()
        manager = ManagerNode(cfg, bus, "local")
        manager.start()
        handlers[bus] = manager.handle
    net.pump(handlers, done=lambda: rec.done)
    assert rec.done
    return rec


#: the strategies that draw from a vehicle's random stream (RWA to answer a request, MCTS to plan)
DRAWING = {"rwa", "mcts"}
#: RWA answers few requests: seed 1 is a 40 s run in which one is answered (a draw); seed 3 has none
SEED = {"rwa": 1}


@pytest.mark.parametrize("strategy", AGENT_STRATEGIES)
def test_packed_state_is_the_state_packed_afresh_on_every_tick_of_every_strategy(strategy):
    seed = SEED.get(strategy, 3)
    cfg = RunConfig(strategy=strategy, rate_veh_per_lane_h=800, duration_s=40, seed=seed, agents=2, max_drain_s=0)
    seen = {"agent_ticks": 0, "draws": 0}
    last_rng: dict[int, bytes] = {}
    encoder = Encoder()

    def check(host: AgentHost) -> None:
        for vid in sorted(host.agents):
            agent = host.agents[vid]
            fresh = to_wire(agent.state())  # reads the stream's state without a use of it
            assert agent.packed_state(encoder) == fresh, f"{strategy}: vehicle {vid}"
            assert agent.packed_state() == fresh  # the head packed by the codec: the same bytes
            rng = to_wire(agent.rng.generator.bit_generator.state)
            seen["draws"] += vid in last_rng and last_rng[vid] != rng
            last_rng[vid] = rng
            seen["agent_ticks"] += 1
        blob = join_states([host.agents[v].packed_state() for v in sorted(host.agents)])
        assert blob == pack_states(host.agents[v].state() for v in sorted(host.agents))

    rec = _run_checking(cfg, check)
    assert rec.result().safe
    assert seen["agent_ticks"] > 1000  # the check ran on a real run, not on an empty one
    # where the strategy draws, the run has draws for the stream's gate to see (a draw the gate
    # missed would leave packed_state's stream bytes stale: test_a_draw_past_the_gate_is_caught)
    assert (seen["draws"] > 0) == (strategy in DRAWING), seen


def _agent():
    """One RSS vehicle agent, fresh."""
    from services.vehicle_agent.agent import VehicleAgent
    from shared.model.geometry import World
    from shared.strategies import make_strategy

    cfg = RunConfig(strategy="rss")
    world = World(cfg.model)
    return VehicleAgent(7, 1, "S", 0.0, 10.0, world, make_strategy("rss", world, cfg.params), seed=1)


def test_a_new_memory_object_and_a_draw_are_both_seen():
    # the two caches' misses: the bytes follow a memory handed back anew and a drawn random stream
    agent = _agent()
    first = agent.packed_state()
    assert first == to_wire(agent.state())
    agent.memory = ("a", 1)
    assert agent.packed_state() == to_wire(agent.state()) != first
    agent.memory = ("a", 1)  # an equal memory, another object: packed again, same bytes
    assert agent.packed_state() == to_wire(agent.state())
    agent.rng.random()
    assert agent.packed_state() == to_wire(agent.state())
    agent.s, agent.v = 12.5, 3.25
    assert agent.packed_state() == to_wire(agent.state())


@pytest.mark.parametrize(
    "use",
    [
        lambda rng: rng.random(),  # RWA's draw
        lambda rng: rng.bit_generator.random_raw(),  # MCTS draws from the bit generator
        lambda rng: rng.integers(0, 10, dtype="uint32"),  # a buffered half word (has_uint32)
        lambda rng: setattr(rng.bit_generator, "state", _other_state()),  # a state put back
    ],
    ids=["random", "bit_generator", "uint32", "state_set"],
)
def test_each_use_of_the_stream_is_seen_and_a_read_clears_it(use):
    agent = _agent()
    agent.packed_state()
    assert agent.rng.used is False  # read: nothing since
    assert agent.packed_state() == to_wire(agent.state())
    assert agent.rng.used is False  # state() reads the stream's state, which is not a use
    use(agent.rng)
    assert agent.rng.used is True
    assert agent.packed_state() == to_wire(agent.state())
    assert agent.rng.used is False


def _other_state() -> dict:
    from shared.model.demand import stream

    return dict(stream(99, 1).bit_generator.state)


def test_a_draw_past_the_gate_is_caught():
    # what the run test above would see if a strategy drew unseen: stale stream bytes
    agent = _agent()
    agent.packed_state()
    agent.rng.generator.random()  # the bare generator: no use noted
    assert agent.packed_state() != to_wire(agent.state())
