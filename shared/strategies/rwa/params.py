"""RWA's own parameters (SPEC §6.2); flat names ``rwa_<field>`` in ``--param`` and configurations."""

from __future__ import annotations

from dataclasses import dataclass

from shared.model.params import ConfigError, ModelParams


@dataclass(frozen=True)
class RwaParams:
    accept_probability: float = 0.5  # the owner grants a right-of-way request (paper IV.A)
    max_streams: int = 2  # streams (vehicles of one inbound lane) in the junction at once [SPEC choice]
    #: Every head standing at its line this long with the junction empty is a deadlock (s) [rowsim].
    deadlock_wait_s: float = 1.0
    #: A yielding vehicle may wait this far short of its own conflict zone (m) [rowsim].
    zone_margin_m: float = 0.5
    #: A reply that matters (an intention, an assignment, a request's answer) not in after this
    #: long is asked for again, marked as a retransmission (s) [rowsim; issue 14]. Over an ideal
    #: channel every answer is in two ticks after its question, so it never fires there.
    reply_timeout_s: float = 0.4
    #: The second of a pair whose first has left its conflict zone (by sensing) and whose
    #: ``release`` has not come after this long takes the pair as released (s) [rowsim; issue 14].
    release_timeout_s: float = 0.3

    def validate(self, model: ModelParams) -> RwaParams:
        """Itself, checked (``model``: the parameters it is used with); :class:`ConfigError` if out of range."""
        if not 0.0 <= self.accept_probability <= 1.0:
            raise ConfigError(f"rwa_accept_probability must be in [0, 1], got {self.accept_probability}")
        for name in ("max_streams", "deadlock_wait_s", "zone_margin_m", "reply_timeout_s", "release_timeout_s"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"rwa_{name} must be > 0, got {getattr(self, name)}")
        if min(self.reply_timeout_s, self.release_timeout_s) < 3 * model.dt_s - 1e-9:
            # an answer takes two ticks over the ideal channel: a shorter time-out would fire there
            raise ConfigError("rwa_reply_timeout_s and rwa_release_timeout_s must be at least three ticks")
        return self
