"""The intersection of SPEC §1: lanes, movements, paths and vehicle footprints.

Coordinates: origin at the junction centre, x east, y north, metres; headings in radians,
counter-clockwise from +x. Every path is built in the frame of the south branch (a vehicle
driving north at x = +lane_width/2) and rotated by a quarter turn per branch.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import lru_cache
from types import MappingProxyType
from typing import Any, Final

import numpy as np

from shared.model.params import ModelParams
from shared.model.table_cache import cached

MOVEMENTS: Final = ("S", "L", "R")  # straight, left, right
INBOUND_LANES: Final = (1, 3, 5, 7)  # from N, E, S, W (SPEC §1)
OUTBOUND_LANES: Final = (2, 4, 6, 8)  # to N, E, S, W (the SUMO network names its edges by them)
#: lanes are small numbers, inbound and outbound ones distinct: a per-lane table is a list of this
#: many entries indexed by lane (a compiled index, where a dictionary's is a hash and a lookup)
LANE_SLOTS: Final = 1 + max(*INBOUND_LANES, *OUTBOUND_LANES)

# Branches counter-clockwise from the south: index k is the south branch rotated by k·90°.
_BRANCH_OF_INBOUND: Final = {5: 0, 3: 1, 1: 2, 7: 3}
_OUTBOUND_OF_BRANCH: Final = {0: 6, 1: 4, 2: 2, 3: 8}
_EXIT_BRANCH_OFFSET: Final = {"S": 2, "L": 3, "R": 1}


def outbound_lane(lane_in: int, movement: str) -> int:
    """The outbound lane a movement from ``lane_in`` ends on (lanes as in SPEC §1)."""
    if lane_in not in _BRANCH_OF_INBOUND:
        raise ValueError(f"not an inbound lane: {lane_in!r}")
    if movement not in _EXIT_BRANCH_OFFSET:
        raise ValueError(f"not a movement: {movement!r}")
    return _OUTBOUND_OF_BRANCH[(_BRANCH_OF_INBOUND[lane_in] + _EXIT_BRANCH_OFFSET[movement]) % 4]


class Path:
    """A vehicle's path: inbound straight, a junction piece, outbound straight.

    ``s`` is the arc length of the front bumper from the spawn point (m). The path extends as a
    straight line before ``s = 0`` and past its end so that a body is defined everywhere.
    Attributes (all m, except ``speed_limit_mps`` and ``free_flow_s``):

    * ``s_entry`` — the junction edge on the inbound side: the stop line;
    * ``junction_length`` — arc length of the piece inside the junction;
    * ``s_exit`` — where the centreline leaves the junction onto the outbound lane;
    * ``length`` — from spawn to exit point.

    A :class:`World` adds the facts it derives from all the paths: ``junction_span`` (its
    :meth:`World.junction_occupancy`) and ``divergence_from`` (by the movement of a vehicle of
    the same lane ahead: :meth:`World.divergence` of this path behind it); until then they are
    empty. They are read in every vehicle-tick's car following, where two dictionary lookups
    each would cost more than the rest of the read.
    """

    __slots__ = (
        "lane_in",
        "movement",
        "params",
        "lane_out",
        "s_entry",
        "junction_length",
        "s_exit",
        "length",
        "speed_limit_mps",
        "free_flow_s",
        "_radius",
        "_half_lane",
        "_junction_half",
        "_spawn",
        "_cos",
        "_sin",
        "_turn",
        "junction_span",
        "divergence_from",
    )

    def __init__(self, lane_in: int, movement: str, params: ModelParams):
        p = params
        self.lane_in = lane_in
        self.movement = movement
        self.params = params
        self.lane_out = outbound_lane(lane_in, movement)
        self.s_entry = p.spawn_distance_m - p.junction_half_m
        if movement == "S":
            self._radius = math.inf
            self.junction_length = 2 * p.junction_half_m
        else:
            self._radius = p.left_turn_radius_m if movement == "L" else p.right_turn_radius_m
            self.junction_length = 0.5 * math.pi * self._radius
        self.s_exit = self.s_entry + self.junction_length
        self.length = self.s_exit + p.exit_distance_m - p.junction_half_m
        self.speed_limit_mps = p.speed_limit_mps(movement)
        self.free_flow_s = self.length / self.speed_limit_mps
        # the parameters pose_at reads, as native fields (ModelParams' are looked up by name)
        self._half_lane = p.lane_width_m / 2  # m
        self._junction_half = p.junction_half_m  # m
        self._spawn = p.spawn_distance_m  # m
        k = _BRANCH_OF_INBOUND[lane_in]
        c, sn = _ROT[k]
        self._cos, self._sin = float(c), float(sn)  # the branch's quarter turns: exactly 0, 1 or -1
        self._turn = k * 0.5 * math.pi  # rad
        #: set by the World the path belongs to (see the class docstring), m
        self.junction_span: tuple[float, float] = (0.0, 0.0)
        self.divergence_from: dict[str, float] = {}

    def __repr__(self) -> str:
        return f"Path({self.lane_in}, {self.movement!r})"

    def outbound_coordinate(self, s: float) -> float:
        """Distance from the origin along the outbound lane's axis of the point at ``s`` (m).

        Valid where ``s >= s_exit``; it is what a sensor sees of a vehicle on the outbound lane.
        """
        return self._junction_half + (s - self.s_exit)

    def s_at_outbound_coordinate(self, u: float) -> float:
        """Inverse of :meth:`outbound_coordinate`."""
        return self.s_exit + (u - self._junction_half)

    def _canonical(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pose in the south-branch frame for arc lengths ``s`` (vectorised)."""
        p = self.params
        half_lane = p.lane_width_m / 2
        jh = p.junction_half_m
        s = np.asarray(s, dtype=float)
        x = np.empty_like(s)
        y = np.empty_like(s)
        h = np.empty_like(s)
        before = s <= self.s_entry
        after = s >= self.s_exit
        inside = ~(before | after)
        # inbound: x = +half_lane, heading north, from y = -spawn
        x[before] = half_lane
        y[before] = -p.spawn_distance_m + s[before]
        h[before] = 0.5 * math.pi
        u = s[inside] - self.s_entry  # arc length into the junction
        if self.movement == "S":
            x[inside] = half_lane
            y[inside] = -jh + u
            h[inside] = 0.5 * math.pi
            end_x, end_y, end_h = half_lane, jh, 0.5 * math.pi
        elif self.movement == "L":
            r = p.left_turn_radius_m
            cx, cy = half_lane - r, -jh
            th = u / r
            x[inside] = cx + r * np.cos(th)
            y[inside] = cy + r * np.sin(th)
            h[inside] = 0.5 * math.pi + th
            end_x, end_y, end_h = cx, cy + r, math.pi
        else:
            r = p.right_turn_radius_m
            cx, cy = half_lane + r, -jh
            th = u / r
            x[inside] = cx - r * np.cos(th)
            y[inside] = cy + r * np.sin(th)
            h[inside] = 0.5 * math.pi - th
            end_x, end_y, end_h = cx, cy + r, 0.0
        w = s[after] - self.s_exit
        x[after] = end_x + w * math.cos(end_h)
        y[after] = end_y + w * math.sin(end_h)
        h[after] = end_h
        return x, y, h

    def pose(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Centreline point and heading at arc length(s) ``s``: arrays x, y (m), heading (rad)."""
        x, y, h = self._canonical(np.atleast_1d(np.asarray(s, dtype=float)))
        k = _BRANCH_OF_INBOUND[self.lane_in]
        c, sn = _ROT[k]
        return c * x - sn * y, sn * x + c * y, np.mod(h + k * 0.5 * math.pi + math.pi, 2 * math.pi) - math.pi

    def pose_at(self, s: float) -> tuple[float, float, float]:
        """Scalar :meth:`pose`: (x, y, heading) at one arc length (m, m, rad), without numpy
        overhead: the same operations in the same order as the vectorised one's (the parameters
        read once, in ``__init__``)."""
        half_lane = self._half_lane
        jh = self._junction_half
        if s <= self.s_entry:
            x, y, h = half_lane, -self._spawn + s, 0.5 * math.pi
        elif s >= self.s_exit:
            w = s - self.s_exit
            if self.movement == "S":
                x, y, h = half_lane, jh + w, 0.5 * math.pi
            elif self.movement == "L":
                x, y, h = half_lane - self._radius - w, -jh + self._radius, math.pi
            else:
                x, y, h = half_lane + self._radius + w, -jh + self._radius, 0.0
        else:
            u = s - self.s_entry
            if self.movement == "S":
                x, y, h = half_lane, -jh + u, 0.5 * math.pi
            else:
                r = self._radius
                th = u / r
                if self.movement == "L":
                    x, y, h = half_lane - r + r * math.cos(th), -jh + r * math.sin(th), 0.5 * math.pi + th
                else:
                    x, y, h = half_lane + r - r * math.cos(th), -jh + r * math.sin(th), 0.5 * math.pi - th
        c, sn = self._cos, self._sin
        return c * x - sn * y, sn * x + c * y, (h + self._turn + math.pi) % (2 * math.pi) - math.pi

    def body_pose(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Footprint centre and heading of a vehicle whose front bumper is at ``s`` (SPEC §1)."""
        return self.pose(np.asarray(s, dtype=float) - self.params.vehicle_length_m / 2)


