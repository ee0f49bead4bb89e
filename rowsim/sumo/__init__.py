"""SUMO's junction models on rowsim's demand and geometry (issue 12: the field's baselines).

``run_sumo(model, seed, rate, duration_s, max_drain_s, junction_half_m)`` builds the SPEC §1
intersection as a SUMO network, feeds it exactly the arrivals of ``shared.model.demand.generate``,
runs the ``sumo`` binary, and returns a :class:`SumoRun` in rowsim's terms: ``VehicleRow`` rows
(delay by rowsim's definition), rowsim's ``SafetyChecker`` verdict over SUMO's trace, and SUMO's
own collision and emergency-braking warnings. Needs the optional ``eclipse-sumo`` package:
``pip install -e '.[sumo]'``; :func:`sumo_available` says whether it is there.
"""

from .binaries import INSTALL_HINT, SumoFailed, SumoMissing, sumo_available
from .convert import TraceRow
from .network import JUNCTION_TYPES, geometry_params
from .run import SumoRun, run_sumo

__all__ = [
    "INSTALL_HINT",
    "JUNCTION_TYPES",
    "SumoFailed",
    "SumoMissing",
    "SumoRun",
    "TraceRow",
    "geometry_params",
    "run_sumo",
    "sumo_available",
]
