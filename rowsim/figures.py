"""The sweep report's figures, as PNG files (matplotlib's Agg canvas; no display, no pyplot state).

Every point is a mean over the safe seeds of a (strategy, λ) cell (``rowsim.tables``); error bars
are the sample standard deviation between seeds, faint dots the seeds themselves. The paper's
figures (``rowsim.paper``) are drawn as black stars and dotted lines, marked "paper".
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from shared.results.files import FileSet
from shared.strategies import REGISTRY

from . import paper
from .tables import CellFigures, onsets

FILES = ("fig6_delay.png", "fig7_throughput.png", "v2x_cost.png", "delay_vs_messages.png")
RATE_LABEL = "arrival rate λ, veh/(lane·h)"


def _colour(strategy: str) -> str:
    known = list(REGISTRY.names)
    return f"C{known.index(strategy) % 10}" if strategy in known else f"C{(len(known) + sum(map(ord, strategy))) % 10}"


def _by_strategy(cs: list[CellFigures]) -> dict[str, list[CellFigures]]:
    out: dict[str, list[CellFigures]] = {}
    for c in cs:
        out.setdefault(c.strategy, []).append(c)
    return out


def _new(ncols: int = 1, width_in: float = 6.4) -> tuple[Figure, list]:
    fig = Figure(figsize=(width_in * ncols, 4.6), layout="constrained")
    FigureCanvasAgg(fig)
    return fig, [fig.add_subplot(1, ncols, i + 1) for i in range(ncols)]


def _save(fig: Figure, path: Path) -> Path:
    with FileSet() as files, files.open(path, "wb") as f:  # atomically (shared.results.files)
        fig.savefig(f, format="png", dpi=110, metadata={"Software": None})
    return path


def _curve(ax, cells: list[CellFigures], spread, column: str | None, **style) -> None:
    """Means with error bars over λ; with ``column``, every safe seed as a faint dot."""
    pts = [(c.rate_veh_per_lane_h, spread(c)) for c in cells if spread(c).mean is not None]
    if not pts:
        return
    xs, ss = [x for x, _ in pts], [s for _, s in pts]
    ax.errorbar(xs, [s.mean for s in ss], yerr=[s.sd or 0.0 for s in ss], capsize=3, **style)
    if column:
        seeds = [(c.rate_veh_per_lane_h, r[column]) for c in cells for r in c.averaged_runs if r[column] is not None]
        ax.plot([x for x, _ in seeds], [y for _, y in seeds], ".", color=style.get("color"), alpha=0.3, ms=4)


def _log_if_wide(ax, values: list[float | None]) -> None:
    known = [v for v in values if v is not None]
    if known and min(known) > 0 and max(known) / min(known) > 30:
        ax.set_yscale("log")


def _floor(ax, cells: list[CellFigures], name: str) -> None:
    """A reference's delays (the overpass floor) as a shaded band: no strategy can be below it."""
    pts = [
        (c.rate_veh_per_lane_h, c.delay_exited_s.mean, c.delay_all_s.mean)
        for c in cells
        if c.delay_exited_s.mean is not None and c.delay_all_s.mean is not None
    ]
    if not pts:
        return
    xs = [x for x, _, _ in pts]
    lo = [min(a, b) for _, a, b in pts]
    hi = [max(a, b) for _, a, b in pts]
    ax.fill_between(xs, lo, hi, color="0.8", alpha=0.7, zorder=0, label=f"floor ({name}): exited … all arrived")
    ax.plot(xs, lo, "-", color="0.45", lw=1, zorder=0)


