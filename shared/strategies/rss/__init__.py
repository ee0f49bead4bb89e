"""RSS: one vehicle in the junction at a time, first come first served, sensing only (SPEC §6.1)."""

from shared.strategies.registry import StrategySpec
from shared.strategies.rss.params import RssParams
from shared.strategies.rss.strategy import RssStrategy

SPEC: StrategySpec = StrategySpec(
    name="rss",
    build=RssStrategy,
    params=RssParams,
    summary="one vehicle at a time, first come first served (paper II.B.1); no V2X",
    counts={"rss_lane_order_ties": "lane_order_tie"},
)

__all__ = ["SPEC", "RssParams", "RssStrategy"]
