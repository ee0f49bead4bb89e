"""The subzones of cooperative driving (SPEC §6.3): the junction as a grid of square cells.

The junction square is cut into ``mcts_subzone_grid`` × ``mcts_subzone_grid`` cells (2 × 2 of
3 m by default). Which cells a movement uses, and over which stretch of its path its body
touches each of them, are derived from the footprint swept along the path — never typed in.
:class:`Crossing` turns this into times: a vehicle crossing its stop line at T with speed v and
accelerating at a_max up to its limit reaches each cell at ``T + t_in`` and has left it at
``T + t_out``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Final

import numpy as np

from shared.model.geometry import INBOUND_LANES, MOVEMENTS, World, footprint_corners, rectangles_overlap
from shared.model.kinematics import earliest_arrival_s
from shared.model.params import ModelParams
from shared.strategies.mcts.schedule import Vehicle

SAMPLE_M = 0.01  # sampling step along a path (m)
_new_tuple: Final = tuple.__new__  # a NamedTuple from its fields' tuple, without its Python-level __new__


@dataclass(frozen=True)
class CellUse:
    """One cell on one movement's path."""

    cell: int  # row-major index, row 0 the northern cells, column 0 the western ones
    s_in: float  # front arc length at which the body first touches the cell (m)
    s_out: float  # front arc length at which it has left the cell (m)
    d_in_m: float  # s_in - s_entry: from the stop line to where the body touches the cell
    d_out_m: float  # s_out - s_entry
    offset_s: float  # d_in / speed limit: reaching the cell after crossing the line at the limit (s)


@lru_cache(maxsize=4)
def subzone_table(params: ModelParams, grid: int) -> dict[tuple[int, str], tuple[CellUse, ...]]:
    """Cells every movement uses, in the order its body reaches them."""
    world = World(params)
    n = grid
    half = params.junction_half_m
    side = 2 * half / n
    table = {}
    for lane in INBOUND_LANES:
        for mv in MOVEMENTS:
            path = world.path(lane, mv)
            lo, hi = world.junction_occupancy(lane, mv)
            s = np.arange(lo, hi + SAMPLE_M / 2, SAMPLE_M)
            x, y, h = path.body_pose(s)
            body = footprint_corners(x, y, h, params.vehicle_length_m, params.vehicle_width_m)
            uses = []
            for row in range(n):
                for col in range(n):
                    cx, cy = -half + (col + 0.5) * side, half - (row + 0.5) * side
                    cell = footprint_corners(np.full(len(s), cx), np.full(len(s), cy), np.zeros(len(s)), side, side)
                    hit = np.flatnonzero(rectangles_overlap(body, cell, margin=1e-9))
                    if len(hit):
                        s_in = float(s[hit[0]])
                        s_out = float(s[hit[-1]] + SAMPLE_M)
                        uses.append(
                            CellUse(
                                row * n + col,
                                s_in,
                                s_out,
                                s_in - path.s_entry,
                                s_out - path.s_entry,
                                (s_in - path.s_entry) / path.speed_limit_mps,
                            )
                        )
            table[(lane, mv)] = tuple(sorted(uses, key=lambda u: (u.s_in, u.cell)))
    return table


class Crossing:
    """Cell times of a vehicle crossing the junction, for the planner (``shared.strategies.mcts.schedule``)."""

    def __init__(self, params: ModelParams, grid: int):
        self.params = params
        self.table = subzone_table(params, grid)
        #: each movement's cells as (cell, d_in_m, d_out_m), read by :meth:`uses`
        self._rows: dict[tuple[int, str], list[tuple[int, float, float]]] = {
            key: [(u.cell, u.d_in_m, u.d_out_m) for u in uses] for key, uses in self.table.items()
        }
        #: each movement's profile from rest, the same for every vehicle that is held
        self._from_rest = {(lane, mv): self.uses(lane, mv, 0.0) for lane, mv in self.table}

    def uses(self, lane_in: int, movement: str, v_entry_mps: float) -> tuple[tuple[int, float, float], ...]:
        """(cell, t_in, t_out) after crossing the line at ``v_entry_mps`` and accelerating at
        a_max up to the speed limit (s)."""
        p = self.params
        v_lim = p.speed_limit_mps(movement)
        v = min(max(v_entry_mps, 0.0), v_lim)
        a_max = p.accel_max_mps2
        return tuple(
            [
                (cell, earliest_arrival_s(d_in, v, v_lim, a_max), earliest_arrival_s(d_out, v, v_lim, a_max))
                for cell, d_in, d_out in self._rows[(lane_in, movement)]
            ]
        )

    def vehicle(self, vehicle_id: int, lane_in: int, movement: str, release_s: float, v_free_mps: float) -> Vehicle:
        """A vehicle to plan, crossing at ``v_free_mps`` when it is not held, else from rest."""
        uses = self.uses(lane_in, movement, v_free_mps)
        return _new_tuple(
            Vehicle, (vehicle_id, lane_in, movement, release_s, uses, self._from_rest[(lane_in, movement)])
        )
