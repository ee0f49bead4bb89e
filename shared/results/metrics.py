"""What is measured (SPEC §7): delay, throughput, ideal throughput, communication per vehicle.

Pure functions over the vehicle table a run produced; the recorder and the metrics service both
use them, so there is one definition of each figure.
"""

from __future__ import annotations

from dataclasses import dataclass
from statistics import fmean


@dataclass
class VehicleRow:
    vehicle_id: int
    lane_in: int
    movement: str
    arrival_s: float
    path_length_m: float
    free_flow_s: float
    insert_s: float | None = None
    exit_s: float | None = None
    enter_junction_s: float | None = None
    note: str = ""

    @property
    def delay_s(self) -> float | None:
        """(exit − arrival) − path length / speed limit; None before the vehicle exits."""
        if self.exit_s is None:
            return None
        return (self.exit_s - self.arrival_s) - self.free_flow_s

    def delay_until(self, end_s: float) -> float:
        """The delay, counting a vehicle that has not exited as exiting at ``end_s``."""
        exit_s = end_s if self.exit_s is None else self.exit_s
        return (exit_s - self.arrival_s) - self.free_flow_s


def summarize_vehicles(rows: list[VehicleRow], duration_s: float, end_s: float, drained: bool) -> dict:
    """The traffic figures of SPEC §7 for the vehicles that arrived in the demand window.

    ``end_s`` is when the run stopped (after draining). When it did not drain, vehicles still in
    the model are counted with delay up to ``end_s``, and the all-vehicle average is a lower bound.
    """
    arrived = [r for r in rows if r.arrival_s < duration_s]
    exited_in_window = [r for r in arrived if r.exit_s is not None and r.exit_s <= duration_s]
    ideal = [r for r in arrived if r.arrival_s + r.free_flow_s <= duration_s]
    all_delays = [r.delay_until(end_s) for r in arrived]
    return {
        "generated": len(arrived),
        "ideal_throughput": len(ideal),
        "throughput": len(exited_in_window),
        "throughput_ratio": (len(exited_in_window) / len(ideal)) if ideal else None,
        "avg_delay_exited_s": fmean(r.delay_until(duration_s) for r in exited_in_window) if exited_in_window else None,
        "avg_delay_all_s": fmean(all_delays) if all_delays else None,
        "avg_delay_all_is_lower_bound": not drained,
        "exited_total": sum(1 for r in arrived if r.exit_s is not None),
        "drained": drained,
    }


def per_vehicle(total: float, vehicles: int) -> float:
    return total / vehicles if vehicles else 0.0


def breakdown(rows: list[VehicleRow], duration_s: float, end_s: float, drained: bool, key) -> dict[str, dict]:
    """:func:`summarize_vehicles` for each group of vehicles, e.g. by lane or by movement."""
    groups: dict[str, list[VehicleRow]] = {}
    for r in rows:
        groups.setdefault(str(key(r)), []).append(r)
    return {k: summarize_vehicles(v, duration_s, end_s, drained) for k, v in sorted(groups.items())}


def timeline(rows: list[VehicleRow], end_s: float, step_s: float = 60.0) -> list[dict]:
    """Per simulated minute: arrivals, exits, and the mean delay of the vehicles that exited in it."""
    n = int(end_s // step_s) + 1
    arrived = [0] * n
    exited = [0] * n
    delays: list[list[float]] = [[] for _ in range(n)]
    for r in rows:
        i = int(r.arrival_s // step_s)
        if i < n:
            arrived[i] += 1
        if r.exit_s is not None:
            j = min(int(r.exit_s // step_s), n - 1)
            exited[j] += 1
            delays[j].append(r.delay_until(r.exit_s))
    return [
        {
            "minute": i,
            "start_s": i * step_s,
            "arrived": arrived[i],
            "exited": exited[i],
            "avg_delay_exited_s": fmean(delays[i]) if delays[i] else None,
        }
        for i in range(n)
    ]
