"""The figures of a set of runs by (strategy, λ), and their Markdown tables.

Input is rows of ``runs.csv`` (:mod:`rowsim.runs_csv`). Every average is the mean over the seeds
of a cell with the sample standard deviation between seeds, over the *safe* runs only: a run that
broke the safety invariant is a failed run (SPEC §8), listed, and never averaged in. A baseline
that SUMO plays is the exception: what rowsim's checker finds in SUMO's trace is a finding about
SUMO's junction model, listed as such, and its runs are averaged whatever the checker found.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass

from shared.strategies import REGISTRY

from . import paper
from .runs_csv import kinds


@dataclass(frozen=True)
class Spread:
    """Mean and sample standard deviation over seeds (``sd`` is None for fewer than two)."""

    mean: float | None
    sd: float | None
    n: int

    @classmethod
    def of(cls, xs) -> Spread:
        xs = [x for x in xs if x is not None]
        if not xs:
            return cls(None, None, 0)
        return cls(statistics.fmean(xs), statistics.stdev(xs) if len(xs) > 1 else None, len(xs))


@dataclass(frozen=True)
class CellFigures:
    """One (strategy, λ) of a sweep: its runs, and the figures averaged over the safe ones."""

    strategy: str
    rate_veh_per_lane_h: float
    runs: tuple[dict, ...]  # every run of the cell, safe or not
    delay_exited_s: Spread
    delay_all_s: Spread
    delay_all_is_lower_bound: bool
    throughput: Spread
    ideal_throughput: Spread
    throughput_ratio: Spread
    v2x_messages_per_vehicle: Spread
    v2x_bytes_per_vehicle: Spread
    v2x_messages_per_vehicle_by_kind: tuple[tuple[str, float | None], ...]
    baseline: bool = False  # played by SUMO: averaged over every run, violations are findings

    @property
    def averaged_runs(self) -> tuple[dict, ...]:
        """The runs its figures are means over: the safe ones, or every one of a baseline."""
        return self.runs if self.baseline else self.safe_runs

    @property
    def reference(self) -> bool:
        """A reference (the overpass floor), not a strategy."""
        return any(r["reference"] for r in self.runs)

    @property
    def safe_runs(self) -> tuple[dict, ...]:
        return tuple(r for r in self.runs if r["safe"])

    @property
    def unsafe_runs(self) -> tuple[dict, ...]:
        return tuple(r for r in self.runs if not r["safe"])


def strategy_order(names) -> list[str]:
    """Strategies as ``shared.strategies.REGISTRY`` lists them; unknown names after, sorted."""
    names = set(names)
    return [s for s in REGISTRY.names if s in names] + sorted(names - set(REGISTRY.names))


def cells(rows: list[dict]) -> list[CellFigures]:
    """Group runs by (strategy, λ), strategies in their usual order and λ ascending."""
    groups: dict[tuple[str, float], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["strategy"], r["rate_veh_per_lane_h"]), []).append(r)
    order = {s: i for i, s in enumerate(strategy_order(r["strategy"] for r in rows))}
    ks = kinds(rows)
    out = []
    for (strategy, rate), runs in sorted(groups.items(), key=lambda kv: (order[kv[0][0]], kv[0][1])):
        runs = sorted(runs, key=lambda r: r["seed"])
        baseline = strategy in REGISTRY and REGISTRY[strategy].engine != "agents"
        ok = runs if baseline else [r for r in runs if r["safe"]]

        def spread(column: str, ok: list[dict] = ok) -> Spread:
            return Spread.of(r[column] for r in ok)

        out.append(
            CellFigures(
                strategy=strategy,
                rate_veh_per_lane_h=rate,
                runs=tuple(runs),
                delay_exited_s=spread("avg_delay_exited_s"),
                delay_all_s=spread("avg_delay_all_s"),
                delay_all_is_lower_bound=any(r["avg_delay_all_is_lower_bound"] for r in ok),
                throughput=spread("throughput"),
                ideal_throughput=spread("ideal_throughput"),
                throughput_ratio=spread("throughput_ratio"),
                v2x_messages_per_vehicle=spread("v2x_messages_per_vehicle"),
                v2x_bytes_per_vehicle=spread("v2x_bytes_per_vehicle"),
                v2x_messages_per_vehicle_by_kind=tuple(
                    (k, Spread.of(r.get(f"v2x.{k}.messages_per_vehicle", 0.0) for r in ok).mean) for k in ks
                ),
                baseline=baseline,
            )
        )
    return out


def onsets(cs: list[CellFigures]) -> dict[str, float | None]:
    """Congestion onset of each strategy (SPEC §7): the smallest λ of the grid at which the mean
    throughput ratio over safe seeds falls below 95 % of ideal; None if it never does."""
    out: dict[str, float | None] = {}
    for c in cs:
        out.setdefault(c.strategy, None)
        ratio = c.throughput_ratio.mean
        if out[c.strategy] is None and ratio is not None and ratio < paper.ONSET_THROUGHPUT_RATIO:
            out[c.strategy] = c.rate_veh_per_lane_h
    return out


#: The communication ratios the report gives, (numerator, denominator): the paper's argument.
COMM_RATIOS: tuple[tuple[str, str], ...] = (("mcts", "rwa"), ("rwa", "rss"))


@dataclass(frozen=True)
class CommRatio:
    """How much more one strategy sends than another at one λ (None where the other sends none)."""

    numerator: str
    denominator: str
    rate_veh_per_lane_h: float
    messages: float | None
    bytes: float | None
    delay_exited: float | None


def _ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or not b else a / b


def comm_ratios(cs: list[CellFigures]) -> list[CommRatio]:
    """:data:`COMM_RATIOS` at every λ where both strategies have safe runs."""
    by = {(c.strategy, c.rate_veh_per_lane_h): c for c in cs}
    out = []
    for num, den in COMM_RATIOS:
        for rate in sorted({r for s, r in by if s == num} & {r for s, r in by if s == den}):
            a, b = by[(num, rate)], by[(den, rate)]
            out.append(
                CommRatio(
                    num,
                    den,
                    rate,
                    _ratio(a.v2x_messages_per_vehicle.mean, b.v2x_messages_per_vehicle.mean),
                    _ratio(a.v2x_bytes_per_vehicle.mean, b.v2x_bytes_per_vehicle.mean),
                    _ratio(a.delay_exited_s.mean, b.delay_exited_s.mean),
                )
            )
    return out


# --- Markdown ---------------------------------------------------------------------------------
def mean_sd(s: Spread, digits: int = 1) -> str:
    if s.mean is None:
        return "—"
    return f"{s.mean:.{digits}f} ± {s.sd:.{digits}f}" if s.sd is not None else f"{s.mean:.{digits}f}"


def _num(x: float | None, spec: str) -> str:
    return "—" if x is None else format(x, spec)


def main_table(cs: list[CellFigures]) -> str:
    lines = [
        "| strategy | λ veh/(lane·h) | seeds | delay, exited in window (s) | delay, all arrived (s) "
        "| throughput / ideal | V2X msgs / veh | V2X bytes / veh | safe |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for c in cs:
        lb = " (lower bound)" if c.delay_all_is_lower_bound else ""
        ratio = _num(c.throughput_ratio.mean, ".0%")
        lines.append(
            f"| {c.strategy} | {c.rate_veh_per_lane_h:g} | {len(c.averaged_runs)} | {mean_sd(c.delay_exited_s)} | "
            f"{mean_sd(c.delay_all_s)}{lb} | {_num(c.throughput.mean, '.0f')} / {_num(c.ideal_throughput.mean, '.0f')} "
            f"({ratio}) | {_num(c.v2x_messages_per_vehicle.mean, '.1f')} "
            f"| {_num(c.v2x_bytes_per_vehicle.mean, '.0f')} | "
            f"{len(c.safe_runs)}/{len(c.runs)} |"
        )
    return "\n".join(lines)


def floors(cs: list[CellFigures]) -> dict[float, CellFigures]:
    """The reference cell (the overpass floor) at each λ that has one."""
    return {c.rate_veh_per_lane_h: c for c in cs if c.reference}


def _above(c: CellFigures, floor: CellFigures, column: str) -> float | None:
    """Mean over the seeds both have of the run's ``column`` less the floor's run of that seed (the
    same demand), or None: paired by seed, so a strategy swept on fewer seeds than the floor is
    compared with the floor's runs of its own seeds only."""
    theirs = {r["seed"]: r[column] for r in floor.averaged_runs}
    diffs = [
        r[column] - theirs[r["seed"]]
        for r in c.averaged_runs
        if r[column] is not None and theirs.get(r["seed"]) is not None
    ]
    return sum(diffs) / len(diffs) if diffs else None


