"""The whole run in this process over the in-memory bus: same nodes, same bytes, no sockets."""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence

from services.clock.core import ClockCore
from services.intersection_manager.core import ManagerNode
from services.vehicle_agent.host import AgentHost
from shared.bus import Delivery, MemoryBus, MemoryNetwork, Sample
from shared.config import RunConfig
from shared.model.demand import Arrival
from shared.protocol.acceptance import Violations
from shared.protocol.messages import DecodeMemo
from shared.protocol.parts import PartReader, RelayMemo
from shared.protocol.topics import FRAME, V2X
from shared.results.recording import Recorder
from shared.results.result import RunResult
from shared.runtime.collector import fewer_collections
from shared.strategies import REGISTRY

from .progress import Progress

log = logging.getLogger("rowsim.inprocess")


def host_ids(n: int) -> list[str]:
    return [f"agent-{i}" for i in range(n)]


def run_inprocess(
    config: RunConfig,
    keep_trace: bool = False,
    run_id: str = "local",
    progress: bool = False,
    arrivals: list[Arrival] | None = None,
    tap: Callable[[Delivery], None] | None = None,
    nodes: Sequence[Callable[[MemoryBus], Callable[[Delivery], None]]] = (),
    manager: Callable[[MemoryBus], ManagerNode] | None = None,
    memo: DecodeMemo | None = None,
) -> RunResult:
    """Play a run with ``config.agents`` agent hosts, all in this process; what it produced.

    ``arrivals`` replaces the Poisson demand with a hand-built scene; ``tap`` sees every payload
    the recorder receives, in delivery order, the V2X messages and frames relayed in a tick each under
    its own key (:mod:`shared.protocol.parts`; used by golden-trace tests to list the messages);
    each of ``nodes`` is given a bus endpoint of its own on the run's network, subscribes with it
    and returns its handler (tests use one to inject forged messages). A strategy with an
    intersection manager (``StrategySpec.manager``) gets a :class:`ManagerNode` on a bus of its own;
    ``manager`` builds it instead (tests: a manager that loses replies, or fails). ``memo``: the
    run's :class:`DecodeMemo` (tests: one that verifies what it keeps).
    """
    config.validate()
    net = MemoryNetwork()
    if memo is None:
        memo = DecodeMemo()  # every node is handed the same bytes: each payload decoded once
    relays = RelayMemo()  # every node that reads the relays gets the same bytes: each expanded once
    rec_bus = net.bus()
    rec = Recorder(config, run_id, keep_trace=keep_trace)
    rec.decode = memo.decode_or_log
    rec.parts.relays = relays
    rec.subscribe(rec_bus)
    clock_bus = net.bus()
    # nothing can fail alone in one process: no checkpoints (tests of takeovers build their own)
    clock = ClockCore(config, clock_bus, run_id, expect_hosts=config.agents, arrivals=arrivals, checkpoints=False)
    clock.decode = memo.decode_or_log
    clock.encode = memo.encode  # what a node publishes, the memo knows decoded: no one decodes it
    clock.start()

    unwrap = PartReader(rec.topics, Violations(log), log, (V2X, FRAME), parts=False)  # the tap's own: counts nothing

    def record(d: Delivery) -> None:
        if tap is not None and isinstance(d, Sample):
            for topic, payload in unwrap.expand(d.topic, d.payload) or ():
                tap(Sample(topic, payload))
        elif tap is not None:
            tap(d)
        rec.handle(d)

    handlers: dict[MemoryBus, Callable[[Delivery], None]] = {clock_bus: clock.handle, rec_bus: record}
    for hid in host_ids(config.agents):
        bus = net.bus()
        host = AgentHost(config, bus, run_id, hid, checkpoints=False)
        host.decode = memo.decode_or_log
        host.encode = memo.encode
        host.parts.relays = relays
        host.start()
        handlers[bus] = host.handle
    if REGISTRY[config.strategy].manager is not None:
        bus = net.bus()
        node = manager(bus) if manager is not None else ManagerNode(config, bus, run_id, checkpoints=False)
        node.decode = memo.decode_or_log
        node.encode = memo.encode
        node.parts.relays = relays
        node.start()
        handlers[bus] = node.handle
    for make in nodes:
        bus = net.bus()
        handlers[bus] = make(bus)
    bar = Progress(rec, enabled=progress)

    def done() -> bool:
        bar.update()
        return rec.done

    with fewer_collections():
        net.pump(handlers, done=done)
    bar.close()
    if not rec.done:
        seen = rec.violations()
        raise RuntimeError(
            "the in-process run stopped before its end (a node is waiting for a message that never came)"
            + (f"; the recorder saw {seen['total']} protocol violation(s) {seen['by_kind']}" if seen["total"] else "")
        )
    return rec.result()
