"""The one list of strategies: everything else — the CLI's choices, the settings' check, the
configuration's parameters, the summary's counts, the report's order — reads it from here.

A strategy is a :class:`StrategySpec`: its name, how to build it, the dataclass of its own
parameters (flat names ``<name>_<field>`` on the command line and in configurations), the
junction-entry notes its runs count in ``summary.json``, and the body class of each V2X kind it
sends (its folder's ``bodies.py``). Adding a strategy is one folder under
``shared/strategies/`` exporting a ``SPEC`` and one line in ``shared/strategies/__init__.py``
(docs/architecture.md, "Adding a strategy").
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, MutableMapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

from shared.model.geometry import World
from shared.model.params import ModelParams
from shared.protocol.bodies import Body
from shared.strategies.base import Manager, Strategy


class StrategyParams(Protocol):
    """What a strategy's parameters are: a frozen dataclass (fields with defaults, units in their
    names) that checks itself against the model's parameters."""

    __dataclass_fields__: ClassVar[dict[str, Any]]

    def validate(self, model: ModelParams) -> Any: ...


@dataclass(frozen=True)
class NoParams:
    """The parameters of a strategy that has none of its own."""

    def validate(self, model: ModelParams) -> NoParams:
        return self


@dataclass(frozen=True)
class StrategySpec:
    name: str  # as given to --strategy; a lower-case word
    #: builds the strategy for a world and the strategy's own parameters
    build: Callable[[World, Any], Strategy]
    #: frozen dataclass of the strategy's own parameters, with defaults and ``validate(model)``
    params: type[StrategyParams]
    summary: str  # one line: who enters the junction when, and what it communicates
    #: summary.json key → junction-entry note (``Decision.note``) or tick note (``Decision.tick_note``)
    #: whose occurrences it counts
    counts: Mapping[str, str] = field(default_factory=dict)
    #: a reference, not a strategy (the overpass floor): bodies of different inbound lanes may
    #: overlap by design, so the safety checker reports those apart and the run is never unsafe
    #: for them; everything else it checks still fails the run
    reference: bool = False
    #: who plays it: "agents" (rowsim's vehicle agents) or "sumo" (SUMO on the same demand,
    #: ``rowsim.sumo``: an external baseline, whose safety verdict is a finding about it)
    engine: str = "agents"
    #: V2X kind → its body class (``shared.protocol.bodies.kinds``): what the agent decodes an
    #: inbox with before ``decide``; a message of any other kind is dropped. Empty: no V2X.
    bodies: Mapping[str, type[Body]] = field(default_factory=dict)
    #: builds the strategy's intersection manager (``base.Manager``) for a world and the strategy's
    #: own parameters, or None: no infrastructure. With one, every run of the strategy has an
    #: intersection-manager process (``services/intersection_manager``) as a lockstep participant:
    #: the clock lists it in every tick and waits for its frame, the run fails if it fails.
    manager: Callable[[World, Any], Manager] | None = None


class Registry(MutableMapping[str, StrategySpec]):
    """Strategies by name, in the order they were listed (the order of tables and figures).

    Mutable only so that a test can plant a strategy for its duration (``monkeypatch.setitem``).
    """

    def __init__(self, *specs: StrategySpec):
        self._specs: dict[str, StrategySpec] = {}
        for spec in specs:
            if spec.name in self._specs or not spec.name.isidentifier():
                raise ValueError(f"strategy names must be unique identifiers, got {spec.name!r}")
            self[spec.name] = spec

    def __getitem__(self, name: str) -> StrategySpec:
        try:
            return self._specs[name]
        except KeyError:
            raise KeyError(f"unknown strategy {name!r}; known: {', '.join(self._specs)}") from None

    def __setitem__(self, name: str, spec: StrategySpec) -> None:
        if name != spec.name:
            raise ValueError(f"strategy {spec.name!r} registered as {name!r}")
        self._specs[name] = spec

    def __delitem__(self, name: str) -> None:
        del self._specs[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._specs)

    def __len__(self) -> int:
        return len(self._specs)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._specs)

    def played_by(self, engine: str) -> tuple[str, ...]:
        """The names of the strategies ``engine`` plays ("agents" or "sumo"), in order."""
        return tuple(n for n, s in self._specs.items() if s.engine == engine)

    def counts(self) -> dict[str, str]:
        """Every summary count of every strategy (summary key → note), in registry order, so that
        every summary carries the same keys whatever its strategy."""
        return {key: note for spec in self._specs.values() for key, note in spec.counts.items()}