def floor_table(cs: list[CellFigures]) -> str | None:
    """Each strategy's delays above the floor's at the same λ and seed, averaged over seeds (s)."""
    ref = floors(cs)
    rows = [c for c in cs if not c.reference and c.rate_veh_per_lane_h in ref]
    if not rows:
        return None
    lines = [
        "| strategy | λ veh/(lane·h) | delay above the floor, exited in window (s) | all arrived (s) |",
        "|---|---|---|---|",
    ]
    for c in rows:
        f = ref[c.rate_veh_per_lane_h]
        lb = " (lower bound)" if c.delay_all_is_lower_bound else ""
        exited = _above(c, f, "avg_delay_exited_s")
        arrived = _above(c, f, "avg_delay_all_s")
        lines.append(
            f"| {c.strategy} | {c.rate_veh_per_lane_h:g} | {_num(exited, '.2f')} | {_num(arrived, '.2f')}{lb} |"
        )
    return "\n".join(lines)


def onset_table(cs: list[CellFigures]) -> str:
    lines = ["| strategy | congestion onset, λ veh/(lane·h) | paper |", "|---|---|---|"]
    for strategy, onset in onsets(cs).items():
        ref = paper.ONSET_VEH_PER_LANE_H.get(strategy)
        lines.append(
            f"| {strategy} | {'none in the grid' if onset is None else f'{onset:g}'} | "
            f"{'—' if ref is None else f'≈ {ref:g}'} |"
        )
    return "\n".join(lines)


