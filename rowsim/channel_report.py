"""The sweep report's V2X channel section: delay, throughput and messages against loss and latency.

Input is rows of ``runs.csv``. A run's channel is its :data:`rowsim.runs_csv.CHANNEL_COLUMNS`;
runs are grouped by (strategy, λ, channel), and every figure is a mean over the safe seeds of a
group (SPEC §8: an unsafe run is listed, never averaged in). A sweep whose runs have more than one
channel (``rowsim sweep --grid v2x_loss=…``) draws each figure against one axis — loss, or latency
— at the lowest value of every other channel parameter it holds, one line per (strategy, λ).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from shared.model.channel import ChannelParams

from . import figures
from .runs_csv import CHANNEL_COLUMNS
from .tables import Spread, strategy_order

FILES = ("channel_vs_loss.png", "channel_vs_latency.png")


def channel_of(row: dict) -> tuple:
    """A run's channel: its values of :data:`CHANNEL_COLUMNS`, in that order."""
    return tuple(row.get(c) for c in CHANNEL_COLUMNS)


def _sort_key(channel: tuple) -> tuple:
    return tuple((v is not None, v if v is not None else 0) for v in channel)


def main_rows(rows: list[dict]) -> tuple[list[dict], tuple | None]:
    """The rows the report's main section is about: all of them if they share one channel; else
    those of the lowest channel (ideal where the sweep has it), and that channel."""
    channels = sorted({channel_of(r) for r in rows}, key=_sort_key)
    if len(channels) <= 1:
        return rows, None
    return [r for r in rows if channel_of(r) == channels[0]], channels[0]


def describe(channel: tuple) -> str:
    """``v2x_loss=0.1, v2x_latency_ticks=2`` — the parameters that differ from the defaults."""
    default = ChannelParams()
    parts = []
    for name, v in zip(CHANNEL_COLUMNS, channel):
        d = getattr(default, name)
        if name == "v2x_prr_table":
            if v:
                parts.append(f"{name}={v}")
        elif v is not None and v != d:
            parts.append(f"{name}={v:g}")
    return ", ".join(parts) or "the ideal channel"


@dataclass(frozen=True)
class Group:
    """The runs of one (strategy, λ, channel), and their means over the safe seeds."""

    strategy: str
    rate_veh_per_lane_h: float
    channel: tuple
    runs: tuple[dict, ...]

    @property
    def safe(self) -> list[dict]:
        return [r for r in self.runs if r["safe"]]

    def spread(self, column: str) -> Spread:
        return Spread.of(r.get(column) for r in self.safe)

    def value(self, name: str):
        return self.channel[CHANNEL_COLUMNS.index(name)]


def groups(rows: list[dict]) -> list[Group]:
    """Runs grouped by (strategy, λ, channel), in the report's order."""
    by: dict[tuple, list[dict]] = {}
    for r in rows:
        by.setdefault((r["strategy"], r["rate_veh_per_lane_h"], channel_of(r)), []).append(r)
    order = {s: i for i, s in enumerate(strategy_order(r["strategy"] for r in rows))}
    keys = sorted(by, key=lambda k: (order[k[0]], k[1], _sort_key(k[2])))
    return [Group(s, rate, ch, tuple(sorted(by[(s, rate, ch)], key=lambda r: r["seed"]))) for s, rate, ch in keys]


def _fmt(s: Spread, digits: int = 2, scale: float = 1.0) -> str:
    if s.mean is None:
        return "–"
    sd = f" ± {s.sd * scale:.{digits}f}" if s.sd is not None else ""
    return f"{s.mean * scale:.{digits}f}{sd}"


