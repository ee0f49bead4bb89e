"""A run's configuration: the strategy with its parameters, the model, the demand, the seed, the
process layout. The layer above the strategies (it reads their registry) and below the results.

On the command line (``--param NAME=VALUE``) and in serialised configurations (``summary.json``'s
``config``, ``RunInfo``) parameters are *flat*: the model's by their field names
(``standstill_gap_m``), a strategy's as ``<strategy>_<field>`` (``rwa_accept_probability``). Every
registered strategy's parameters are part of every configuration, so a sweep can share them across
its strategies.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from shared.model.bounds import bounded, check_bounds, check_value
from shared.model.channel import ChannelParams
from shared.model.params import ConfigError, ModelParams
from shared.strategies import REGISTRY

#: the owner of the V2X channel's flat parameters (their field names, ``v2x_*``, are their flat names)
CHANNEL = "@channel"

#: flat names that older versions wrote, and what they are now
LEGACY_NAMES = {"rss_lane_order": "lane_order"}


def default_strategy_params() -> dict[str, Any]:
    """Every registered strategy's parameters at their defaults, by strategy name."""
    return {name: spec.params() for name, spec in REGISTRY.items()}


def _flat_fields() -> dict[str, tuple[str | None, dataclasses.Field]]:
    """Flat parameter name → (strategy, :data:`CHANNEL` or None for the model, dataclass field)."""
    out: dict[str, tuple[str | None, dataclasses.Field]] = {f.name: (None, f) for f in dataclasses.fields(ModelParams)}
    out.update({f.name: (CHANNEL, f) for f in dataclasses.fields(ChannelParams)})
    for name, spec in REGISTRY.items():
        for f in dataclasses.fields(spec.params):
            flat = f"{name}_{f.name}"
            if flat in out:
                raise RuntimeError(f"parameter name {flat!r} is taken twice")
            out[flat] = (name, f)
    return out


def param_names() -> list[str]:
    """Every flat parameter name, sorted (for error messages and help)."""
    return sorted(_flat_fields())


def parse_param(name: str, text: str) -> Any:
    """The value of flat parameter ``name`` from its text (``--param NAME=VALUE``): numbers,
    integers, booleans (true/false/1/0), integer or number tuples as comma-separated lists,
    names (text, as is)."""
    name = LEGACY_NAMES.get(name, name)
    fields = _flat_fields()
    if name not in fields:
        raise ConfigError(f"--param takes NAME=VALUE with NAME one of: {', '.join(sorted(fields))}; got {name!r}")
    kind = _field_type(fields[name][1])
    try:
        if kind is bool:
            if text.lower() not in ("true", "false", "1", "0"):
                raise ValueError
            return text.lower() in ("true", "1")
        if kind is int:
            return int(text)
        if kind is str:  # a name, checked by its parameter set's ``validate``
            return text
        if kind is tuple:
            of = float if "float" in str(fields[name][1].type) else int
            return tuple(of(x) for x in text.split(",")) if text else ()
        return float(text)
    except ValueError:
        raise ConfigError(f"--param {name}: not a valid value: {text!r}") from None


_KINDS: dict[str, type] = {"bool": bool, "int": int, "float": float, "tuple": tuple, "str": str}


def _field_type(f: dataclasses.Field) -> type:
    """What a parameter field holds: bool, int, float or tuple (annotations are strings here, as
    every module says ``from __future__ import annotations``)."""
    t = f.type if isinstance(f.type, str) else getattr(typing.get_origin(f.type) or f.type, "__name__", "")
    return _KINDS[t.split("[")[0]]


def split_flat(flat: Mapping[str, Any]) -> tuple[ModelParams, dict[str, Any], ChannelParams]:
    """(model parameters, every strategy's parameters, the channel's) from flat names; unknown
    names are an error."""
    fields = _flat_fields()
    model: dict[str, Any] = {}
    channel: dict[str, Any] = {}
    per: dict[str, dict[str, Any]] = {name: {} for name in REGISTRY}
    unknown = []
    for key, value in flat.items():
        key = LEGACY_NAMES.get(key, key)
        if key not in fields:
            unknown.append(key)
            continue
        owner, f = fields[key]
        if _field_type(f) is tuple and isinstance(value, list):
            value = tuple(value)
        if owner is None:
            value = _model_value(key, f, value)
        (model if owner is None else channel if owner == CHANNEL else per[owner])[f.name] = value
    if unknown:
        raise ConfigError(f"unknown model parameters: {', '.join(sorted(unknown))}")
    try:
        per_strategy = {name: REGISTRY[name].params(**kw) for name, kw in per.items()}
        return ModelParams(**model), per_strategy, ChannelParams(**channel)
    except TypeError as exc:
        raise ConfigError(str(exc)) from None


