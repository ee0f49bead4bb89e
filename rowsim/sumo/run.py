"""One SUMO run on rowsim's demand, measured in rowsim's terms: :func:`run_sumo`.

The ``sumo`` binary is run once, with

* ``--step-length 0.1`` and ``--step-method.ballistic``: rowsim's tick and its update
  s' = s + (v + v')/2·Δt (SPEC §4); SUMO's default Euler update s' = s + v'·Δt would move a
  vehicle further than any speed profile between v and v' allows, which rowsim's checker flags;
* ``--collision.check-junctions --collision.action warn``: collisions, also between vehicles on
  internal lanes, are reported and the vehicles drive on; ``--collision.mingap-factor 0`` makes
  only touching bodies a collision (rowsim's checker reports gaps below g0 separately);
* ``--time-to-teleport -1``: no vehicle is ever teleported out of a jam (a jam stays a jam and
  shows as a run that did not drain); ``--max-depart-delay -1``: an arrival waits in the insertion
  queue however long it takes;
* tripinfo, FCD (with accelerations), collision output and a log, at 9 decimals (rowsim's
  checker allows 1e-6 m of numerical slack); with ``fcd=False`` no FCD: SUMO as a study runs it,
  writing only what delay and throughput need (tripinfo; the collision output and the log, which
  are written only when something happens), the same simulation otherwise;
* ``--end`` = duration + max drain (s).
"""

from __future__ import annotations

import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from shared.model.geometry import World
from shared.model.params import ModelParams
from shared.results.metrics import VehicleRow, summarize_vehicles

from .binaries import SumoFailed, binary, die_with_parent, environment, sumo_version
from .convert import Converter, TraceRow, trip_rows
from .demand import write_routes
from .network import JUNCTION_TYPES, build_network, geometry_params
from .outputs import count_log_warnings, iter_fcd, read_collisions, read_tripinfo, simulation_end_s

STEP_S = 0.1  # SUMO step length = rowsim's tick (s)


def unchecked() -> dict:
    """The safety verdict of a run without FCD: nothing was checked, so nothing is claimed."""
    return {"safe": None, "ticks_checked": 0, "violations": {}, "first_violations": []}


@dataclass
class SumoRun:
    """What one SUMO run gave, in rowsim's terms (times in s, lengths in m).

    * ``vehicles`` — one ``VehicleRow`` per arrival (arrival, SUMO insertion, junction entry,
      exit at rowsim's exit point; rowsim's path length and free-flow time, see :func:`run_sumo`);
    * ``safety`` — rowsim's ``SafetyChecker.verdict()`` over every tick of SUMO's trace mapped
      onto rowsim's paths (of the run's junction size); :func:`unchecked` (``safe`` None) for a
      run without FCD (``run_sumo(fcd=False)``), which has no trace to check;
    * ``trace`` — ``trace.csv`` rows, only when asked for (``keep_trace``);
    * ``end_s`` — the last tick a vehicle was on the road when the run drained, else SUMO's end;
    * ``overlap_pairs`` — distinct vehicle pairs whose footprints overlapped in rowsim's check,
      by rowsim's conflict kind (``cross``, ``merge``, ``near``, ``same_lane``, ``none``), the
      ``opposing_left`` ones among them, and by movement pair (``"1L+5L"``);
    * ``sumo_warnings`` — SUMO's log warnings by kind (collision, emergency_braking, teleport, …);
    * ``sumo_collisions`` — SUMO's collision output: events by type, distinct pairs, first time;
    * ``max_mapping_error_m`` — the largest distance between SUMO's front-bumper point and the
      point of rowsim's path at the mapped arc length (how exactly the trace is rowsim's); 0
      without FCD;
    * ``sumo_wall_s`` — wall time of the ``sumo`` binary; ``wall_s`` — of the whole call.
    """

    model: str
    seed: int
    rate_veh_per_lane_h: float
    duration_s: float
    max_drain_s: float
    junction_half_m: float
    vehicles: list[VehicleRow]
    safety: dict
    overlap_pairs: dict[str, int]
    end_s: float
    drained: bool
    sumo_warnings: dict[str, int]
    sumo_collisions: dict
    max_mapping_error_m: float
    sumo_wall_s: float
    wall_s: float
    sumo_version: str = ""
    trace: list[TraceRow] = field(default_factory=list)
    work_dir: Path | None = None  # where SUMO's files were kept; None when they were deleted

    @property
    def safe(self) -> bool:
        """rowsim's verdict: no violation of any kind in SUMO's trace (False when unchecked)."""
        return bool(self.safety["safe"])

    def summary(self) -> dict:
        """rowsim's traffic figures (``summarize_vehicles``) with this run's SUMO facts."""
        return {
            "strategy": f"sumo_{self.model}",
            "rate_veh_per_lane_h": self.rate_veh_per_lane_h,
            "seed": self.seed,
            "duration_s": self.duration_s,
            "junction_half_m": self.junction_half_m,
            **summarize_vehicles(self.vehicles, self.duration_s, self.end_s, self.drained),
            "end_s": round(self.end_s, 6),
            "safe": self.safety,
            "overlap_pairs": self.overlap_pairs,
            "sumo_warnings": self.sumo_warnings,
            "sumo_collisions": self.sumo_collisions,
            "max_mapping_error_m": round(self.max_mapping_error_m, 6),
            "sumo_version": self.sumo_version,
            "sumo_wall_s": round(self.sumo_wall_s, 3),
            "wall_s": round(self.wall_s, 3),
        }