def table(rows: list[dict]) -> str:
    """One line per (strategy, λ, channel): the channel's parameters that vary, delay, throughput,
    messages and retransmissions per vehicle, the loss the channel dealt out, the load."""
    gs = groups(rows)
    varied = [c for i, c in enumerate(CHANNEL_COLUMNS) if len({g.channel[i] for g in gs}) > 1]
    head = ["strategy", "λ", *varied, "runs (unsafe)", "delay exited, s", "delay all, s", "throughput ratio"]
    head += ["messages / veh", "retransmissions / veh", "pairs lost", "load mean, %", "load peak, %"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for g in gs:
        unsafe = len(g.runs) - len(g.safe)
        cells = [g.strategy, f"{g.rate_veh_per_lane_h:g}", *(str(g.value(c)) for c in varied)]
        cells += [f"{len(g.runs)} ({unsafe})", _fmt(g.spread("avg_delay_exited_s")), _fmt(g.spread("avg_delay_all_s"))]
        cells += [_fmt(g.spread("throughput_ratio"), 3), _fmt(g.spread("v2x_messages_per_vehicle"))]
        cells += [_fmt(g.spread("v2x_retransmissions_per_vehicle")), _fmt(g.spread("v2x_loss_rate"), 3)]
        cells += [_fmt(g.spread("v2x_load_mean_share"), 3, 100), _fmt(g.spread("v2x_load_peak_share"), 3, 100)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _along(gs: list[Group], axis: str) -> dict[tuple[str, float], list[Group]]:
    """The groups on one axis: every other channel parameter at its lowest value; by (strategy, λ)."""
    i = CHANNEL_COLUMNS.index(axis)
    lowest = sorted({g.channel[:i] + g.channel[i + 1 :] for g in gs}, key=_sort_key)[0]
    out: dict[tuple[str, float], list[Group]] = {}
    for g in gs:
        if g.channel[:i] + g.channel[i + 1 :] == lowest:
            out.setdefault((g.strategy, g.rate_veh_per_lane_h), []).append(g)
    return {k: sorted(v, key=lambda g: g.value(axis)) for k, v in out.items()}


def against(rows: list[dict], axis: str, label: str, path: Path) -> Path | None:
    """Delay, throughput ratio and V2X per vehicle (with retransmissions) against ``axis``; None if
    the runs hold fewer than two values of it."""
    gs = groups(rows)
    if len({g.value(axis) for g in gs}) < 2:
        return None
    fig, (ad, at, am) = figures._new(3, width_in=5.0)
    rates = sorted({g.rate_veh_per_lane_h for g in gs})
    for (s, rate), line in _along(gs, axis).items():
        style = {"color": figures._colour(s), "ls": ("-", "--", ":", "-.")[rates.index(rate) % 4], "marker": "o"}
        name = f"{s} λ={rate:g}" if len(rates) > 1 else s
        xs = [g.value(axis) for g in line]
        for ax, column in ((ad, "avg_delay_exited_s"), (at, "throughput_ratio"), (am, "v2x_messages_per_vehicle")):
            ss = [g.spread(column) for g in line]
            pts = [(x, sp) for x, sp in zip(xs, ss) if sp.mean is not None]
            ax.errorbar(
                [x for x, _ in pts], [sp.mean for _, sp in pts], yerr=[sp.sd or 0 for _, sp in pts], capsize=3,
                label=name, **style,
            )  # fmt: skip
        every = [(x, g.spread("avg_delay_all_s").mean) for x, g in zip(xs, line)]
        every = [(x, y) for x, y in every if y is not None]
        if every:
            ad.plot([x for x, _ in every], [y for _, y in every], "s", mfc="none", color=style["color"], alpha=0.7)
        retx = [(x, g.spread("v2x_retransmissions_per_vehicle").mean) for x, g in zip(xs, line)]
        retx = [(x, y) for x, y in retx if y]
        if retx:
            am.plot(
                [x for x, _ in retx], [y for _, y in retx], "x", color=style["color"], label=f"{name}: retransmissions"
            )
    ad.set(xlabel=label, ylabel="average delay, s", title="Delay (●: exited in window, □: all arrived)")
    at.set(xlabel=label, ylabel="throughput / ideal", title="Throughput")
    am.set(xlabel=label, ylabel="V2X messages per vehicle", title="Messages per vehicle (with retransmissions)")
    for ax in (ad, at, am):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="x-small")
    return figures._save(fig, path)


def draw(rows: list[dict], out_dir: Path) -> list[Path]:
    """The channel figures the runs have axes for (:data:`FILES`)."""
    made = [
        against(rows, "v2x_loss", "loss probability per (message, receiver)", out_dir / FILES[0]),
        against(rows, "v2x_latency_ticks", "fixed latency, ticks", out_dir / FILES[1]),
    ]
    return [p for p in made if p is not None]
