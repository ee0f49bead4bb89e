"""The SUMO baselines' own parameters; flat names ``sumo_<field>`` in ``--param`` and configurations."""

from __future__ import annotations

from dataclasses import dataclass

from shared.model.bounds import bounded, check_bounds
from shared.model.params import ConfigError, ModelParams


@dataclass(frozen=True)
class SumoParams:
    #: half the side of SUMO's junction box (m): SPEC's 3; SUMO's own collision checks fire between
    #: opposing left turners in it, so a larger box can be measured beside it (docs/sumo.md)
    junction_half_m: float = bounded(3.0, 1.0, 20.0)
    tau_s: float = bounded(1.0, 0.0, 5.0, low_open=True)  # Krauss' tau, in place of rowsim's reaction time rho (s)

    def validate(self, model: ModelParams) -> SumoParams:
        """Itself, checked against ``model``; :class:`ConfigError` if out of range."""
        check_bounds(self, "sumo_")
        if self.junction_half_m < model.lane_width_m:
            raise ConfigError(f"sumo_junction_half_m must be from a lane width to 20 m, got {self.junction_half_m}")
        return self