def delay(cs: list[CellFigures], path: Path) -> Path:
    """Fig. 6: average delay against λ, both definitions, with the paper's RSS point."""
    fig, (ax,) = _new(width_in=6.4 if len(_by_strategy(cs)) <= 3 else 9.6)
    for s, cells in _by_strategy(cs).items():
        if cells[0].reference:  # the floor: a grey band from its all-arrived to its exited delay
            _floor(ax, cells, s)
            continue
        col = _colour(s)
        _curve(
            ax,
            cells,
            lambda c: c.delay_exited_s,
            "avg_delay_exited_s",
            color=col,
            marker="o",
            label=f"{s}: exited in window",
        )
        _curve(
            ax,
            cells,
            lambda c: c.delay_all_s,
            None,
            color=col,
            marker="s",
            mfc="none",
            ls="--",
            label=f"{s}: all arrived, after drain",
        )
        lower = [c for c in cells if c.delay_all_is_lower_bound and c.delay_all_s.mean is not None]
        if lower:
            ax.plot(
                [c.rate_veh_per_lane_h for c in lower],
                [c.delay_all_s.mean for c in lower],
                "^",
                color=col,
                ms=9,
                mfc="none",
                label=f"{s}: lower bound (drain cut short)",
            )
    shown = {c.strategy for c in cs}
    for s, rate, d in paper.DELAY_POINTS_S:
        if s in shown:
            ax.plot([rate], [d], "*", color="black", ms=13, zorder=5, label=f"paper: {s} ≈ {d:g} s at λ = {rate:g}")
    _log_if_wide(ax, [v for c in cs for v in (c.delay_exited_s.mean, c.delay_all_s.mean)])
    ax.set(xlabel=RATE_LABEL, ylabel="average delay, s", title="Average delay (Fig. 6)")
    ax.grid(True, alpha=0.3)
    if len(_by_strategy(cs)) > 3:  # many curves: the legend beside the axes, not over them
        ax.legend(fontsize="x-small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    else:
        ax.legend(fontsize="small")
    return _save(fig, path)


def throughput(cs: list[CellFigures], path: Path) -> Path:
    """Fig. 7: throughput in the window against the ideal; the 95 % line and the onsets."""
    fig, (ax,) = _new()
    ideal: dict[float, float] = {}
    for c in cs:
        if c.ideal_throughput.mean is not None:
            ideal.setdefault(c.rate_veh_per_lane_h, c.ideal_throughput.mean)
    xs = sorted(ideal)
    ax.plot(xs, [ideal[x] for x in xs], "k-", lw=1.5, label="ideal")
    ax.plot(
        xs,
        [paper.ONSET_THROUGHPUT_RATIO * ideal[x] for x in xs],
        "k:",
        lw=1,
        label=f"{paper.ONSET_THROUGHPUT_RATIO:.0%} of ideal",
    )
    found = onsets(cs)
    for s, cells in _by_strategy(cs).items():
        col = _colour(s)
        _curve(ax, cells, lambda c: c.throughput, "throughput", color=col, marker="o", label=s)
        at = [c for c in cells if c.rate_veh_per_lane_h == found.get(s)]
        if at:
            ax.plot(
                [at[0].rate_veh_per_lane_h],
                [at[0].throughput.mean],
                "o",
                ms=14,
                mfc="none",
                mec=col,
                mew=2,
                label=f"{s}: onset λ = {at[0].rate_veh_per_lane_h:g}",
            )
        ref = paper.ONSET_VEH_PER_LANE_H.get(s)
        if ref is not None:
            ax.axvline(ref, color=col, ls=":", lw=1.2, label=f"paper: {s} onset ≈ {ref:g}")
    ax.set(
        xlabel=RATE_LABEL, ylabel="vehicles exited within the demand window", title="Throughput against ideal (Fig. 7)"
    )
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return _save(fig, path)


def v2x_cost(cs: list[CellFigures], path: Path) -> Path:
    """V2X messages and bytes per vehicle against λ."""
    fig, (am, ab) = _new(2)
    for s, cells in _by_strategy(cs).items():
        col = _colour(s)
        _curve(
            am, cells, lambda c: c.v2x_messages_per_vehicle, "v2x_messages_per_vehicle", color=col, marker="o", label=s
        )
        _curve(ab, cells, lambda c: c.v2x_bytes_per_vehicle, "v2x_bytes_per_vehicle", color=col, marker="o", label=s)
    am.set(xlabel=RATE_LABEL, ylabel="V2X messages per vehicle", title="V2X messages per vehicle")
    ab.set(xlabel=RATE_LABEL, ylabel="V2X bytes per vehicle", title="V2X bytes per vehicle")
    for ax in (am, ab):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    return _save(fig, path)


def delay_vs_messages(cs: list[CellFigures], path: Path) -> Path:
    """The trade-off: average delay against V2X messages per vehicle, one point per (strategy, λ)."""
    fig, (ax,) = _new()
    for s, cells in _by_strategy(cs).items():
        col = _colour(s)
        pts = [c for c in cells if c.v2x_messages_per_vehicle.mean is not None and c.delay_exited_s.mean is not None]
        xs = [c.v2x_messages_per_vehicle.mean for c in pts]
        ax.plot(xs, [c.delay_exited_s.mean for c in pts], "o-", color=col, label=f"{s}: exited in window")
        both = [(x, c) for x, c in zip(xs, pts) if c.delay_all_s.mean is not None]
        ax.plot(
            [x for x, _ in both],
            [c.delay_all_s.mean for _, c in both],
            "s--",
            mfc="none",
            color=col,
            label=f"{s}: all arrived, after drain",
        )
        for x, c in zip(xs, pts):
            ax.annotate(
                f"{c.rate_veh_per_lane_h:g}",
                (x, c.delay_exited_s.mean),
                textcoords="offset points",
                xytext=(4, 4),
                fontsize="x-small",
                color=col,
            )
    _log_if_wide(ax, [v for c in cs for v in (c.delay_exited_s.mean, c.delay_all_s.mean)])
    ax.set(
        xlabel="V2X messages per vehicle",
        ylabel="average delay, s",
        title="Delay against communication (labels: λ, veh/(lane·h))",
    )
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return _save(fig, path)


def draw_all(cs: list[CellFigures], out_dir: Path) -> list[Path]:
    """Every figure of the report into ``out_dir``, named as :data:`FILES`."""
    return [f(cs, out_dir / name) for f, name in zip((delay, throughput, v2x_cost, delay_vs_messages), FILES)]
