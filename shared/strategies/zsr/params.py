"""ZSR's own parameters (zone-slot reservation, rowsim's own strategy; issue 13); flat names
``zsr_<field>`` when the strategy is registered.

Units in every name: metres (``_m``), seconds (``_s``), ticks (``_ticks``). The tiling is AIM's
(a :class:`~shared.strategies.tiles.Tiling`, as ``AimParams`` is): ZSR books the same footprint-derived
space-time tiles, only every vehicle keeps the book itself; its defaults are finer and its
buffers thinner than AIM4's, since a ZSR vehicle drives its booked profile exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

from shared.model.bounds import bounded, check_bounds
from shared.model.channel import ChannelParams
from shared.model.params import ConfigError, ModelParams
from shared.strategies.tiles import check_tiling

#: a newcomer hears every booking held before it appeared within this many ticks (a holder sends
#: it the tick it first sees the newcomer, delivered the tick after); listen_ticks must exceed it
MIN_LISTEN_TICKS = 3


@dataclass(frozen=True)
class ZsrParams:
    #: Side of one square tile of the junction (m), as AIM's ``tile_m`` [rowsim: 0.5, finer than
    #: AIM4's 1 m, so that the booked zones hug the footprints].
    tile_m: float = bounded(0.5, 0.1, 6.0)
    #: The body is inflated by this on every side before it is swept over the tiles (m), as AIM's
    #: [rowsim: 5 cm; it must exceed the 2.5 mm by which the tick update may lag the booked
    #: profile in the tick the speed limit is reached, a_max·Δt²/8].
    static_buffer_m: float = bounded(0.05, 0.0, 3.0)
    #: A tile's booked interval is widened by this on both sides inside the grid (s), as AIM's
    #: [rowsim: 0: a ZSR vehicle drives its booking exactly, tick by tick; AIM4's 0.1 s allows
    #: for a vehicle that does not].
    internal_time_buffer_s: float = bounded(0.0, 0.0, 5.0)
    #: ... and by this on the grid's outer ring (s), as AIM's [rowsim: 0, as above; AIM4: 0.25 s].
    edge_time_buffer_s: float = bounded(0.0, 0.0, 5.0)
    #: Arc-length step of the tile tables (m), as AIM's ``sample_m``.
    sample_m: float = bounded(0.01, 0.001, 1.0)
    #: A lane head books once its front is this close to its stop line (m) [rowsim].
    book_horizon_m: float = bounded(60.0, 0.0, 2000.0, low_open=True)
    #: A vehicle books no sooner than this many ticks after its first tick, so that every booking
    #: held before it appeared has reached it (ticks) [rowsim; at least MIN_LISTEN_TICKS].
    listen_ticks: int = bounded(5, 0, 1000)
    #: The latest slot a booking looks for: at most this long after the free arrival (s) [rowsim];
    #: with none free that early the head asks again ``retry_s`` later.
    max_wait_s: float = bounded(40.0, 0.1, 600.0)
    #: How soon a head that found no slot, or whose booking lost the tie, searches again (s) [rowsim].
    retry_s: float = bounded(0.5, 0.0, 60.0)
    #: Platoons: a standing vehicle whose leader (same inbound lane, before the line) holds a
    #: booking books right behind it while fewer than this many vehicles of its lane are before
    #: the line ahead of it — the bound of a platoon, and what keeps a crossing lane from
    #: starving (a crossing head waits for at most this many of a stream). 1: lane heads only [rowsim].
    platoon_max: int = bounded(4, 1, 100)
    #: A platoon follower's plan keeps its stopping point this much behind the worst its leader
    #: can do (the leader's line profile once it has crossed, where it stands before), on top of
    #: the length and g0, so that its collision guard never binds (m) [rowsim].
    platoon_margin_m: float = bounded(0.3, 0.0, 50.0)

    def grid_size(self, model: ModelParams) -> int:
        """Tiles along one side of the junction square."""
        return round(2.0 * model.junction_half_m / self.tile_m)

    @property
    def retry_interval_s(self) -> float:
        """The reservation grid's retry rule (s): it never applies, since a ZSR vehicle's own book
        only checks (``ReservationGrid.check``) and never records a rejection."""
        return self.retry_s

    def validate(self, model: ModelParams) -> ZsrParams:
        """Itself, checked (``model``: the parameters it is used with); :class:`ConfigError` if out of range."""
        check_bounds(self, "zsr_")
        check_tiling("zsr_", self.tile_m, self.sample_m, self.static_buffer_m, model)
        inbound = model.spawn_distance_m - model.junction_half_m
        if self.book_horizon_m > inbound:
            raise ConfigError(f"zsr_book_horizon_m must not exceed the inbound lane ({inbound} m)")
        if self.listen_ticks < MIN_LISTEN_TICKS:
            raise ConfigError(f"zsr_listen_ticks must be at least {MIN_LISTEN_TICKS}, got {self.listen_ticks}")
        return self

    def check_channel(self, channel: ChannelParams) -> None:
        """ZSR needs the ideal channel: :class:`ConfigError` otherwise (see the strategy's module)."""
        if not channel.ideal:
            raise ConfigError(
                "zsr needs the ideal V2X channel (v2x_loss = 0, no v2x_prr_table, v2x_range_m = 0, "
                "no latency or jitter): every vehicle must hear every booking the tick after it is sent, "
                "or two vehicles could hold the same slot; it has no acknowledgements to survive losses"
            )