_ROT: Final = {k: (round(math.cos(k * 0.5 * math.pi)), round(math.sin(k * 0.5 * math.pi))) for k in range(4)}


def footprint_corners(x, y, heading, length: float, width: float) -> np.ndarray:
    """Corners of rectangles centred at (x, y) with the given heading, shape (n, 4, 2)."""
    x = np.atleast_1d(x)
    y = np.atleast_1d(y)
    heading = np.atleast_1d(heading)
    c, s = np.cos(heading), np.sin(heading)
    hl, hw = length / 2, width / 2
    offsets = np.array([[hl, hw], [hl, -hw], [-hl, -hw], [-hl, hw]])
    cx = x[:, None] + offsets[None, :, 0] * c[:, None] - offsets[None, :, 1] * s[:, None]
    cy = y[:, None] + offsets[None, :, 0] * s[:, None] + offsets[None, :, 1] * c[:, None]
    return np.stack([cx, cy], axis=-1)


#: a rectangle's four corners (x, y) (m), in :func:`footprint_corners`' order: a fixed tuple, which
#: compiled code holds as a C struct (no allocation)
Corners = tuple[tuple[float, float], tuple[float, float], tuple[float, float], tuple[float, float]]


def _corner(x: float, y: float, c: float, s: float, ox: float, oy: float) -> tuple[float, float]:
    """The corner at offset (ox, oy) (m, in the body's frame) of a body centred at (x, y) (m)
    whose heading has cosine ``c`` and sine ``s``."""
    return (x + ox * c - oy * s, y + ox * s + oy * c)


