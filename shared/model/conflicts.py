"""The conflict table of SPEC §2, derived from the footprints rather than typed in.

For every pair of movements from different inbound lanes, each path is sampled finely; the body of
one vehicle is tested (separating axes) against the bodies of the other at every sample where the
other touches the junction. Where any test hits, the two paths **conflict**, and the interval of
front-bumper arc length on each path over which its body can overlap the other's swept area is
recorded, together with the conflict point: where the centrelines cross, or where they merge onto
a shared outbound lane.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from shared.model.geometry import INBOUND_LANES, MOVEMENTS, Path, World, overlapping_samples
from shared.model.params import ModelParams
from shared.model.table_cache import cached

SAMPLE_M = 0.1  # sampling step along each path (m); intervals are rounded outward by one step

Movement = tuple[int, str]  # (inbound lane, movement)


@dataclass(frozen=True)
class Conflict:
    a: Movement
    b: Movement
    #: "cross": centrelines cross inside the junction; "merge": same outbound lane (the point is
    #: where both join it); "near": bodies can touch although the centrelines never meet (the point
    #: is their closest approach)
    kind: str
    a_interval: tuple[float, float]  # s of a's front where a's body can overlap b's (m)
    b_interval: tuple[float, float]
    a_point_s: float  # arc length of the conflict point on a's centreline (m)
    b_point_s: float
    point_xy: tuple[float, float]

    def flipped(self) -> Conflict:
        return Conflict(
            self.b, self.a, self.kind, self.b_interval, self.a_interval, self.b_point_s, self.a_point_s, self.point_xy
        )


def _samples(lo: float, hi: float) -> np.ndarray:
    return np.arange(lo, hi + SAMPLE_M / 2, SAMPLE_M)


def _conflict(pa: Path, pb: Path, world: World) -> Conflict | None:
    L = world.params.vehicle_length_m
    # a over a generous stretch around the junction; b only where its body touches the junction
    sa = _samples(pa.s_entry - L, world.junction_occupancy(pa.lane_in, pa.movement)[1] + 2 * L)
    sb = _samples(*world.junction_occupancy(pb.lane_in, pb.movement))
    ia, jb = overlapping_samples(pa, sa, pb, sb, margin=1e-9)
    if len(ia) == 0:
        return None
    a_int = (float(sa[ia].min() - SAMPLE_M), float(sa[ia].max() + SAMPLE_M))
    b_int = (float(sb[jb].min() - SAMPLE_M), float(sb[jb].max() + SAMPLE_M))
    if pa.lane_out == pb.lane_out:
        kind, a_pt, b_pt = "merge", pa.s_exit, pb.s_exit
        x, y, _ = pa.pose_at(a_pt)
    else:
        kind = "cross"
        ta = np.arange(pa.s_entry, pa.s_exit, 0.001)
        tb = np.arange(pb.s_entry, pb.s_exit, 0.001)
        ax, ay, _ = pa.pose(ta)
        bx, by, _ = pb.pose(tb)
        # coarse-to-fine nearest approach of the two centrelines
        step = 50
        dd = (ax[::step, None] - bx[None, ::step]) ** 2 + (ay[::step, None] - by[None, ::step]) ** 2
        ci, cj = np.unravel_index(np.argmin(dd), dd.shape)
        ra = slice(max(0, (ci - 1) * step), (ci + 2) * step)
        rb = slice(max(0, (cj - 1) * step), (cj + 2) * step)
        dd = (ax[ra, None] - bx[None, rb]) ** 2 + (ay[ra, None] - by[None, rb]) ** 2
        fi, fj = np.unravel_index(np.argmin(dd), dd.shape)
        a_pt, b_pt = float(ta[ra][fi]), float(tb[rb][fj])
        if dd[fi, fj] > 1e-4:  # bodies can touch although the centrelines never meet
            kind = "near"
        x, y = 0.5 * (ax[ra][fi] + bx[rb][fj]), 0.5 * (ay[ra][fi] + by[rb][fj])
    return Conflict(
        (pa.lane_in, pa.movement),
        (pb.lane_in, pb.movement),
        kind,
        a_int,
        b_int,
        round(a_pt, 3),
        round(b_pt, 3),
        (round(float(x), 3), round(float(y), 3)),
    )


ConflictTable = dict[tuple[Movement, Movement], Conflict]

#: the modules whose source the table is computed by (the key of its cache file)
_COMPUTED_BY = ("shared.model.conflicts", "shared.model.geometry", "shared.model.params")
_KINDS = ("cross", "merge", "near")


@lru_cache(maxsize=4)
def conflict_table(params: ModelParams) -> ConflictTable:
    """Every conflicting ordered pair of movements from different inbound lanes: computed once
    per parameter set and source (:func:`compute_conflict_table`, about 0.5 s of CPU) and kept on
    disk (``shared.model.table_cache``), then once per process."""
    return cached(
        "conflict_table", params, _COMPUTED_BY, lambda: compute_conflict_table(params), encode_table, decode_table
    )


def encode_table(table: ConflictTable) -> list[list[Any]]:
    """The table as msgpack-able rows, in its order: a's lane and movement, b's, the kind, a's
    and b's interval, a's and b's conflict point (m) and the point's x, y (m)."""
    return [
        [*c.a, *c.b, c.kind, *c.a_interval, *c.b_interval, c.a_point_s, c.b_point_s, *c.point_xy]
        for c in table.values()
    ]


def decode_table(rows: Any) -> ConflictTable:
    """Inverse of :func:`encode_table`; ValueError or TypeError on rows it did not write."""
    if not isinstance(rows, list):
        raise TypeError("rows must be a list")
    table: ConflictTable = {}
    for row in rows:
        if not isinstance(row, list) or len(row) != 13:
            raise ValueError(f"a row of 13 fields expected, got {row!r}")
        lane_a, mv_a, lane_b, mv_b, kind = row[:5]
        numbers = row[5:]
        if not all(type(lane) is int for lane in (lane_a, lane_b)) or not all(type(x) is float for x in numbers):
            raise TypeError(f"lanes must be ints and the rest floats: {row!r}")
        if mv_a not in MOVEMENTS or mv_b not in MOVEMENTS or kind not in _KINDS:
            raise ValueError(f"unknown movement or kind: {row!r}")
        a_lo, a_hi, b_lo, b_hi, a_pt, b_pt, x, y = numbers
        c = Conflict((lane_a, mv_a), (lane_b, mv_b), kind, (a_lo, a_hi), (b_lo, b_hi), a_pt, b_pt, (x, y))
        table[(c.a, c.b)] = c
    if len(table) != len(rows):
        raise ValueError("a pair of movements twice")
    return table


def compute_conflict_table(params: ModelParams) -> ConflictTable:
    """:func:`conflict_table` computed from the paths, without its cache (the paths' facts of
    :class:`World` may still come from theirs: ``ROWSIM_CACHE_DIR=off`` for none)."""
    world = World(params)
    moves = [(lane, mv) for lane in INBOUND_LANES for mv in MOVEMENTS]
    table: ConflictTable = {}
    for ia, a in enumerate(moves):
        for b in moves[ia + 1 :]:
            if a[0] == b[0]:
                continue
            c = _conflict(world.path(*a), world.path(*b), world)
            if c is not None:
                # recompute from b's side so that both intervals are exact for their own sampling
                cb = _conflict(world.path(*b), world.path(*a), world)
                assert cb is not None  # overlap is symmetric
                c = Conflict(
                    a,
                    b,
                    c.kind,
                    _hull(c.a_interval, cb.b_interval),
                    _hull(c.b_interval, cb.a_interval),
                    c.a_point_s,
                    c.b_point_s,
                    c.point_xy,
                )
                table[(a, b)] = c
                table[(b, a)] = c.flipped()
    return table


def _hull(x: tuple[float, float], y: tuple[float, float]) -> tuple[float, float]:
    return (min(x[0], y[0]), max(x[1], y[1]))
