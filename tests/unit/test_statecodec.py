"""The checkpoint codec: exact round trips of registered types, loud refusal of anything else."""

from dataclasses import dataclass
from typing import NamedTuple

import msgpack
import numpy as np
import pytest

from services.vehicle_agent.agent import VehicleAgent
from shared.protocol.statecodec import StateError, from_wire, pack_states, register, to_wire, unpack_states
from shared.strategies import make_strategy
from shared.strategies.rwa.strategy import Relation, RwaMemory


def roundtrip(x):
    return unpack_states(pack_states([x]))[0]


def test_plain_values_keep_their_types():
    x = {
        1: (1.5, None, True, "s", b"b", [1, 2], frozenset({3, 1}), {4}),
        "k": 2**100,
        -(2**70): -1,
        (1, "a"): {"nested": [(), {}]},
    }
    y = roundtrip(x)
    assert y == x and list(y) == list(x)
    assert type(y[1]) is tuple and type(y[1][5]) is list and type(y[1][6]) is frozenset and type(y[1][7]) is set


def test_rwa_memory_roundtrips():
    mem = RwaMemory(
        {3: "L", 9: "S"}, frozenset({3, 9}), {3: Relation(3, "negotiation", pending=True), 9: Relation(-1, "none")}
    )
    assert roundtrip(mem) == mem
    assert roundtrip(None) is None


def test_unregistered_types_are_refused():
    @dataclass(frozen=True)
    class Secret:
        x: int

    with pytest.raises(TypeError, match="register"):
        pack_states([Secret(1)])
    with pytest.raises(TypeError):
        to_wire(np.float64(1.0))  # not a plain float: would not round-trip as one


def test_unknown_names_versions_and_tags_are_refused():
    class P(NamedTuple):
        a: int
        b: float

    register(P, "test.p", version=2)
    assert roundtrip(P(1, 2.0)) == P(1, 2.0) and type(roundtrip(P(1, 2.0))) is P

    def ext(code, inner):
        return msgpack.packb(msgpack.ExtType(code, msgpack.packb(inner)))

    assert from_wire(ext(5, ["test.p", 2, 1, 2.0])) == P(1, 2.0)
    for bad in (ext(5, ["test.p", 1, 1, 2.0]), ext(5, ["nobody", 1]), ext(5, []), ext(9, [1]), ext(1, 3), b"\xc1"):
        with pytest.raises(StateError):
            from_wire(bad)
    with pytest.raises(StateError):
        unpack_states(b"\x00garbage")


def test_agent_state_restores_everything(world):
    strategy = make_strategy("rwa", world)
    a = VehicleAgent(7, 3, "L", 1.25, 9.5, world, strategy, seed=4)
    a.s, a.a, a.stopped_since = 12.5, -1.0, None
    a.memory = RwaMemory({1: "S"}, frozenset({1}), {1: Relation(7, "granted")})
    a.rng.random(5)  # its stream has moved on
    b = VehicleAgent.from_state(roundtrip(a.state()), world, strategy, seed=4)
    assert b.state() == a.state()
    assert b.rng.random() == a.rng.random()
    with pytest.raises(StateError):
        VehicleAgent.from_state([1, 7, 2, "L"] + a.state()[4:], world, strategy, seed=4)  # no lane 2


def test_threads_packing_at_once_each_get_their_own_packers():
    """A packer is not re-entrant, and nested values pack with another one; two threads packing
    nested states at the same time (thread switches forced inside ``_default``) must each give
    the bytes of packing alone."""
    import sys
    import threading

    state = {
        "memory": RwaMemory(intents={3: "left", 7: "straight"}, asked=frozenset({3, 9}), relations={}),
        "nested": (1, (2, (3, (4, frozenset({5, 6})))), {"x": (7.5, None)}),
    }
    alone = to_wire(state)
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    bad: list[bytes] = []

    def pack_many() -> None:
        for _ in range(2000):
            got = to_wire(state)
            if got != alone:
                bad.append(got)

    threads = [threading.Thread(target=pack_many) for _ in range(4)]
    try:
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(interval)
    assert bad == []
