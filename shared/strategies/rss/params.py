"""RSS's own parameters (SPEC §6.1); flat names ``rss_<field>`` in ``--param`` and configurations."""

from __future__ import annotations

from dataclasses import dataclass

from shared.model.params import ConfigError, ModelParams


@dataclass(frozen=True)
class RssParams:
    #: A vehicle is "stopped at the stop line" when it stands with its front within this of the
    #: line (m) [choice].
    stopped_window_m: float = 0.5
    #: If true, even the priority vehicle must come to a stop at its line before it enters (an
    #: all-way-stop reading of "right of way is given, not taken") [rowsim: off, see docs/results.md].
    stop_before_entry: bool = False

    def validate(self, model: ModelParams) -> RssParams:
        """Itself, checked (``model``: the parameters it is used with); :class:`ConfigError` if out of range."""
        if not self.stopped_window_m > 0:
            raise ConfigError(f"rss_stopped_window_m must be > 0, got {self.stopped_window_m}")
        return self
