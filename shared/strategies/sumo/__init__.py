"""SUMO's junction models as baselines on rowsim's demand (issue 12): all-way stop, priority,
right before left. SUMO plays them (``rowsim.sumo``), not rowsim's vehicle agents: the specs say so
with ``engine="sumo"``, and rowsim's runners hand such a run to SUMO. Their names join the others
in every sweep, report and comparison."""

from __future__ import annotations

from typing import Any

from shared.model.geometry import World
from shared.strategies.registry import StrategySpec
from shared.strategies.sumo.params import SumoParams

#: strategy name → SUMO's junction type
MODELS = {
    "sumo_allway_stop": "allway_stop",
    "sumo_priority": "priority",
    "sumo_right_before_left": "right_before_left",
}


def _not_agents(world: World, params: Any) -> Any:
    raise TypeError("a SUMO baseline is played by SUMO (rowsim.sumo), not by rowsim's vehicle agents")


SPECS = tuple(
    StrategySpec(
        name=name,
        build=_not_agents,
        params=SumoParams,
        summary=f"SUMO 1.x's stock '{model}' junction on the same demand; no V2X (a baseline, played by SUMO)",
        engine="sumo",
    )
    for name, model in MODELS.items()
)

__all__ = ["MODELS", "SPECS", "SumoParams"]
