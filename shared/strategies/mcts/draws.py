"""The tree search's random draws, taken from the planner's stream in blocks (issue 16, speed).

A search makes thousands of scalar draws — ``random()`` and ``integers(n)`` on a numpy
``Generator`` — and each scalar call into numpy costs about a microsecond, more than the
rollout step it decides. :class:`Draws` takes the stream's raw 64-bit outputs a block at a time
(``PCG64.random_raw``) and turns them into exactly the values those calls would have returned,
by numpy's own rules (numpy/random/src/distributions, ``random_standard_uniform`` and
``random_bounded_uint64_fill``):

* ``random()``: one raw output x, ``(x >> 11) · 2⁻⁵³`` (PCG64's ``next_double``);
* ``integers(n)``, 1 ≤ n ≤ 2³²: none for n = 1; else Lemire's bounded draw on 32-bit halves —
  ``m = u · n`` with u the next 32-bit value, redrawn while ``m mod 2³²`` is below
  ``(2³² − n) mod n``, the result ``m >> 32`` — where a 32-bit value is the low half of a new raw
  output, whose high half is kept for the next one (PCG64's ``has_uint32`` / ``uinteger``);
  n = 2³² takes a 32-bit value as it is.

:meth:`Draws.close` puts the stream where those calls would have left it — as many raw outputs
on, the same half kept — so a search through :class:`Draws` gives the same orders and leaves the
same stream as one through the ``Generator`` (tests/unit/test_draws.py compares them on random
sequences of calls, every value and the state after). Only PCG64, the bit generator of every
stream of a run (``shared.model.demand.stream``), is taken.
"""

from __future__ import annotations

from typing import Any, Final

import numpy as np

_MASK32: Final = 0xFFFFFFFF
#: 2⁻⁵³: a raw output's top 53 bits as a double in [0, 1)
_TO_DOUBLE: Final = 1.0 / 9007199254740992.0
#: 2⁻⁸: a raw output's top byte as a double in [0, 1)
_BYTE: Final = 1.0 / 256.0
#: raw outputs taken first unless told (the block doubles each time it runs out: at most twice
#: as many taken as used, plus the first block; close puts back what was not used)
FIRST_BLOCK = 1024


class Draws:
    """``random()`` and ``integers(n)`` of ``rng`` (a numpy Generator over PCG64), drawn in
    blocks, the first of ``first_block`` raw outputs (each random() takes one, each integers(n)
    about half of one: a good guess of the draws to come saves drawing unused ones); nothing
    else may draw from ``rng`` until :meth:`close`."""

    def __init__(self, rng: np.random.Generator, first_block: int = FIRST_BLOCK):
        bg = rng.bit_generator
        if not isinstance(bg, np.random.PCG64):
            raise TypeError(f"Draws follows PCG64's rules only, not {type(bg).__name__}")
        self._bg: np.random.PCG64 = bg
        self._start: Any = bg.state  # the stream as it was (PCG64.state: its state dict)
        self._has32: int = int(self._start["has_uint32"])
        self._u32: int = int(self._start["uinteger"])
        #: the block's raw outputs, 8 little-endian bytes each: read a byte at a time (compiled,
        #: no Python object per output, none for those not used)
        self._raw = b""
        self._pos = 0  # the next raw output's first byte
        self._taken = 0  # raw outputs of the blocks before this one
        self._block = max(first_block, 1)

    def _refill(self) -> None:
        self._taken += len(self._raw) // 8
        self._raw = self._bg.random_raw(self._block).astype("<u8", copy=False).tobytes()
        self._pos = 0
        self._block *= 2

    def random(self) -> float:
        """As ``Generator.random()``: a double in [0, 1)."""
        if self._pos == len(self._raw):
            self._refill()
        b, p = self._raw, self._pos
        self._pos = p + 8
        # the raw output's top 53 bits (x >> 11), exactly a double
        top = (
            (b[p + 1] >> 3)
            | (b[p + 2] << 5)
            | (b[p + 3] << 13)
            | (b[p + 4] << 21)
            | (b[p + 5] << 29)
            | (b[p + 6] << 37)
            | (b[p + 7] << 45)
        )
        return top * _TO_DOUBLE

    def random_at_least(self, p: float) -> bool:
        """As ``Generator.random() >= p``, the draw taken: the raw output's top byte b puts the
        draw in [b/256, (b+1)/256), which decides the comparison unless p is inside (both
        bounds exact doubles); else as :meth:`random`."""
        if self._pos == len(self._raw):
            self._refill()
        b, pos = self._raw, self._pos
        top = b[pos + 7]
        if top * _BYTE >= p:
            self._pos = pos + 8
            return True
        if (top + 1) * _BYTE <= p:
            self._pos = pos + 8
            return False
        return self.random() >= p

    def _next32(self) -> int:
        if self._has32:
            self._has32 = 0
            return self._u32
        if self._pos == len(self._raw):
            self._refill()
        b, p = self._raw, self._pos
        self._pos = p + 8
        self._has32 = 1
        self._u32 = b[p + 4] | (b[p + 5] << 8) | (b[p + 6] << 16) | (b[p + 7] << 24)
        return b[p] | (b[p + 1] << 8) | (b[p + 2] << 16) | (b[p + 3] << 24)

    def integers(self, n: int) -> int:
        """As ``int(Generator.integers(n))``: an integer in [0, n), 1 ≤ n ≤ 2³²."""
        if n == 1:
            return 0
        if n == _MASK32 + 1:
            return self._next32()
        if not 1 < n <= _MASK32:
            raise ValueError(f"Draws.integers takes 1 <= n <= 2**32, got {n}")
        m = self._next32() * n
        left = m & _MASK32
        if left < n:
            threshold = (_MASK32 - (n - 1)) % n
            while left < threshold:
                m = self._next32() * n
                left = m & _MASK32
        return m >> 32

    def close(self) -> None:
        """Leave ``rng`` as the same calls on it would have: the raw outputs used taken, the
        32-bit half kept, the rest of the blocks put back."""
        bg = self._bg
        bg.state = self._start
        bg.advance(self._taken + self._pos // 8)
        state = bg.state
        state["has_uint32"] = self._has32
        state["uinteger"] = self._u32
        bg.state = state
        # from here on, draws continue the stream (and a second close changes nothing)
        self._start = state
        self._raw = b""
        self._taken = self._pos = 0