def body_corners(x: float, y: float, heading: float, length: float, width: float) -> Corners:
    """:func:`footprint_corners` of one rectangle, in plain floats (m): the same products and sums
    in the same order, with ``math.cos``/``math.sin`` for numpy's (the same values where numpy
    calls the C library, as on these machines; tests/unit/test_geometry.py)."""
    c, s = math.cos(heading), math.sin(heading)
    hl, hw = length / 2, width / 2
    return (
        _corner(x, y, c, s, hl, hw),
        _corner(x, y, c, s, hl, -hw),
        _corner(x, y, c, s, -hl, -hw),
        _corner(x, y, c, s, -hl, hw),
    )


def corners_at(x: float, y: float, heading: float, length: float, width: float) -> list[tuple[float, float]]:
    """:func:`body_corners` as a list."""
    return list(body_corners(x, y, heading, length, width))


def _corner_max(p: np.ndarray) -> np.ndarray:
    """``p.max(1)`` of projections of four corners, shape (n, 4): elementwise maxima (exact, as
    any order of max is) are several times faster than a reduction along an axis of length 4."""
    return np.maximum(np.maximum(p[:, 0], p[:, 1]), np.maximum(p[:, 2], p[:, 3]))


def _corner_min(p: np.ndarray) -> np.ndarray:
    """``p.min(1)`` of four corners' projections, shape (n, 4) (see :func:`_corner_max`)."""
    return np.minimum(np.minimum(p[:, 0], p[:, 1]), np.minimum(p[:, 2], p[:, 3]))


