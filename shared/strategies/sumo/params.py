"""The SUMO baselines' own parameters; flat names ``sumo_<field>`` in ``--param`` and configurations."""

from __future__ import annotations

import math
from dataclasses import dataclass

from shared.model.params import ConfigError, ModelParams


@dataclass(frozen=True)
class SumoParams:
    #: half the side of SUMO's junction box (m): SPEC's 3; SUMO's own collision checks fire between
    #: opposing left turners in it, so a larger box can be measured beside it (docs/sumo.md)
    junction_half_m: float = 3.0
    tau_s: float = 1.0  # Krauss' tau, in place of rowsim's reaction time rho (s)

    def validate(self, model: ModelParams) -> SumoParams:
        """Itself, checked against ``model``; :class:`ConfigError` if out of range."""
        if not (math.isfinite(self.junction_half_m) and model.lane_width_m <= self.junction_half_m <= 20.0):
            raise ConfigError(f"sumo_junction_half_m must be from a lane width to 20 m, got {self.junction_half_m}")
        if not (math.isfinite(self.tau_s) and 0 < self.tau_s <= 5):
            raise ConfigError(f"sumo_tau_s must be in (0, 5] s, got {self.tau_s}")
        return self
