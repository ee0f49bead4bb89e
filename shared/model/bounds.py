"""Physical bounds of parameters: a range in a dataclass field's metadata, and one checker.

A parameter dataclass (``ModelParams``, each strategy's ``params.py``, a run's own settings in
``RunConfig``) declares a numeric field with :func:`bounded` instead of a bare default::

    vehicle_length_m: float = bounded(3.5, 1.0, 20.0)             # [1, 20] m
    dt_s: float = bounded(0.1, 0.01, 1.0)                         # [0.01, 1] s
    reaction_time_s: float = bounded(1.0, 0.0, 5.0, low_open=True)  # (0, 5] s
    iterations: int = bounded(200, 1, 100_000)                    # an integer in [1, 100000]

and calls :func:`check_bounds` first thing in its ``validate``, before any other check and long
before anything is sized from the values. The checker refuses, naming the parameter (with the
prefix the caller gives: ``aim_`` for AIM's fields) and its range: a value outside the range, NaN
or ±inf, a bool where a number is wanted, a float where an integer is wanted (``int`` fields:
the field's annotation says ``int``), and a non-bool in a ``bool`` field. Fields without bounds
are left to the dataclass's own checks (tuples such as ``lane_order``); :func:`unbounded_fields`
lists the numeric ones, so that a test can insist every numeric parameter has a range.

The ranges are sanity limits — what a road vehicle, a junction and a time step can physically
be — not the range the model was validated over; docs/parameters.md lists them
(``python -m rowsim.parameters`` writes it, ``tests/unit/test_bounds.py`` checks it is current).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

#: the field-metadata key that holds a :class:`Bounds`
KEY = "bounds"


class ConfigError(ValueError):
    """A configuration value is out of range or of the wrong kind."""


@dataclass(frozen=True)
class Bounds:
    """A closed or half-open interval ``[low, high]`` (``low_open``: ``(low, high]``), in the
    field's unit (the suffix of its name)."""

    low: float
    high: float
    low_open: bool = False

    def contains(self, value: float) -> bool:
        above = value > self.low if self.low_open else value >= self.low
        return above and value <= self.high  # False for NaN

    def text(self, unit: str = "") -> str:
        """``[0.01, 1] s``, ``(0, 5] s``."""
        interval = f"{'(' if self.low_open else '['}{_number(self.low)}, {_number(self.high)}]"
        return f"{interval} {unit}".rstrip()


def _number(x: float) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


def bounded(default: Any, low: float, high: float, *, low_open: bool = False) -> Any:
    """A dataclass field with ``default`` and the range it must lie in (:class:`Bounds`)."""
    if not Bounds(low, high, low_open).contains(default):
        raise ValueError(f"default {default!r} outside its own range")
    return dataclasses.field(default=default, metadata={KEY: Bounds(low, high, low_open)})


def bounds_of(f: dataclasses.Field) -> Bounds | None:
    return f.metadata.get(KEY)


UNITS = (("_mps2", "m/s²"), ("_mps", "m/s"), ("_m", "m"), ("_s", "s"), ("_veh_per_lane_h", "veh/(lane·h)"))


def unit_of(name: str) -> str:
    """The unit a parameter's name ends with (``_m``: m, ``_mps2``: m/s², …), or ''."""
    return next((unit for suffix, unit in UNITS if name.endswith(suffix)), "")


def kind_of(f: dataclasses.Field) -> str:
    """ "int", "float", "bool" or another annotation's name (annotations are strings here)."""
    t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    return t.split("[")[0].split("|")[0].strip()


def describe(name: str, f: dataclasses.Field) -> str:
    """What ``name`` must be: ``an integer in [1, 64]``, ``a number in (0, 5] s``."""
    b = bounds_of(f)
    what = "an integer" if kind_of(f) == "int" else "a number"
    return what if b is None else f"{what} in {b.text(unit_of(name))}"


def check_value(name: str, f: dataclasses.Field, value: Any) -> None:
    """Raise :class:`ConfigError` naming ``name`` and its range if ``value`` does not fit ``f``."""
    kind = kind_of(f)
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{name} must be true or false, got {value!r}")
        return
    b = bounds_of(f)
    if b is None:
        return
    if kind == "int":
        ok = isinstance(value, int) and not isinstance(value, bool)
    else:
        ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or not b.contains(value):
        raise ConfigError(f"{name} must be {describe(name, f)}, got {value!r}")


def check_bounds(obj: Any, prefix: str = "") -> None:
    """Check every bounded (and every bool) field of dataclass instance ``obj``; the error names
    the field as ``prefix + field name`` (its flat name: ``aim_tile_m``)."""
    for f in dataclasses.fields(obj):
        check_value(prefix + f.name, f, getattr(obj, f.name))


def unbounded_fields(cls: type) -> list[str]:
    """The int and float fields of dataclass ``cls`` that have no bounds."""
    return [f.name for f in dataclasses.fields(cls) if kind_of(f) in ("int", "float") and bounds_of(f) is None]
