"""AIM's space-time tiles: the junction square as a grid, and the tiles a reserved crossing uses.

The junction square (|x|, |y| <= ``junction_half_m``, side 6 m) is cut into ``n`` × ``n`` square
tiles of side ``tile_m`` (1 m: 6 × 6). Tiles are numbered row-major, row 0 the northern row and
column 0 the western column (as the MCTS subzones are). A tile of the grid's outer ring is an
*edge* tile (AIM4's ``TiledArea``: a tile not surrounded by tiles in all eight directions): its
occupied intervals get the larger time buffer, since that is where vehicles enter and leave and
where their timing is least certain.

Which tiles a movement uses, and over which stretch of arc length, is derived from the body
inflated by ``static_buffer_m`` on every side (3.5 × 1.8 m → 4.0 × 2.3 m by default), swept along
the path at ``sample_m`` (1 cm) from where its inflated front reaches the junction edge (the front
``static_buffer_m`` short of the stop line) until its inflated rear has left the square. Each tile
gets [s_in, s_out]: front arc lengths (m) between which the inflated body overlaps the tile's
interior (touching does not count), rounded outward by one sample. That table is built once per
grid (a few tens of ms); a request then only converts arc length to time along its profile
(``trajectory.Profile``: from the line at the arrival speed, a_max up to the limit) and widens each
interval by the tile's time buffer: a few tens of microseconds.

Before the stop line. The inflated front touches the first tiles up to ``static_buffer_m`` before
the real front reaches the line. The reservation does not say where the vehicle is before T (car
following governs its approach), so those arc lengths map to T itself: a tile's interval never
starts before T − its time buffer. This loses no safety: until T the real body is outside the
junction, where it can meet only vehicles of its own lane.

Units: metres, seconds, m/s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from shared.model.geometry import INBOUND_LANES, MOVEMENTS, Path, World
from shared.model.params import ConfigError, ModelParams
from shared.strategies.trajectory import Profile

_EPS_M = 1e-9  # overlap must exceed this along every axis: touching is not overlapping (m)


class Tiling(Protocol):
    """The parameters of a tiling (a strategy's: AIM's ``AimParams``, ZSR's ``ZsrParams``)."""

    @property
    def tile_m(self) -> float: ...  # side of one square tile (m)
    @property
    def static_buffer_m(self) -> float: ...  # the body is inflated by this on every side (m)
    @property
    def internal_time_buffer_s(self) -> float: ...  # intervals of inner tiles widened by this (s)
    @property
    def edge_time_buffer_s(self) -> float: ...  # ... of the outer ring's (s)
    @property
    def sample_m(self) -> float: ...  # arc-length step of the sweep (m)
    def grid_size(self, model: ModelParams) -> int: ...  # tiles along one side
    def validate(self, model: ModelParams) -> Tiling: ...


@dataclass(frozen=True)
class Tile:
    index: int  # row-major: row * n + col
    row: int  # 0 = the northern row
    col: int  # 0 = the western column
    x_min: float  # (m)
    x_max: float
    y_min: float
    y_max: float
    edge: bool  # on the grid's outer ring


@dataclass(frozen=True)
class TileUse:
    """One tile on one movement's path, in arc length of the front bumper."""

    tile: int
    s_in: float  # the inflated body starts to overlap the tile (m)
    s_out: float  # it no longer overlaps it (m)
    d_in_m: float  # s_in − s_entry; down to −static_buffer_m (m)
    d_out_m: float  # s_out − s_entry (m)
    time_buffer_s: float  # the tile's time buffer: edge or internal (s)


class TileTime(NamedTuple):
    """The interval a reservation holds a tile, time buffers included (s)."""

    tile: int
    t_in: float
    t_out: float


def make_tiles(model: ModelParams, aim: Tiling) -> tuple[Tile, ...]:
    """The grid of the junction square, row-major from the north-west corner."""
    n = aim.grid_size(model)
    jh, side = model.junction_half_m, aim.tile_m
    return tuple(
        Tile(
            index=row * n + col,
            row=row,
            col=col,
            x_min=-jh + col * side,
            x_max=-jh + (col + 1) * side,
            y_min=jh - (row + 1) * side,
            y_max=jh - row * side,
            edge=row in (0, n - 1) or col in (0, n - 1),
        )
        for row in range(n)
        for col in range(n)
    )


def inflated_overlap(
    x: np.ndarray, y: np.ndarray, heading: np.ndarray, length: float, width: float, tiles: tuple[Tile, ...]
) -> np.ndarray:
    """Which rectangles (centre ``x``, ``y``, ``heading``, ``length`` × ``width``) overlap which
    axis-aligned tiles: a boolean array (samples, tiles). Separating-axis test on the tiles' two
    axes and the rectangles' two; an overlap must exceed ``_EPS_M`` on every axis."""
    tx0 = np.array([t.x_min for t in tiles])[None, :]
    tx1 = np.array([t.x_max for t in tiles])[None, :]
    ty0 = np.array([t.y_min for t in tiles])[None, :]
    ty1 = np.array([t.y_max for t in tiles])[None, :]
    tcx, tcy = (tx0 + tx1) / 2, (ty0 + ty1) / 2
    thx, thy = (tx1 - tx0) / 2, (ty1 - ty0) / 2
    c, s = np.abs(np.cos(heading))[:, None], np.abs(np.sin(heading))[:, None]
    cs, sn = np.cos(heading)[:, None], np.sin(heading)[:, None]
    hl, hw = length / 2, width / 2
    x, y = x[:, None], y[:, None]
    # the tiles' axes: the rectangles' bounding boxes against the tiles
    ext_x = hl * c + hw * s
    ext_y = hl * s + hw * c
    hit = (x - ext_x < tx1 - _EPS_M) & (x + ext_x > tx0 + _EPS_M)
    hit &= (y - ext_y < ty1 - _EPS_M) & (y + ext_y > ty0 + _EPS_M)
    # the rectangles' axes: along (cos, sin) and across (-sin, cos)
    dx, dy = tcx - x, tcy - y
    hit &= np.abs(dx * cs + dy * sn) < hl + thx * c + thy * s - _EPS_M
    hit &= np.abs(-dx * sn + dy * cs) < hw + thx * s + thy * c - _EPS_M
    return hit


def sweep(path: Path, model: ModelParams, aim: Tiling, tiles: tuple[Tile, ...]) -> tuple[TileUse, ...]:
    """The tiles the inflated body touches along ``path``, in the order it reaches them."""
    b, step = aim.static_buffer_m, aim.sample_m
    L, W = model.vehicle_length_m, model.vehicle_width_m
    # from just before the inflated front reaches the junction edge to just after the inflated
    # rear has left it (past s_exit + L + b the body is wholly on the outbound straight)
    s = np.arange(path.s_entry - b - 2 * step, path.s_exit + L + b + 3 * step, step)
    x, y, h = path.body_pose(s)
    hit = inflated_overlap(x, y, h, L + 2 * b, W + 2 * b, tiles)
    uses = []
    for k, tile in enumerate(tiles):
        idx = np.flatnonzero(hit[:, k])
        if len(idx) == 0:
            continue
        s_in = float(s[idx[0]] - step)
        s_out = float(s[idx[-1]] + step)
        buffer = aim.edge_time_buffer_s if tile.edge else aim.internal_time_buffer_s
        uses.append(TileUse(tile.index, s_in, s_out, s_in - path.s_entry, s_out - path.s_entry, buffer))
    return tuple(sorted(uses, key=lambda u: (u.s_in, u.tile)))


class TileGrid:
    """The tiling of one parameter set and every movement's tile table.

    Attributes: ``model``, ``aim``, ``world``, ``n`` (tiles a side), ``tiles`` (row-major),
    ``table`` ((lane_in, movement) → its :class:`TileUse` in order of s_in), ``rear_out_m``
    ((lane_in, movement) → distance past the line at which the real, uninflated rear has left the
    junction (m)).
    """

    def __init__(self, model: ModelParams, aim: Tiling, world: World | None = None):
        self.model = model
        self.aim = aim.validate(model)
        self.world = world if world is not None else World(model)
        self.n = self.aim.grid_size(model)
        self.tiles = make_tiles(model, self.aim)
        self.table: dict[tuple[int, str], tuple[TileUse, ...]] = {}
        self.rear_out_m: dict[tuple[int, str], float] = {}
        for lane in INBOUND_LANES:
            for mv in MOVEMENTS:
                path = self.world.path(lane, mv)
                self.table[(lane, mv)] = sweep(path, model, self.aim, self.tiles)
                self.rear_out_m[(lane, mv)] = self.world.junction_occupancy(lane, mv)[1] - path.s_entry

    def uses(self, lane_in: int, movement: str) -> tuple[TileUse, ...]:
        return self.table[(lane_in, movement)]

    def profile(self, movement: str, arrival_s: float, arrival_speed_mps: float) -> Profile:
        """The reserved trajectory: from the line at ``arrival_s`` with ``arrival_speed_mps``."""
        m = self.model
        return Profile(arrival_s, arrival_speed_mps, m.speed_limit_mps(movement), m.accel_max_mps2)

    def occupancy(
        self, lane_in: int, movement: str, arrival_s: float, arrival_speed_mps: float
    ) -> tuple[TileTime, ...]:
        """Each tile the crossing uses with the interval it holds it, time buffers included (s)."""
        prof = self.profile(movement, arrival_s, arrival_speed_mps)
        return tuple(
            TileTime(u.tile, prof.time_at(u.d_in_m) - u.time_buffer_s, prof.time_at(u.d_out_m) + u.time_buffer_s)
            for u in self.table[(lane_in, movement)]
        )

    def clear_time(self, lane_in: int, movement: str, arrival_s: float, arrival_speed_mps: float) -> float:
        """When the inflated rear has left the last tile, without time buffer (s)."""
        d = max(u.d_out_m for u in self.table[(lane_in, movement)])
        return self.profile(movement, arrival_s, arrival_speed_mps).time_at(d)


def check_tiling(prefix: str, tile_m: float, sample_m: float, static_buffer_m: float, model: ModelParams) -> None:
    """:class:`ConfigError` unless a tiling fits ``model``'s junction: whole tiles of ``tile_m`` (m)
    across its side, the sweep's ``sample_m`` (m) at most a tenth of a tile and of the body width,
    the ``static_buffer_m`` (m) at most a lane width. ``prefix`` names the strategy's parameters
    (``aim_``, ``zsr_``)."""
    side = 2.0 * model.junction_half_m
    n = side / tile_m
    if abs(n - round(n)) > 1e-9 or round(n) < 1:
        raise ConfigError(f"{prefix}tile_m must divide the junction side {side} m into whole tiles, got {tile_m}")
    if sample_m > min(tile_m, model.vehicle_width_m) / 10.0:
        raise ConfigError(f"{prefix}sample_m must be at most a tenth of a tile and of the body width, got {sample_m}")
    if static_buffer_m > model.lane_width_m:
        raise ConfigError(f"{prefix}static_buffer_m must not exceed a lane width, got {static_buffer_m}")
