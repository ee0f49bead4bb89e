"""A SUMO network of the SPEC §1 intersection, built with ``netconvert`` from plain XML.

One inbound and one outbound lane per branch (3 m wide), the junction node at the origin with the
square |x|, |y| ≤ ``junction_half_m`` as its custom shape, no traffic light. Every lane's
centreline is rowsim's:

* inbound edge ``in<lane>`` runs from one vehicle length before rowsim's spawn point (so that a
  vehicle inserted with its rear at the lane start has its front on the spawn point, s = 0) to the
  stop line;
* the internal lane of each movement has rowsim's junction piece as its custom shape (the 6 m
  straight segment or the quarter circle tangent to both centrelines), so SUMO's conflict
  geometry and rowsim's are the same curves;
* outbound edge ``out<lane>`` runs from the junction edge to rowsim's exit point, 100 m out: a
  vehicle leaves SUMO where it leaves rowsim.

Straight connections have speed 10 m/s, turning ones 5 m/s (SPEC §4; turning vehicles are held to
5 m/s on their whole path by their vehicle type, see ``rowsim.sumo.demand``). The east–west road
(lanes 3 and 7) is the major road of a ``priority`` junction, as it wins ties in the paper.
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shared.model.geometry import INBOUND_LANES, MOVEMENTS, OUTBOUND_LANES
from shared.model.geometry import Path as RowsimPath
from shared.model.params import ModelParams

from .binaries import run_tool

JUNCTION_TYPES = ("allway_stop", "priority", "right_before_left")
JUNCTION_ID = "C"
MAJOR_ROAD_LANES = (3, 4, 7, 8)  # the east–west road: inbound 3, 7 and outbound 4, 8
ARC_POINT_SPACING_M = 0.25  # spacing of the points of a turning connection's custom shape


def geometry_params(junction_half_m: float = 3.0, base: ModelParams | None = None) -> ModelParams:
    """rowsim's model parameters with a junction of half-size ``junction_half_m`` (m).

    Both turning radii follow the junction so that each quarter circle stays tangent to both
    centrelines and ends on the junction edge: left ``junction_half_m + lane_width/2``, right
    ``junction_half_m - lane_width/2`` (1.5 m and 4.5 m for SPEC's 3 m). Everything else is
    ``base`` (the defaults).

    ``ModelParams.validate`` is not called for a junction other than SPEC's: it requires the
    right-turn radius to be half a lane width, which holds only when ``junction_half_m`` equals one
    lane width (3 m); for a larger box that radius would end the arc inside the junction. The
    checks that do apply here are made instead.
    """
    base = base or ModelParams()
    half_lane = base.lane_width_m / 2
    if not junction_half_m > half_lane:
        raise ValueError(f"junction_half_m must exceed half a lane width ({half_lane} m), got {junction_half_m}")
    if not junction_half_m < base.exit_distance_m:
        raise ValueError(f"junction_half_m must be less than the exit distance, got {junction_half_m}")
    params = dataclasses.replace(
        base,
        junction_half_m=junction_half_m,
        left_turn_radius_m=junction_half_m + half_lane,
        right_turn_radius_m=junction_half_m - half_lane,
    )
    return params.validate() if junction_half_m == base.lane_width_m else params


def rowsim_paths(params: ModelParams) -> dict[tuple[int, str], RowsimPath]:
    """The twelve rowsim paths of ``params`` (without ``World``'s derived tables, which take a second)."""
    return {(lane, mv): RowsimPath(lane, mv, params) for lane in INBOUND_LANES for mv in MOVEMENTS}


def inbound_edge(lane: int) -> str:
    return f"in{lane}"


def outbound_edge(lane: int) -> str:
    return f"out{lane}"


@dataclass(frozen=True)
class LaneMap:
    """Affine map from a SUMO lane position to rowsim's arc length: s = base_m + scale · pos (m)."""

    base_m: float
    scale: float

    def s(self, pos_m: float) -> float:
        return self.base_m + self.scale * pos_m


@dataclass(frozen=True)
class Network:
    """A built network: its file, the geometry it follows, and how SUMO lanes map onto rowsim paths.

    ``lane_maps[(lane_in, movement)][sumo_lane_id]`` gives the :class:`LaneMap` of every SUMO lane
    (inbound, internal, outbound) a vehicle of that movement drives on.
    """

    net_file: Path
    junction_type: str
    params: ModelParams
    insert_offset_m: float  # SUMO position on the inbound lane of rowsim's s = 0 (m)
    lane_maps: dict[tuple[int, str], dict[str, LaneMap]]
    lane_shapes: dict[str, list[tuple[float, float]]]  # every SUMO lane's shape as built (m)
    lane_lengths: dict[str, float]  # every SUMO lane's length as built (m)

    def s_of(self, lane_in: int, movement: str, sumo_lane: str, pos_m: float) -> float:
        """rowsim arc length of the front bumper of a vehicle at ``pos_m`` on ``sumo_lane`` (m)."""
        return self.lane_maps[(lane_in, movement)][sumo_lane].s(pos_m)


def _fmt_shape(points) -> str:
    return " ".join(f"{x:.9f},{y:.9f}" for x, y in points)


def _point(path, s: float) -> tuple[float, float]:
    x, y, _ = path.pose_at(s)
    return (round(x, 12) + 0.0, round(y, 12) + 0.0)


def _polyline_length(points: np.ndarray) -> float:
    return float(np.hypot(*np.diff(points, axis=0).T).sum())


def connection_shape(path) -> list[tuple[float, float]]:
    """The junction piece of a rowsim path as a polyline SUMO can take as an internal lane shape.

    Straight: its two ends. A quarter circle: points every ~``ARC_POINT_SPACING_M``, the two ends
    exactly on the tangency points and the interior ones pushed radially outward by the one
    factor (found by bisection) that makes the polyline exactly as long as the arc. So SUMO's
    internal lane has rowsim's length: a vehicle covering a distance in SUMO covers the same
    arc length in rowsim (the points deviate from the circle by less than 2 mm).
    """
    if path.movement == "S":
        return [_point(path, path.s_entry), _point(path, path.s_exit)]
    n = max(2, math.ceil(path.junction_length / ARC_POINT_SPACING_M))
    pts = np.array([_point(path, float(s)) for s in np.linspace(path.s_entry, path.s_exit, n + 1)])
    x0, y0, h0 = path.pose_at(path.s_entry)
    r = path.params.left_turn_radius_m if path.movement == "L" else path.params.right_turn_radius_m
    side = 1.0 if path.movement == "L" else -1.0  # centre to the left of a left turn
    centre = np.array([x0 - side * r * math.sin(h0), y0 + side * r * math.cos(h0)])

    def stretched(k: float) -> np.ndarray:
        out = pts.copy()
        out[1:-1] = centre + k * (pts[1:-1] - centre)
        return out

    lo, hi = 1.0, 1.1
    for _ in range(200):
        mid = (lo + hi) / 2
        if _polyline_length(stretched(mid)) < path.junction_length:
            lo = mid
        else:
            hi = mid
    return [(float(x), float(y)) for x, y in stretched((lo + hi) / 2)]


def plain_xml(junction_type: str, params: ModelParams, insert_offset_m: float) -> dict[str, str]:
    """The nodes, edges and connections files (name → XML text) of the intersection."""
    if junction_type not in JUNCTION_TYPES:
        raise ValueError(f"junction type must be one of {', '.join(JUNCTION_TYPES)}, got {junction_type!r}")
    paths = rowsim_paths(params)
    jh = params.junction_half_m
    width = params.lane_width_m
    nodes = [
        f'  <node id="{JUNCTION_ID}" x="0" y="0" type="{junction_type}" '
        f'shape="{_fmt_shape([(-jh, -jh), (jh, -jh), (jh, jh), (-jh, jh)])}"/>'
    ]
    edges = []
    for lane in INBOUND_LANES:
        path = paths[(lane, "S")]
        start, stop = _point(path, -insert_offset_m), _point(path, path.s_entry)
        nodes.append(f'  <node id="src{lane}" x="{start[0]:.4f}" y="{start[1]:.4f}" type="dead_end"/>')
        prio = 2 if lane in MAJOR_ROAD_LANES else 1
        edges.append(
            f'  <edge id="{inbound_edge(lane)}" from="src{lane}" to="{JUNCTION_ID}" priority="{prio}" numLanes="1" '
            f'speed="{params.speed_limit_straight_mps}" width="{width}" spreadType="center" '
            f'shape="{_fmt_shape([start, stop])}"/>'
        )
    for out in OUTBOUND_LANES:
        path = next(p for p in paths.values() if p.lane_out == out)
        start, end = _point(path, path.s_exit), _point(path, path.length)
        nodes.append(f'  <node id="dst{out}" x="{end[0]:.4f}" y="{end[1]:.4f}" type="dead_end"/>')
        prio = 2 if out in MAJOR_ROAD_LANES else 1
        edges.append(
            f'  <edge id="{outbound_edge(out)}" from="{JUNCTION_ID}" to="dst{out}" priority="{prio}" numLanes="1" '
            f'speed="{params.speed_limit_straight_mps}" width="{width}" spreadType="center" '
            f'shape="{_fmt_shape([start, end])}"/>'
        )
    connections = []
    for lane in INBOUND_LANES:
        for mv in MOVEMENTS:
            path = paths[(lane, mv)]
            pts = connection_shape(path)
            connections.append(
                f'  <connection from="{inbound_edge(lane)}" to="{outbound_edge(path.lane_out)}" fromLane="0" '
                f'toLane="0" speed="{params.speed_limit_mps(mv)}" shape="{_fmt_shape(pts)}"/>'
            )
    return {
        "net.nod.xml": "<nodes>\n" + "\n".join(nodes) + "\n</nodes>\n",
        "net.edg.xml": "<edges>\n" + "\n".join(edges) + "\n</edges>\n",
        "net.con.xml": "<connections>\n" + "\n".join(connections) + "\n</connections>\n",
    }


def build_network(
    work_dir: Path, junction_type: str, params: ModelParams, insert_offset_m: float | None = None
) -> Network:
    """Write the plain XML into ``work_dir``, run ``netconvert``, and read back the lane maps.

    ``params`` is the geometry to follow (see :func:`geometry_params`); ``insert_offset_m``
    defaults to the vehicle length.
    """
    work_dir = Path(work_dir)
    work_dir.mkdir(parents=True, exist_ok=True)
    offset = params.vehicle_length_m if insert_offset_m is None else insert_offset_m
    for name, text in plain_xml(junction_type, params, offset).items():
        (work_dir / name).write_text(text)
    net_file = work_dir / "net.net.xml"
    run_tool(
        "netconvert",
        [
            "--node-files=net.nod.xml",
            "--edge-files=net.edg.xml",
            "--connection-files=net.con.xml",
            f"--output-file={net_file.name}",
            "--no-turnarounds=true",
            "--offset.disable-normalization=true",  # keep rowsim's coordinates
            "--junctions.limit-turn-speed=-1",  # the connection speeds are set explicitly
            "--precision=9",  # lane lengths and shapes to the nanometre, not the default centimetre
        ],
        cwd=work_dir,
        timeout_s=120,
    )
    return read_network(net_file, junction_type, params, offset)


def read_network(net_file: Path, junction_type: str, params: ModelParams, insert_offset_m: float) -> Network:
    """Parse a built ``.net.xml``: lane shapes and lengths, and each movement's internal lanes."""
    root = ET.parse(net_file).getroot()
    shapes: dict[str, list[tuple[float, float]]] = {}
    lengths: dict[str, float] = {}
    for lane in root.iter("lane"):
        points = [p.split(",") for p in lane.get("shape", "").split()]
        shapes[lane.get("id", "")] = [(float(x), float(y)) for x, y, *_ in points]
        lengths[lane.get("id", "")] = float(lane.get("length", "nan"))
    found = {j.get("type") for j in root.iter("junction") if j.get("id") == JUNCTION_ID}
    if found != {junction_type}:
        raise ValueError(f"netconvert built junction {JUNCTION_ID} as {found}, not {junction_type}")
    # connection via chains: edge → next lane through internal lanes
    via: dict[tuple[str, str], str] = {}  # (from edge, to edge) -> first internal lane
    internal_next: dict[str, str] = {}  # internal edge -> next internal lane (when split)
    for c in root.iter("connection"):
        frm, to, v = c.get("from", ""), c.get("to", ""), c.get("via")
        if frm.startswith(":"):
            if v:
                internal_next[frm] = v
        elif v:
            via[(frm, to)] = v
    maps: dict[tuple[int, str], dict[str, LaneMap]] = {}
    for (lane_in, mv), path in rowsim_paths(params).items():
        start = via.get((inbound_edge(lane_in), outbound_edge(path.lane_out)))
        if start is None:
            raise ValueError(f"no connection {inbound_edge(lane_in)} → {outbound_edge(path.lane_out)} in {net_file}")
        chain = [start]
        while (nxt := internal_next.get(chain[-1].rpartition("_")[0])) is not None:
            chain.append(nxt)
        total = sum(lengths[i] for i in chain)
        scale = path.junction_length / total
        m = {f"{inbound_edge(lane_in)}_0": LaneMap(-insert_offset_m, 1.0)}
        acc = 0.0
        for lane_id in chain:
            m[lane_id] = LaneMap(path.s_entry + acc * scale, scale)
            acc += lengths[lane_id]
        m[f"{outbound_edge(path.lane_out)}_0"] = LaneMap(path.s_exit, 1.0)
        maps[(lane_in, mv)] = m
    return Network(net_file, junction_type, params, insert_offset_m, maps, shapes, lengths)
