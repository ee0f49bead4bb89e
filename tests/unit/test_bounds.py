"""Every parameter has a physical range, checked before a run allocates anything (issue 17):
the mechanism (``shared.model.bounds``), every parameter of every set, and docs/parameters.md."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from rowsim.parameters import markdown
from shared.config import RunConfig
from shared.model.bounds import (
    Bounds,
    ConfigError,
    bounded,
    bounds_of,
    check_bounds,
    check_value,
    kind_of,
    unbounded_fields,
)
from shared.model.channel import ChannelParams
from shared.model.params import ModelParams
from shared.strategies import REGISTRY

ROOT = Path(__file__).resolve().parents[2]

#: (flat-name prefix, dataclass) of every parameter set a run holds
SETS = [
    ("", RunConfig),
    ("", ModelParams),
    ("", ChannelParams),
    *((f"{name}_", spec.params) for name, spec in REGISTRY.items()),
]


def bounded_flat_fields() -> list[tuple[str, str, dataclasses.Field]]:
    """(set, flat name, field) of every bounded field of every set."""
    return [(cls.__name__, prefix + f.name, f) for prefix, cls in SETS for f in dataclasses.fields(cls) if bounds_of(f)]


def config_with(set_name: str, flat: str, value) -> RunConfig:
    """The default configuration with one parameter set to ``value`` (no check on the way)."""
    if set_name == "RunConfig":
        return dataclasses.replace(RunConfig(), **{flat: value})
    return RunConfig().with_params({flat: value})


def outside(b: Bounds, integer: bool) -> list[float]:
    """Values just outside ``b``: below its low end (or at it, if open), above its high end."""
    step = 1 if integer else max(abs(b.low), abs(b.high), 1.0) * 1e-9
    return [b.low if b.low_open else b.low - step, b.high + step]


@pytest.mark.parametrize("prefix, cls", SETS, ids=[c.__name__ for _, c in SETS])
def test_every_numeric_parameter_has_a_range(prefix, cls):
    assert unbounded_fields(cls) == []


@pytest.mark.parametrize("set_name, flat, f", bounded_flat_fields(), ids=lambda x: x if isinstance(x, str) else "")
def test_a_value_outside_the_range_is_refused_naming_the_parameter_and_its_range(set_name, flat, f):
    b = bounds_of(f)
    integer = kind_of(f) == "int"
    bad = [*outside(b, integer), math.nan, math.inf, -math.inf, True] + ([b.low + 0.5] if integer else [])
    for value in bad:
        with pytest.raises(ConfigError) as err:
            config_with(set_name, flat, value).validate()
        assert flat in str(err.value) and b.text() in str(err.value), (value, str(err.value))


@pytest.mark.parametrize("set_name, flat, f", bounded_flat_fields(), ids=lambda x: x if isinstance(x, str) else "")
def test_the_ends_of_a_range_pass_its_own_check(set_name, flat, f):
    b = bounds_of(f)
    for value in [b.high] if b.low_open else [b.low, b.high]:
        check_value(flat, f, value)  # the other checks (the geometry's tangency, ...) may still refuse it


def test_the_defaults_are_inside_their_ranges():
    RunConfig().validate()


def test_the_issues_examples_are_refused_before_a_run():
    for flat, value, text in [
        ("vehicle_length_m", 1e9, "vehicle_length_m must be a number in [1, 20] m"),
        ("dt_s", 1e-300, "dt_s must be a number in [0.01, 1] s"),
        ("accel_max_mps2", 1e308, "accel_max_mps2 must be a number in [0.1, 10] m/s²"),
    ]:
        with pytest.raises(ConfigError, match=text.replace("[", r"\[").replace("]", r"\]")):
            RunConfig().with_params({flat: value}).validate()


def test_a_float_in_an_integer_field_and_a_number_in_a_bool_field_are_refused():
    with pytest.raises(ConfigError, match=r"mcts_iterations must be an integer in \[1, 100000\], got 2.5"):
        RunConfig().with_params({"mcts_iterations": 2.5}).validate()
    with pytest.raises(ConfigError, match="rss_stop_before_entry must be true or false, got 1"):
        RunConfig().with_params({"rss_stop_before_entry": 1}).validate()


def test_bounded_refuses_a_default_outside_its_own_range():
    with pytest.raises(ValueError, match="outside its own range"):
        bounded(0.0, 0.0, 1.0, low_open=True)


def test_a_new_parameter_set_gets_the_same_checks():
    """What a new set (the V2X channel's, say) does to be checked: fields from ``bounded``, and
    ``check_bounds(self, prefix)`` in its ``validate``."""

    @dataclasses.dataclass(frozen=True)
    class Channel:
        loss_probability: float = bounded(0.0, 0.0, 1.0)
        latency_s: float = bounded(0.0, 0.0, 5.0)

    check_bounds(Channel())
    with pytest.raises(ConfigError, match=r"channel_latency_s must be a number in \[0, 5\] s, got 10"):
        check_bounds(Channel(latency_s=10), "channel_")
    assert unbounded_fields(Channel) == []


def test_docs_parameters_md_is_generated_from_the_code():
    regenerate = "python -m rowsim.parameters > docs/parameters.md"
    assert (ROOT / "docs/parameters.md").read_text() == markdown(), f"out of date: {regenerate}"


def test_a_model_number_given_as_an_int_is_held_as_a_float_in_either_build():
    """ModelParams is compiled (its float fields are C doubles): the configuration makes an int a
    float on the way in, so that a pure and a compiled run record the same value."""
    model = RunConfig().with_params({"vehicle_length_m": 4}).model
    assert type(model.vehicle_length_m) is float and model.vehicle_length_m == 4.0
    with pytest.raises(ConfigError, match="vehicle_length_m must be a number in"):
        RunConfig().with_params({"vehicle_length_m": "4"})