def sumo_command(end_s: float, seed: int, fcd: bool = True) -> list[str]:
    """The ``sumo`` arguments of a run in a folder holding ``net.net.xml`` and ``demand.rou.xml``;
    ``fcd``: also the trace of every vehicle at every step (``fcd.xml``)."""
    fcd_options = ["--fcd-output=fcd.xml", "--fcd-output.acceleration=true"] if fcd else []
    return [
        str(binary("sumo")),
        "--net-file=net.net.xml",
        "--route-files=demand.rou.xml",
        f"--step-length={STEP_S}",
        "--step-method.ballistic=true",
        "--begin=0",
        f"--end={end_s:.3f}",
        "--collision.check-junctions=true",
        "--collision.action=warn",
        "--collision.mingap-factor=0",
        "--collision-output=collisions.xml",
        "--time-to-teleport=-1",
        "--max-depart-delay=-1",
        "--tripinfo-output=tripinfo.xml",
        "--tripinfo-output.write-unfinished=true",
        *fcd_options,
        "--precision=9",
        "--aggregate-warnings=-1",
        "--no-step-log=true",
        "--log=sumo.log",
        f"--seed={seed}",
    ]


def run_sumo(
    model: str,
    seed: int,
    rate: float,
    duration_s: float,
    max_drain_s: float,
    junction_half_m: float = 3.0,
    work_dir: Path | None = None,
    keep_trace: bool = False,
    tau_s: float | None = None,
    delay_params: ModelParams | None = None,
    timeout_s: float = 3600.0,
    fcd: bool = True,
) -> SumoRun:
    """Run SUMO's junction ``model`` (``allway_stop``, ``priority``, ``right_before_left``) on the
    demand of ``generate(seed, rate, duration_s)`` (rate in veh/(lane·h)).

    The network follows SPEC §1 with a junction of half-size ``junction_half_m`` (m; SPEC: 3).
    SUMO's files go to ``work_dir`` (kept) or to a temporary folder (deleted). ``tau_s`` overrides
    the Krauss tau (default rowsim's reaction time, 1 s).

    Path lengths and free-flow times (hence delay and ideal throughput) are those of the geometry
    SUMO drove: for SPEC's junction exactly ``World(ModelParams())``'s. For a larger box the paths
    differ (right turns 5 m shorter and left ones 1.1 m shorter with 11 m, i.e. 1 s and 0.2 s of
    free-flow time); pass ``delay_params=ModelParams()`` to measure delay against SPEC's paths
    anyway. Raises ``SumoMissing`` when SUMO is not installed and ``SumoFailed`` when a binary
    fails; runs longer than ``timeout_s`` (wall, s) are stopped.

    ``fcd=False`` runs SUMO as a study would, without its trace (FCD at every step, most of the
    time a run takes here: writing it, reading it back, checking it): the same simulation, the
    vehicle rows from tripinfo alone (:func:`~rowsim.sumo.convert.trip_rows`: exit at SUMO's
    arrival step, no junction entry), no safety verdict (:func:`unchecked`); ``keep_trace``
    is then refused.
    """
    if model not in JUNCTION_TYPES:
        raise ValueError(f"SUMO junction model must be one of {', '.join(JUNCTION_TYPES)}, got {model!r}")
    if not (rate >= 0 and duration_s > 0 and max_drain_s >= 0):
        raise ValueError("rate must be >= 0, duration_s > 0 and max_drain_s >= 0")
    if keep_trace and not fcd:
        raise ValueError("keep_trace needs SUMO's FCD (fcd=True)")
    t0 = time.perf_counter()
    binary("sumo")  # SumoMissing with the install hint, before any work
    opts = (keep_trace, tau_s, delay_params, timeout_s, fcd)
    if work_dir is None:
        with tempfile.TemporaryDirectory(prefix="rowsim-sumo-") as tmp:
            run = _run_in(Path(tmp), model, seed, rate, duration_s, max_drain_s, junction_half_m, *opts)
        run.work_dir = None
    else:
        run = _run_in(Path(work_dir), model, seed, rate, duration_s, max_drain_s, junction_half_m, *opts)
    run.wall_s = time.perf_counter() - t0
    return run