def ratio_table(cs: list[CellFigures]) -> str | None:
    rs = comm_ratios(cs)
    if not rs:
        return None
    lines = [
        "| ratio | λ veh/(lane·h) | V2X messages / veh | V2X bytes / veh | delay, exited in window |",
        "|---|---|---|---|---|",
    ]
    for r in rs:

        def x(v, r=r):
            return f"{v:.2f}×" if v is not None else f"— ({r.denominator} sends none)"

        lines.append(
            f"| {r.numerator} / {r.denominator} | {r.rate_veh_per_lane_h:g} | {x(r.messages)} | {x(r.bytes)} | "
            f"{_num(r.delay_exited, '.2f')} |"
        )
    return "\n".join(lines)


def kind_table(cs: list[CellFigures]) -> str | None:
    ks = [k for k, _ in cs[0].v2x_messages_per_vehicle_by_kind] if cs else []
    sending = [c for c in cs if any(v for _, v in c.v2x_messages_per_vehicle_by_kind)]
    if not ks or not sending:
        return None
    lines = ["| strategy | λ | " + " | ".join(ks) + " |", "|---|---|" + "---|" * len(ks)]
    for c in sending:
        lines.append(
            f"| {c.strategy} | {c.rate_veh_per_lane_h:g} | "
            + " | ".join(_num(v, ".2f") for _, v in c.v2x_messages_per_vehicle_by_kind)
            + " |"
        )
    return "\n".join(lines)


def unsafe_lines(cs: list[CellFigures]) -> list[str]:
    """One line per unsafe run (empty when every run was safe)."""
    return [
        f"- {r['strategy']} λ = {r['rate_veh_per_lane_h']:g} seed {r['seed']}: {r['safety_violations']} violations "
        f"(`{r['run_dir']}/summary.json`)"
        for c in cs
        if not c.baseline
        for r in c.unsafe_runs
    ]


def finding_lines(cs: list[CellFigures]) -> list[str]:
    """One line per baseline (SUMO's) whose runs rowsim's checker found violations in: how many
    runs, at which λ, and how many violations a run had (each run's summary.json lists them)."""
    found: dict[str, list[dict]] = {}
    for c in cs:
        if c.baseline:
            found.setdefault(c.strategy, []).extend(c.unsafe_runs)
    lines = []
    for strategy, runs in found.items():
        if not runs:
            continue
        total = sum(len(c.runs) for c in cs if c.strategy == strategy)
        rates = sorted({r["rate_veh_per_lane_h"] for r in runs})
        counts = sorted(r["safety_violations"] for r in runs)
        lines.append(
            f"- {strategy}: {len(runs)} of {total} runs, at λ = {', '.join(f'{x:g}' for x in rates)}; "
            f"{counts[0]}–{counts[-1]} violations per run (median {statistics.median(counts):g}); "
            f"`sumo.overlap_pairs` in each run's summary.json says which movements overlapped"
        )
    return lines


def notes_line(cs: list[CellFigures]) -> str:
    """Counts of the strategies' last-resort rules over every run."""
    totals: dict[tuple[str, str], int] = {}
    for c in cs:
        for r in c.runs:
            for column in REGISTRY.counts():
                what = column.split("_", 1)[1].replace("_", " ")  # rss_lane_order_ties → lane order ties
                # a row of a runs.csv written before a count existed has none (None): nothing counted
                totals[(c.strategy, what)] = totals.get((c.strategy, what), 0) + (r.get(column) or 0)
    return ", ".join(f"{s} {what}: {n}" for (s, what), n in totals.items() if n)


def markdown(rows: list[dict]) -> str:
    """The tables of docs/results.md: figures by cell, onsets, V2X by kind, last-resort rules."""
    cs = cells(rows)
    parts = [main_table(cs), onset_table(cs)]
    kt = kind_table(cs)
    if kt:
        parts.append("V2X messages per vehicle by kind (mean over seeds):\n\n" + kt)
    unsafe = unsafe_lines(cs)
    if unsafe:
        parts.append("UNSAFE runs, excluded from every figure above:\n\n" + "\n".join(unsafe))
    notes = notes_line(cs)
    if notes:
        parts.append(notes)
    return "\n\n".join(parts) + "\n"