def _model_value(name: str, f: dataclasses.Field, value: Any) -> Any:
    """Flat model parameter ``name``'s ``value`` as :class:`ModelParams` holds it: a number for a
    float field as a float.

    ModelParams is compiled (setup.py): its float fields are C doubles, which would take ``True``
    as 1.0, and turn an int into a float, without a word. So a bool or a non-number there is refused
    here, naming the parameter as :func:`check_bounds` would, and an int is made a float here in
    either build, so that a pure and a compiled run record the same configuration."""
    if _field_type(f) is not float:
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        check_value(name, f, value)  # refuses it, naming its range
        raise ConfigError(f"{name} must be a number, got {value!r}")
    return float(value)


def flatten(
    model: ModelParams, strategy_params: Mapping[str, Any], channel: ChannelParams | None = None
) -> dict[str, Any]:
    """The flat form of :func:`split_flat` (tuples as lists, for JSON)."""
    d: dict[str, Any] = {}
    for f in dataclasses.fields(model):
        d[f.name] = getattr(model, f.name)
    for f in dataclasses.fields(ChannelParams):
        d[f.name] = getattr(channel or ChannelParams(), f.name)
    for name, params in strategy_params.items():
        for f in dataclasses.fields(params):
            d[f"{name}_{f.name}"] = getattr(params, f.name)
    return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


@dataclass(frozen=True)
class RunConfig:
    """One run: a strategy, a demand, a seed, and how the run is laid out on processes."""

    strategy: str = "rss"
    rate_veh_per_lane_h: float = bounded(200.0, 0.0, 3600.0)  # lambda, Poisson arrivals per inbound lane
    duration_s: float = bounded(1200.0, 0.0, 24 * 3600.0, low_open=True)  # demand window (paper: 20 minutes)
    seed: int = bounded(1, 0, 2**63 - 1)
    agents: int = bounded(2, 1, 64)  # vehicle-agent processes
    #: After the demand window, keep running until every vehicle has exited, but at most this
    #: long (s). A run cut short reports ``avg_delay_all_s`` as a lower bound.
    max_drain_s: float = bounded(1800.0, 0.0, 24 * 3600.0)
    model: ModelParams = field(default_factory=ModelParams)
    #: every registered strategy's own parameters, by name (the run's strategy reads its own)
    strategy_params: Mapping[str, Any] = field(default_factory=default_strategy_params)
    #: the V2X channel (off by default: every message reaches its receivers in the next tick)
    channel: ChannelParams = field(default_factory=ChannelParams)

    @property
    def params(self) -> Any:
        """The run's strategy's own parameters, with what follows the channel (a parameter set's
        ``for_channel``: e.g. ``mcts_channel_delay_ticks = -1``) set from :attr:`channel`."""
        params = self.strategy_params[self.strategy]
        for_channel = getattr(params, "for_channel", None)
        return params if for_channel is None else for_channel(self.channel.max_delay_ticks)

    def validate(self) -> RunConfig:
        if self.strategy not in REGISTRY:
            raise ConfigError(f"unknown strategy {self.strategy!r}; choose one of {', '.join(REGISTRY)}")
        check_bounds(self)  # the run's own settings (docs/parameters.md), before anything is sized
        if not isinstance(self.model, ModelParams):
            raise ConfigError("model parameters must be a ModelParams")
        self.model.validate()
        if set(self.strategy_params) != set(REGISTRY):
            raise ConfigError(f"parameters for strategies {sorted(self.strategy_params)}, expected {list(REGISTRY)}")
        for name, params in self.strategy_params.items():
            if not isinstance(params, REGISTRY[name].params):
                raise ConfigError(f"parameters of {name} must be a {REGISTRY[name].params.__name__}")
            check_bounds(params, f"{name}_")  # named by their flat names (sumo_priority_tau_s)
            params.validate(self.model)
        if not isinstance(self.channel, ChannelParams):
            raise ConfigError("the channel's parameters must be a ChannelParams")
        self.channel.validate()
        self.params.validate(self.model)  # as the run's strategy gets them: with the channel's delay
        check_channel = getattr(self.params, "check_channel", None)
        if check_channel is not None:  # a strategy that needs some channel (zsr: the ideal one)
            check_channel(self.channel)
        return self

    @property
    def n_demand_ticks(self) -> int:
        return int(round(self.duration_s / self.model.dt_s))

    @property
    def n_max_ticks(self) -> int:
        return int(round((self.duration_s + self.max_drain_s) / self.model.dt_s))

    def with_params(self, flat: Mapping[str, Any]) -> RunConfig:
        """This configuration with some flat parameters replaced."""
        model, per, channel = split_flat({**flatten(self.model, self.strategy_params, self.channel), **flat})
        return dataclasses.replace(self, model=model, strategy_params=per, channel=channel)

    def to_dict(self) -> dict[str, Any]:
        d = {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if f.name not in ("model", "strategy_params", "channel")
        }
        d["model"] = flatten(self.model, self.strategy_params, self.channel)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunConfig:
        d = dict(d)
        model, per, channel = split_flat(dict(d.pop("model", {}) or {}))
        known = {f.name for f in dataclasses.fields(cls)} - {"model", "strategy_params", "channel"}
        unknown = set(d) - known
        if unknown:
            raise ConfigError(f"unknown run settings: {', '.join(sorted(unknown))}")
        return cls(model=model, strategy_params=per, channel=channel, **d).validate()