def _run_in(
    work: Path,
    model: str,
    seed: int,
    rate: float,
    duration_s: float,
    max_drain_s: float,
    junction_half_m: float,
    keep_trace: bool,
    tau_s: float | None,
    delay_params: ModelParams | None,
    timeout_s: float,
    fcd: bool,
) -> SumoRun:
    work.mkdir(parents=True, exist_ok=True)
    params = geometry_params(junction_half_m)
    network = build_network(work, model, params)
    arrivals = write_routes(work / "demand.rou.xml", seed, rate, duration_s, params, tau_s)
    end_limit = duration_s + max_drain_s
    t0 = time.perf_counter()
    proc = subprocess.run(
        sumo_command(end_limit, seed, fcd),
        cwd=work,
        env=environment(),
        capture_output=True,
        text=True,
        timeout=timeout_s,
        preexec_fn=die_with_parent,  # no sumo left running if this process is killed
    )
    sumo_wall = time.perf_counter() - t0
    log = (work / "sumo.log").read_text() if (work / "sumo.log").exists() else proc.stdout + proc.stderr
    if proc.returncode != 0:
        raise SumoFailed(f"sumo exited with {proc.returncode} in {work}:\n{log[-3000:]}")
    world = World(params)
    reference = world if delay_params is None else World(delay_params)
    by_id = {a.vehicle_id: a for a in arrivals}
    converter = Converter(network, by_id, world, reference, STEP_S, keep_trace=keep_trace)
    if fcd:
        for t_s, vehicles in iter_fcd(work / "fcd.xml"):
            converter.step(t_s, vehicles)
    trips = read_tripinfo(work / "tripinfo.xml")
    rows = converter.vehicle_rows(trips) if fcd else trip_rows(by_id, trips, reference)
    drained = all(r.exit_s is not None for r in rows)
    if drained:
        last_arrival = max((t.arrival_s for t in trips.values() if t.arrival_s is not None), default=0.0)
        end_s = max(last_arrival, converter.last_busy_s)
    else:
        end_s = simulation_end_s(log) or end_limit
    return SumoRun(
        model=model,
        seed=seed,
        rate_veh_per_lane_h=rate,
        duration_s=duration_s,
        max_drain_s=max_drain_s,
        junction_half_m=junction_half_m,
        vehicles=rows,
        safety=converter.checker.verdict() if fcd else unchecked(),
        overlap_pairs=converter.overlaps_by_kind(),
        end_s=end_s,
        drained=drained,
        sumo_warnings=count_log_warnings(log),
        sumo_collisions=read_collisions(work / "collisions.xml"),
        max_mapping_error_m=converter.max_mapping_error_m,
        sumo_wall_s=sumo_wall,
        wall_s=0.0,
        sumo_version=sumo_version(),
        trace=converter.trace,
        work_dir=work,
    )
