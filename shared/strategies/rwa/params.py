"""RWA's own parameters (SPEC §6.2); flat names ``rwa_<field>`` in ``--param`` and configurations."""

from __future__ import annotations

from dataclasses import dataclass

from shared.model.bounds import bounded, check_bounds
from shared.model.params import ConfigError, ModelParams
from shared.strategies.base import FollowsChannelDelay


@dataclass(frozen=True)
class RwaParams(FollowsChannelDelay):
    accept_probability: float = bounded(0.5, 0.0, 1.0)  # the owner grants a right-of-way request (paper IV.A)
    max_streams: int = bounded(2, 1, 4)  # streams (vehicles of one inbound lane) in the junction at once [SPEC choice]
    #: Every head standing at its line this long with the junction empty is a deadlock (s) [rowsim].
    deadlock_wait_s: float = bounded(1.0, 0.0, 600.0, low_open=True)
    #: A yielding vehicle may wait this far short of its own conflict zone (m) [rowsim].
    zone_margin_m: float = bounded(0.5, 0.0, 20.0, low_open=True)
    #: A reply that matters (an intention, an assignment, a request's answer) not in after this
    #: long is asked for again, marked as a retransmission (s) [rowsim; issue 14]. Over an ideal
    #: channel every answer is in two ticks after its question, so it never fires there.
    reply_timeout_s: float = bounded(0.4, 0.0, 60.0, low_open=True)
    #: The second of a pair whose first has left its conflict zone (by sensing) and whose
    #: ``release`` has not come after this long takes the pair as released (s) [rowsim; issue 14].
    release_timeout_s: float = bounded(0.3, 0.0, 60.0, low_open=True)
    #: The channel's worst delay the reply time-out allows for each way (ticks): a reply is awaited
    #: ``reply_timeout_s`` plus twice this many ticks before it is asked for again.
    #: -1 (the default): the run's channel's largest delay, ``v2x_latency_ticks + v2x_jitter_ticks``
    #: (0 over the ideal channel, so results there are unchanged) [rowsim; issue 14].
    channel_delay_ticks: int = bounded(-1, -1, 200)
    #: Platoons [paper II.B.2; issue 13]: a lane head and up to this many minus one consecutive
    #: followers of the same intention cross as one body under one order. 1 (the default): no
    #: platoons, and RWA is exactly as without this parameter.
    platoon_max: int = bounded(1, 1, 16)
    #: A follower is in its predecessor's platoon only if its front is within g0 + 1 m + this
    #: headway × its speed of the predecessor's rear (s) — the car-following gap with slack [rowsim].
    platoon_headway_s: float = bounded(1.5, 0.0, 10.0)
    #: No platoon forms while a lane head of another lane in the control zone has stood this
    #: long (s): a waiting crossing stream is never made to wait for a platoon [rowsim].
    platoon_starve_s: float = bounded(0.0, 0.0, 600.0)

    def validate(self, model: ModelParams) -> RwaParams:
        """Itself, checked (``model``: the parameters it is used with); :class:`ConfigError` if out of range."""
        check_bounds(self, "rwa_")
        if min(self.reply_timeout_s, self.release_timeout_s) < 3 * model.dt_s - 1e-9:
            # an answer takes two ticks over the ideal channel: a shorter time-out would fire there
            raise ConfigError("rwa_reply_timeout_s and rwa_release_timeout_s must be at least three ticks")
        return self
