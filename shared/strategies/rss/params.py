"""RSS's own parameters (SPEC §6.1); flat names ``rss_<field>`` in ``--param`` and configurations."""

from __future__ import annotations

from dataclasses import dataclass

from shared.model.bounds import bounded, check_bounds
from shared.model.params import ModelParams


@dataclass(frozen=True)
class RssParams:
    #: A vehicle is "stopped at the stop line" when it stands with its front within this of the
    #: line (m) [choice].
    stopped_window_m: float = bounded(0.5, 0.0, 10.0, low_open=True)
    #: If true, even the priority vehicle must come to a stop at its line before it enters (an
    #: all-way-stop reading of "right of way is given, not taken") [rowsim: off, see docs/results.md].
    stop_before_entry: bool = False

    def validate(self, model: ModelParams) -> RssParams:
        """Itself, checked (``model``: the parameters it is used with); :class:`ConfigError` if out of range."""
        check_bounds(self, "rss_")
        return self
