"""Reading what ``sumo`` wrote: tripinfo, FCD (streamed), collision output and its log."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple


@dataclass(frozen=True)
class TripInfo:
    """One ``<tripinfo>``: times in s, speeds in m/s; ``arrival_s`` None when it never arrived."""

    vehicle_id: int
    depart_s: float | None
    arrival_s: float | None
    arrival_speed_mps: float | None
    depart_delay_s: float | None


def _opt(value: str | None) -> float | None:
    if value is None or value == "":
        return None
    x = float(value)
    return None if x < 0 else x


def read_tripinfo(path: Path) -> dict[int, TripInfo]:
    """Every vehicle of a tripinfo file (``--tripinfo-output.write-unfinished`` included)."""
    out: dict[int, TripInfo] = {}
    for _, el in ET.iterparse(path):
        if el.tag == "tripinfo":
            vid = int(el.get("id", "-1"))
            arrived = _opt(el.get("arrival"))
            out[vid] = TripInfo(
                vid,
                _opt(el.get("depart")),
                arrived,
                _opt(el.get("arrivalSpeed")) if arrived is not None else None,
                _opt(el.get("departDelay")),
            )
            el.clear()
    return out


class FcdVehicle(NamedTuple):
    """One vehicle in one FCD timestep: SUMO's front-bumper point (m), angle (deg, clockwise from
    north), speed (m/s), acceleration (m/s²), lane id and position on it (m)."""

    vehicle_id: int
    x_m: float
    y_m: float
    angle_deg: float
    speed_mps: float
    accel_mps2: float
    lane: str
    pos_m: float


def iter_fcd(path: Path) -> Iterator[tuple[float, list[FcdVehicle]]]:
    """(time s, vehicles) of every timestep of an FCD file, streamed (memory stays small)."""
    vehicles: list[FcdVehicle] = []
    for event, el in ET.iterparse(path, events=("start", "end")):
        if event == "start":
            if el.tag == "timestep":
                vehicles = []
            continue
        if el.tag == "vehicle":
            g = el.get
            vehicles.append(
                FcdVehicle(
                    int(g("id", "-1")),
                    float(g("x", "nan")),
                    float(g("y", "nan")),
                    float(g("angle", "nan")),
                    float(g("speed", "nan")),
                    float(g("acceleration", "nan")),
                    g("lane", ""),
                    float(g("pos", "nan")),
                )
            )
        elif el.tag == "timestep":
            yield float(el.get("time", "nan")), vehicles
            el.clear()


def read_collisions(path: Path) -> dict:
    """SUMO's collision output summarised: events by type, distinct vehicle pairs, first time (s)."""
    if not Path(path).exists():
        return {"events": 0, "by_type": {}, "pairs": 0, "first_s": None}
    by_type: Counter[str] = Counter()
    pairs: set[tuple[str, str]] = set()
    first: float | None = None
    for _, el in ET.iterparse(path):
        if el.tag == "collision":
            by_type[el.get("type", "?")] += 1
            a, b = el.get("collider", ""), el.get("victim", "")
            pairs.add((min(a, b), max(a, b)))
            t = float(el.get("time", "nan"))
            first = t if first is None else min(first, t)
            el.clear()
    return {
        "events": sum(by_type.values()),
        "by_type": dict(sorted(by_type.items())),
        "pairs": len(pairs),
        "first_s": first,
    }


#: What a SUMO log warning is about, tested in this order; the first match counts.
WARNING_KINDS = (
    ("collision", re.compile(r"collision with", re.I)),
    ("emergency_braking", re.compile(r"emergency braking", re.I)),
    ("teleport", re.compile(r"teleport", re.I)),
    ("emergency_stop", re.compile(r"emergency stop", re.I)),
)


def count_log_warnings(log_text: str) -> dict[str, int]:
    """Warnings of a SUMO log by kind (``collision``, ``emergency_braking``, ``teleport``,
    ``emergency_stop``, ``other``); errors count as ``error``."""
    counts: Counter[str] = Counter({**{k: 0 for k, _ in WARNING_KINDS}, "other": 0, "error": 0})
    for line in log_text.splitlines():
        if line.startswith("Error"):
            counts["error"] += 1
        if not line.startswith("Warning"):
            continue
        for kind, pattern in WARNING_KINDS:
            if pattern.search(line):
                counts[kind] += 1
                break
        else:
            counts["other"] += 1
    return dict(counts)


def simulation_end_s(log_text: str) -> float | None:
    """The time SUMO says it ended at (``Simulation ended at time: X``), s."""
    m = re.search(r"Simulation ended at time:\s*([0-9]+(?:\.[0-9]+)?)", log_text)  # "… 1800.000." ends a sentence
    return float(m.group(1)) if m else None
