"""Checkers of decoded msgpack values, shared by the envelope codec (:mod:`.messages`) and the
typed V2X bodies (:mod:`.bodies`).

Each checker takes the value and what it is (for the error) and returns the value as its field
holds it, or raises :class:`MessageError`. They are exact: a boolean is not an integer, an
integer must fit in 64 signed bits, a float must be finite, an array is a tuple (msgpack decoded
with ``use_list=False``), a lane is an inbound lane and a movement one of S, L, R.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Final

from shared.model.geometry import INBOUND_LANES, MOVEMENTS

INT64_MIN: Final = -(1 << 63)
INT64_MAX: Final = (1 << 63) - 1
#: integers within ±2⁶⁰ are machine words in compiled code (mypyc's short ints): a bound of that
#: size is compared natively, where INT64_MAX, beyond them, makes every comparison a call
_SHORT_BOUND: Final = 1 << 60

#: ``check(value, what) -> value as the field holds it``; raises MessageError
Checker = Callable[[Any, str], Any]


class MessageError(ValueError):
    """A payload that is not a valid message of this schema."""


def show(x: Any, limit: int = 80) -> str:
    """``repr(x)``, cut short: a forged value may be of any size."""
    r = repr(x)
    return r if len(r) <= limit else r[: limit - 3] + "..."


def number(x: Any, what: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise MessageError(f"{what} must be a finite number, got {show(x)}")
    return float(x)


def integer(x: Any, what: str) -> int:
    if type(x) is int:  # (not a bool: its type is bool) the common case, a tick, an id, a count
        i: int = x
        if -_SHORT_BOUND <= i <= _SHORT_BOUND:  # within 64 bits
            return i
    if isinstance(x, bool) or not isinstance(x, int) or not INT64_MIN <= x <= INT64_MAX:
        raise MessageError(f"{what} must be an integer of 64 bits, got {show(x)}")
    return x


def string(x: Any, what: str) -> str:
    if not isinstance(x, str):
        raise MessageError(f"{what} must be a string, got {show(x)}")
    return x


def boolean(x: Any, what: str) -> bool:
    if not isinstance(x, bool):
        raise MessageError(f"{what} must be a boolean, got {show(x)}")
    return x


def binary(x: Any, what: str) -> bytes:
    if not isinstance(x, bytes):
        raise MessageError(f"{what} must be bytes, got {type(x).__name__}")
    return x


def array(x: Any, what: str, n: int | None = None) -> tuple:
    if not isinstance(x, tuple) or (n is not None and len(x) != n):
        raise MessageError(f"{what} must be an array" + (f" of {n}" if n is not None else "") + f", got {show(x)}")
    return x


def lane(x: Any, what: str) -> int:
    if type(x) is not int or x not in INBOUND_LANES:
        raise MessageError(f"{what} must be an inbound lane {INBOUND_LANES}, got {show(x)}")
    return x


def movement(x: Any, what: str) -> str:
    if type(x) is not str or x not in MOVEMENTS:
        raise MessageError(f"{what} must be a movement {MOVEMENTS}, got {show(x)}")
    return x


def vehicle_id(x: Any, what: str) -> int:
    if integer(x, what) < 0:
        raise MessageError(f"{what} must be a vehicle id (>= 0), got {show(x)}")
    return x


def one_of(values: tuple) -> Checker:
    """A checker of a value that must be one of ``values`` (of their exact types)."""
    allowed = {(type(v), v) for v in values}

    def check(x: Any, what: str) -> Any:
        if (type(x), x) not in allowed:
            raise MessageError(f"{what} must be one of {values}, got {show(x)}")
        return x

    return check


def at_least(lo: float, below: float) -> Checker:
    """A checker of a finite number in [lo, below)."""

    def check(x: Any, what: str) -> float:
        v = number(x, what)
        if not lo <= v < below:
            raise MessageError(f"{what} must be in [{lo}, {below}), got {show(x)}")
        return v

    return check


def structure(make: Callable[..., Any], *checks: Checker) -> Checker:
    """A checker of an array of exactly ``len(checks)`` items, each checked in turn, built into
    ``make(*items)`` (e.g. a NamedTuple)."""
    n = len(checks)

    def check(x: Any, what: str) -> Any:
        array(x, what, n)
        return make(*[c(v, what) for c, v in zip(checks, x)])  # a list, not a generator: cheaper compiled

    return check


def array_of(item: Checker) -> Checker:
    """A checker of an array (of any length) whose every item passes ``item``."""

    def check(x: Any, what: str) -> tuple:
        array(x, what)
        w = what + " item"
        return tuple([item(v, w) for v in x])

    return check
