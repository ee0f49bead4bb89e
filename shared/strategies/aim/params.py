"""AIM's own parameters (Dresner & Stone, JAIR 31, 2008; issue 12); flat names ``aim_<field>`` when
the strategy is registered.

Units in every name: metres (``_m``), seconds (``_s``). The defaults of the tiling and the buffers
are AIM4's (``spartalab/aim``: ``granularity`` 1.0 m, static buffer 0.25 m, time buffers 0.10 s on
internal tiles and 0.25 s on edge tiles); the others are [rowsim] choices.
"""

from __future__ import annotations

from dataclasses import dataclass

from shared.model.bounds import bounded, check_bounds
from shared.model.params import ConfigError, ModelParams
from shared.strategies.base import FollowsChannelDelay
from shared.strategies.tiles import check_tiling


@dataclass(frozen=True)
class AimParams(FollowsChannelDelay):
    #: Side of one square tile of the junction (m); the junction side must be a whole number of
    #: tiles (6 × 6 by default). (AIM4: ``granularity`` = 1.0)
    tile_m: float = bounded(1.0, 0.1, 6.0)
    #: The body is inflated by this on every side before it is swept over the tiles (m). (AIM4)
    static_buffer_m: float = bounded(0.25, 0.0, 3.0)
    #: A tile's occupied interval is widened by this on both sides for tiles inside the grid (s). (AIM4)
    internal_time_buffer_s: float = bounded(0.1, 0.0, 5.0)
    #: ... and by this for the tiles of the grid's outer ring, where vehicles enter and leave (s). (AIM4)
    edge_time_buffer_s: float = bounded(0.25, 0.0, 5.0)
    #: A rejected vehicle asks again no sooner than this after its last rejection; the manager
    #: rejects earlier retries as ``retry_too_soon`` (s) [rowsim].
    retry_interval_s: float = bounded(0.5, 0.0, 60.0, low_open=True)
    #: A vehicle starts asking once its front is this close to its stop line (m) [rowsim]; a
    #: vehicle-side setting, checked here against the length of the inbound lane.
    request_horizon_m: float = bounded(50.0, 0.0, 2000.0, low_open=True)
    #: Step of arc length at which the inflated body is swept over the tiles when the tables are
    #: built; every tile's arc-length interval is rounded outward by one step (m) [rowsim].
    sample_m: float = bounded(0.01, 0.001, 1.0)
    #: The channel's worst delay a vehicle allows for each way (ticks) [rowsim; issue 14]: it waits
    #: 2 + 2 × this many ticks for an answer, proposes the arrival of the state it will be in then,
    #: and takes an answer that comes any time up to then. 0: the ideal channel's two ticks.
    #: -1 (the default): the run's channel's largest delay, ``v2x_latency_ticks + v2x_jitter_ticks``
    #: (0 over the ideal channel, so results there are unchanged) [rowsim; issue 14].
    channel_delay_ticks: int = bounded(-1, -1, 200)

    def grid_size(self, model: ModelParams) -> int:
        """Tiles along one side of the junction square."""
        return round(2.0 * model.junction_half_m / self.tile_m)

    def validate(self, model: ModelParams) -> AimParams:
        """Itself, checked (``model``: the parameters it is used with); :class:`ConfigError` if out of range."""
        check_bounds(self, "aim_")
        check_tiling("aim_", self.tile_m, self.sample_m, self.static_buffer_m, model)
        inbound = model.spawn_distance_m - model.junction_half_m
        if self.request_horizon_m > inbound:
            raise ConfigError(f"aim_request_horizon_m must not exceed the inbound lane ({inbound} m)")
        if self.retry_interval_s < model.dt_s:
            raise ConfigError(f"aim_retry_interval_s must be at least one tick ({model.dt_s} s)")
        return self