def rectangles_overlap(a: np.ndarray, b: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Separating-axis test for pairs of rectangles ``a[i]``, ``b[i]`` (shape (n, 4, 2)).

    True where the interiors overlap by more than ``margin`` (m) along every axis; touching
    rectangles do not overlap.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    overlap = np.ones(a.shape[0], dtype=bool)
    for rect in (a, b):
        for i in (0, 1):
            edge = rect[:, i + 1] - rect[:, i]
            axis = np.stack([-edge[:, 1], edge[:, 0]], axis=-1)
            axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
            pa = np.einsum("nkd,nd->nk", a, axis)
            pb = np.einsum("nkd,nd->nk", b, axis)
            sep = np.minimum(_corner_max(pa), _corner_max(pb)) - np.maximum(_corner_min(pa), _corner_min(pb))
            overlap &= sep > margin
    return overlap


def rectangle_pair_overlaps(a: Sequence[Sequence[float]], b: Sequence[Sequence[float]], margin: float = 0.0) -> bool:
    """:func:`rectangles_overlap` of one pair of rectangles given as four (x, y) corners each (m),
    in plain floats (:func:`corners_overlap`)."""
    return corners_overlap(_as_corners(a), _as_corners(b), margin)


def _as_corners(r: Sequence[Sequence[float]]) -> Corners:
    return ((r[0][0], r[0][1]), (r[1][0], r[1][1]), (r[2][0], r[2][1]), (r[3][0], r[3][1]))


def corners_overlap(a: Corners, b: Corners, margin: float = 0.0) -> bool:
    """:func:`rectangles_overlap` of one pair of rectangles (m), in plain floats: the same
    operations in the same order, so the same answer bit for bit, without numpy's per-call cost
    (the safety checker tests a few pairs per tick). The axes are the normals of the first two
    edges of ``a``, then of ``b``."""
    return (
        _overlap_along_normal(a[0], a[1], a, b, margin)
        and _overlap_along_normal(a[1], a[2], a, b, margin)
        and _overlap_along_normal(b[0], b[1], a, b, margin)
        and _overlap_along_normal(b[1], b[2], a, b, margin)
    )


def _overlap_along_normal(
    p: tuple[float, float], q: tuple[float, float], a: Corners, b: Corners, margin: float
) -> bool:
    """Whether the projections of ``a`` and ``b`` on the unit normal of the edge p → q overlap by
    more than ``margin`` (m)."""
    ex = q[0] - p[0]
    ey = q[1] - p[1]
    norm = math.sqrt(ey * ey + ex * ex)  # np.linalg.norm: sqrt of the sum of squares
    ux, uy = -ey / norm, ex / norm
    a_lo, a_hi = _extent(a, ux, uy)
    b_lo, b_hi = _extent(b, ux, uy)
    return _min(a_hi, b_hi) - _max(a_lo, b_lo) > margin


def _extent(r: Corners, ux: float, uy: float) -> tuple[float, float]:
    """(min, max) of the projections of four corners on (ux, uy) (m): einsum's sum of the two
    products, reduced in the corners' order as ``min``/``max`` of a list do."""
    p0 = r[0][0] * ux + r[0][1] * uy
    p1 = r[1][0] * ux + r[1][1] * uy
    p2 = r[2][0] * ux + r[2][1] * uy
    p3 = r[3][0] * ux + r[3][1] * uy
    return _min(_min(_min(p0, p1), p2), p3), _max(_max(_max(p0, p1), p2), p3)


def _min(a: float, b: float) -> float:
    """``min(a, b)``: ``a`` unless ``b`` is smaller."""
    return b if b < a else a


def _max(a: float, b: float) -> float:
    """``max(a, b)``: ``a`` unless ``b`` is greater."""
    return b if b > a else a


class World:
    """All twelve paths of one parameter set, and derived per-path facts."""

    def __init__(self, params: ModelParams):
        self.params = params
        self.paths: dict[tuple[int, str], Path] = {
            (lane, mv): Path(lane, mv, params) for lane in INBOUND_LANES for mv in MOVEMENTS
        }
        self._occupancy, self._divergence = _path_facts(params)
        #: ``paths`` by inbound lane, then movement (the same objects): found in the per-vehicle
        #: loops of the checker and of perception without building and hashing a tuple key
        self.lane_paths: dict[int, dict[str, Path]] = {
            lane: {mv: self.paths[(lane, mv)] for mv in MOVEMENTS} for lane in INBOUND_LANES
        }
        #: :meth:`junction_occupancy` by inbound lane, then movement (m)
        self.lane_occupancy: dict[int, dict[str, tuple[float, float]]] = {
            lane: {mv: self._occupancy[(lane, mv)] for mv in MOVEMENTS} for lane in INBOUND_LANES
        }
        #: :meth:`divergence` by inbound lane, then the movement behind, then the one ahead (m;
        #: infinite for the same movement)
        self.lane_divergence: dict[int, dict[str, dict[str, float]]] = {
            lane: {behind: {ahead: self.divergence(lane, ahead, behind) for ahead in MOVEMENTS} for behind in MOVEMENTS}
            for lane in INBOUND_LANES
        }
        for (lane, mv), path in self.paths.items():  # the same facts on each path (see Path)
            path.junction_span = self.lane_occupancy[lane][mv]
            path.divergence_from = self.lane_divergence[lane][mv]

    def path(self, lane_in: int, movement: str) -> Path:
        return self.paths[(lane_in, movement)]

    def divergence(self, lane_in: int, ahead: str, behind: str) -> float:
        """Front arc length past which a vehicle going ``ahead`` can no longer touch, with its
        body, the path of a vehicle from the same lane going ``behind``; infinite when the two go
        the same way (m). Until then it is the other's leader in car following."""
        if ahead == behind:
            return math.inf
        return self._divergence[(lane_in, ahead, behind)]

    def junction_occupancy(self, lane_in: int, movement: str) -> tuple[float, float]:
        """Interval of front-bumper arc length over which the body touches the junction (m)."""
        return self._occupancy[(lane_in, movement)]


Occupancy = dict[tuple[int, str], tuple[float, float]]
Divergence = dict[tuple[int, str, str], float]

#: the modules whose source the path facts are computed by (the key of their cache file)
_FACTS_COMPUTED_BY: Final = ("shared.model.geometry", "shared.model.params")


@lru_cache(maxsize=4)
def _path_facts(
    params: ModelParams,
) -> tuple[Mapping[tuple[int, str], tuple[float, float]], Mapping[tuple[int, str, str], float]]:
    """Junction occupancy per path and divergence per same-lane pair of paths (m), read-only.

    Sampled once per parameter set and source (:func:`compute_path_facts`, about 0.1 s of CPU)
    and kept on disk (``shared.model.table_cache``), then read once per process: every node of an
    in-process run (clock, recorder, hosts, strategies) builds a :class:`World` of the same
    parameters.
    """
    occupancy, divergence = cached(
        "path_facts", params, _FACTS_COMPUTED_BY, lambda: compute_path_facts(params), encode_facts, decode_facts
    )
    return MappingProxyType(occupancy), MappingProxyType(divergence)


def compute_path_facts(params: ModelParams) -> tuple[Occupancy, Divergence]:
    """:func:`_path_facts` sampled from the paths, without any cache."""
    paths = {(lane, mv): Path(lane, mv, params) for lane in INBOUND_LANES for mv in MOVEMENTS}
    occupancy = {key: _junction_occupancy(path) for key, path in paths.items()}
    divergence = {
        (lane, a, b): _divergence(paths[(lane, a)], paths[(lane, b)])
        for lane in INBOUND_LANES
        for a in MOVEMENTS
        for b in MOVEMENTS
        if a != b
    }
    return occupancy, divergence


def encode_facts(facts: tuple[Occupancy, Divergence]) -> list[list[list[Any]]]:
    """The path facts as msgpack-able rows, in their order: [lane, movement, from, to] per path,
    [lane, ahead, behind, divergence] per same-lane pair (m)."""
    occupancy, divergence = facts
    return [
        [[lane, mv, lo, hi] for (lane, mv), (lo, hi) in occupancy.items()],
        [[lane, a, b, d] for (lane, a, b), d in divergence.items()],
    ]


def decode_facts(rows: Any) -> tuple[Occupancy, Divergence]:
    """Inverse of :func:`encode_facts`; ValueError or TypeError on rows it did not write: every
    path and every same-lane pair once, lanes as ints and lengths as floats."""
    occupancy_rows, divergence_rows = rows
    occupancy: Occupancy = {}
    for lane, mv, lo, hi in occupancy_rows:
        if type(lane) is not int or type(mv) is not str or type(lo) is not float or type(hi) is not float:
            raise TypeError(f"not an occupancy: {[lane, mv, lo, hi]!r}")
        occupancy[(lane, mv)] = (lo, hi)
    divergence: Divergence = {}
    for lane, a, b, d in divergence_rows:
        if type(lane) is not int or type(a) is not str or type(b) is not str or type(d) is not float:
            raise TypeError(f"not a divergence: {[lane, a, b, d]!r}")
        divergence[(lane, a, b)] = d
    paths = {(lane, mv) for lane in INBOUND_LANES for mv in MOVEMENTS}
    pairs = {(lane, a, b) for lane in INBOUND_LANES for a in MOVEMENTS for b in MOVEMENTS if a != b}
    if len(occupancy_rows) != len(paths) or set(occupancy) != paths:
        raise ValueError("not one occupancy per path")
    if len(divergence_rows) != len(pairs) or set(divergence) != pairs:
        raise ValueError("not one divergence per same-lane pair of paths")
    return occupancy, divergence


def overlapping_samples(
    pa: Path, sa: np.ndarray, pb: Path, sb: np.ndarray, margin: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) where the body with its front at ``sa[i]`` on ``pa`` overlaps the body
    at ``sb[j]`` on ``pb``: centres pruned by distance first, then the separating-axis test."""
    found = _candidates(pa, sa, pb, sb)
    if found is None:
        none = np.zeros(0, dtype=np.intp)
        return none, none
    i, j, corners_a, corners_b = found
    hit = rectangles_overlap(corners_a[i], corners_b[j], margin=margin)
    return i[hit], j[hit]


#: candidate pairs a search for the first overlap tests at a time
_SEARCH_CHUNK: Final = 512


def _first_hit(
    order: np.ndarray, i: np.ndarray, j: np.ndarray, corners_a: np.ndarray, corners_b: np.ndarray, margin: float
) -> np.ndarray:
    """Positions (into ``i``, ``j``) of the overlapping pairs in the first chunk of ``order`` that
    has any: the separating-axis test of each pair is its own, whatever else a chunk holds."""
    for start in range(0, len(order), _SEARCH_CHUNK):
        k = order[start : start + _SEARCH_CHUNK]
        hit = rectangles_overlap(corners_a[i[k]], corners_b[j[k]], margin=margin)
        if hit.any():
            return k[hit]
    return order[:0]


def _candidates(
    pa: Path, sa: np.ndarray, pb: Path, sb: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """:func:`overlapping_samples`' candidate pairs (i, j), row-major — centres closer than two
    half-diagonals — and the corners of every sample's body; None if there are none."""
    p = pa.params
    L, W = p.vehicle_length_m, p.vehicle_width_m
    xa, ya, ha = pa.body_pose(sa)
    xb, yb, hb = pb.body_pose(sb)
    i, j = np.nonzero((xa[:, None] - xb[None, :]) ** 2 + (ya[:, None] - yb[None, :]) ** 2 < L * L + W * W)
    if len(i) == 0:
        return None
    return i, j, footprint_corners(xa, ya, ha, L, W), footprint_corners(xb, yb, hb, L, W)


def _divergence(ahead: Path, behind: Path, step_m: float = 0.05) -> float:
    """Where ``ahead``'s body stops touching the corridor swept by bodies on ``behind``'s path:
    the last sample of ``ahead`` whose body overlaps some body on ``behind``, plus one step."""
    L = ahead.params.vehicle_length_m
    sa = np.arange(ahead.s_entry, ahead.s_exit + 2 * L, step_m)
    sb = np.arange(behind.s_entry - L, behind.s_exit + 2 * L, step_m)
    found = _candidates(ahead, sa, behind, sb)
    if found is None:
        return ahead.s_entry
    i, j, corners_a, corners_b = found
    last = _first_hit(np.arange(len(i))[::-1], i, j, corners_a, corners_b, 0.0)  # from the far end
    return float(sa[i[last]].max() + step_m) if len(last) else ahead.s_entry


def _junction_occupancy(path: Path, step_m: float = 0.01) -> tuple[float, float]:
    """Where the footprint intersects the junction square, found by sampling and rounded outward."""
    p = path.params
    s = np.arange(path.s_entry - 1.0, path.s_exit + p.vehicle_length_m + 3.0, step_m)
    x, y, h = path.body_pose(s)
    corners = footprint_corners(x, y, h, p.vehicle_length_m, p.vehicle_width_m)
    jh = p.junction_half_m
    square = footprint_corners(np.zeros(1), np.zeros(1), np.zeros(1), 2 * jh, 2 * jh)
    hit = rectangles_overlap(corners, np.repeat(square, len(s), axis=0))
    idx = np.flatnonzero(hit)
    # the body first touches the square when its front reaches the edge: exactly s_entry
    return path.s_entry, float(s[idx[-1]] + step_m)
