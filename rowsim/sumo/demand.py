"""rowsim's demand as a SUMO route file: the same vehicles, lanes, movements and arrival times.

Each arrival of ``shared.model.demand.generate`` becomes one SUMO ``<vehicle>`` with the same id,
route ``in<lane> → out<outbound lane>``, and ``depart`` = its arrival time. The insertion
attributes make SUMO's insertion queue play the role of rowsim's point queue (SPEC §3):

* ``departPos`` = one vehicle length: the inbound edge starts one vehicle length before rowsim's
  spawn point, so the front is on the spawn point, rowsim's s = 0, and the rear on the edge's
  start (SUMO's ``departPos="base"`` would put the front 0.1 m further on);
* ``departSpeed="max"``: the highest speed the car-following model allows given the vehicle
  ahead, up to the vehicle's speed limit (rowsim: "the highest speed that rule allows");
* ``departLane="0"``: the single lane.

A vehicle that cannot be inserted stays in SUMO's insertion queue and is tried again every step,
behind it every later vehicle of the same edge (``--max-depart-delay`` is unlimited): its waiting
is delay, because delay is measured from ``depart``, the arrival time.

Vehicle types (SPEC §1, §4, §5): length 3.5 m, width 1.8 m, accel 2, decel 2 (comfortable),
emergencyDecel 6 m/s², minGap 1 m (g0), sigma 0 (no driver imperfection), speedFactor 1 with no
deviation, tau 1 s. ``tau`` is the Krauss model's reaction time / desired headway; its safe speed
keeps a gap of about v·tau + v²/(2b) − v_leader²/(2b) + minGap, which has the structure of paper
eq. 1 with ρ = tau, so tau = rowsim's ρ = 1 s (Krauss assumes the leader brakes at its ``decel``,
2 m/s², where rowsim assumes 6 m/s²: SUMO follows somewhat closer at speed). One type per
movement carries the speed limit by intention over the whole path (``maxSpeed`` 10 m/s straight,
5 m/s turning).
"""

from __future__ import annotations

from pathlib import Path

from shared.model.demand import Arrival, generate
from shared.model.geometry import INBOUND_LANES, MOVEMENTS, outbound_lane
from shared.model.params import ModelParams

from .network import inbound_edge, outbound_edge


def vtype_id(movement: str) -> str:
    return f"veh_{movement}"


def route_id(lane_in: int, movement: str) -> str:
    return f"r{lane_in}{movement}"


def vtypes_xml(params: ModelParams, tau_s: float | None = None) -> str:
    """The three vehicle types (one per movement) as XML elements."""
    tau = params.reaction_time_s if tau_s is None else tau_s
    rows = []
    for mv in MOVEMENTS:
        rows.append(
            f'  <vType id="{vtype_id(mv)}" vClass="passenger" carFollowModel="Krauss" '
            f'length="{params.vehicle_length_m}" width="{params.vehicle_width_m}" '
            f'minGap="{params.standstill_gap_m}" accel="{params.accel_max_mps2}" decel="{params.brake_min_mps2}" '
            f'emergencyDecel="{params.brake_max_mps2}" sigma="0" tau="{tau}" '
            f'maxSpeed="{params.speed_limit_mps(mv)}" speedFactor="1" speedDev="0"/>'
        )
    return "\n".join(rows)


def routes_xml(arrivals: list[Arrival], params: ModelParams, tau_s: float | None = None) -> str:
    """The route file: vehicle types, one route per movement, and one vehicle per arrival."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<routes>", vtypes_xml(params, tau_s)]
    for lane in INBOUND_LANES:
        for mv in MOVEMENTS:
            edges = f"{inbound_edge(lane)} {outbound_edge(outbound_lane(lane, mv))}"
            lines.append(f'  <route id="{route_id(lane, mv)}" edges="{edges}"/>')
    for a in sorted(arrivals, key=lambda a: (a.arrival_s, a.vehicle_id)):
        lines.append(
            f'  <vehicle id="{a.vehicle_id}" type="{vtype_id(a.movement)}" route="{route_id(a.lane_in, a.movement)}" '
            f'depart="{a.arrival_s:.3f}" departLane="0" departPos="{params.vehicle_length_m}" departSpeed="max"/>'
        )
    lines.append("</routes>")
    return "\n".join(lines) + "\n"


def write_routes(
    path: Path,
    seed: int,
    rate_veh_per_lane_h: float,
    duration_s: float,
    params: ModelParams,
    tau_s: float | None = None,
) -> list[Arrival]:
    """Write the route file of ``generate(seed, rate, duration)`` to ``path``; return the arrivals.

    SUMO's time resolution is 1 ms: departures are written to the millisecond.
    """
    arrivals = generate(seed, rate_veh_per_lane_h, duration_s)
    Path(path).write_text(routes_xml(arrivals, params, tau_s))
    return arrivals


def read_routes(path: Path) -> list[tuple[int, int, str, float]]:
    """(vehicle id, inbound lane, movement, depart s) of every vehicle in a route file written here."""
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    routes = {r.get("id"): r.get("edges", "").split() for r in root.iter("route")}
    out = []
    for v in root.iter("vehicle"):
        edges = routes[v.get("route")]
        lane_in = int(edges[0].removeprefix("in"))
        mv = v.get("type", "").removeprefix("veh_")
        out.append((int(v.get("id", "-1")), lane_in, mv, float(v.get("depart", "nan"))))
    return out
