"""``rowsim report DIR``: the figures and ``report.md`` of a sweep folder, from its ``runs.csv``.

Unsafe runs (SPEC §8) are listed at the top of the report and left out of every figure and
table. Communication ratios are given for the pairs of ``rowsim.tables.COMM_RATIOS`` that the
sweep holds both of; any subset of strategies can be reported.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from shared.config import RunConfig
from shared.results.files import write_text

from . import channel_report, figures, paper, runs_csv, tables
from .sweep import RUNS_FILE, SETTINGS_FILE

REPORT_FILE = "report.md"


class ReportError(ValueError):
    """The folder holds no sweep that can be reported."""


@dataclass(frozen=True)
class Written:
    files: tuple[Path, ...]
    unsafe: int  # runs left out for breaking the safety invariant


def load_many(sweep_dirs: list[Path]) -> list[dict]:
    """The runs of several sweep folders, in order; with more than one, each run's folder is
    given relative to the first one's parent (``runs/paper/rss/rate100/seed1``)."""
    if len(sweep_dirs) == 1:
        return load_runs(sweep_dirs[0])
    rows = []
    for d in sweep_dirs:
        rows += [{**r, "run_dir": f"{d}/{r['run_dir']}"} for r in load_runs(d)]
    seen: dict[tuple, str] = {}
    for r in rows:
        key = (r["strategy"], r["rate_veh_per_lane_h"], r["seed"], channel_report.channel_of(r))
        if key in seen:
            raise ReportError(
                f"{key[0]} λ = {key[1]:g} seed {key[2]} ({channel_report.describe(key[3])}) is in two sweeps: "
                f"{seen[key]} and {r['run_dir']}"
            )
        seen[key] = r["run_dir"]
    return rows


def load_runs(sweep_dir: Path) -> list[dict]:
    path = sweep_dir / RUNS_FILE
    if not path.exists():
        raise ReportError(f"no {RUNS_FILE} in {sweep_dir}: run `rowsim sweep --out {sweep_dir}` first")
    try:
        rows = runs_csv.read(path)
    except runs_csv.RunsCsvError as exc:
        raise ReportError(str(exc)) from None
    if not rows:
        raise ReportError(f"{path} holds no runs")
    return rows


def _settings_lines(sweep_dir: Path, rows: list[dict]) -> list[str]:
    p = sweep_dir / SETTINGS_FILE
    lines = [f"- runs: {len(rows)} ({sum(r['safe'] for r in rows)} safe), from `{RUNS_FILE}`"]
    if p.exists():
        s = json.loads(p.read_text())
        cfg = s["config"]
        lines += [
            f"- strategies {', '.join(s['strategies'])}; λ = {', '.join(f'{r:g}' for r in s['rates_veh_per_lane_h'])} "
            f"veh/(lane·h); seeds {', '.join(map(str, s['seeds']))}",
            f"- demand window {cfg['duration_s']:g} s, drain at most {cfg['max_drain_s']:g} s, in-process",
        ]
        grid = s.get("grid") or {}
        if grid:
            axes = "; ".join(f"{k} = {', '.join(f'{v:g}' for v in vs)}" for k, vs in grid.items())
            lines.append(f"- grid axes: {axes}")
    return lines


def _changed_params(sweep_dir: Path) -> str | None:
    p = sweep_dir / SETTINGS_FILE
    if not p.exists():
        return None
    model = json.loads(p.read_text())["config"]["model"]
    default = RunConfig().to_dict()["model"]
    changed = {k: v for k, v in model.items() if default.get(k) != v}
    return ", ".join(f"`{k}={v}`" for k, v in sorted(changed.items())) or None


def markdown(sweep_dir: Path, rows: list[dict], figure_files: tuple[str, ...] = ()) -> str:
    main, channel = channel_report.main_rows(rows)
    cs = tables.cells(main)
    out = [f"# Sweep report: `{sweep_dir}`", "", *_settings_lines(sweep_dir, rows)]
    changed = _changed_params(sweep_dir)
    if changed:
        out.append(f"- model parameters changed from the defaults: {changed}")
    if channel is not None:
        out.append(
            "- the runs have several V2X channels: every section but the last is of "
            f"{channel_report.describe(channel)} "
            f'({len(main)} runs); the last, "The V2X channel", compares them'
        )
    unsafe = tables.unsafe_lines(cs)
    if unsafe:
        out += [
            "",
            f"**UNSAFE RUNS: {len(unsafe)} broke the safety invariant and are excluded from every figure "
            "and table below.**",
            "",
            *unsafe,
        ]
    out += [
        "",
        'Means over the safe seeds ± the sample standard deviation between seeds. "Exited in window" is the '
        'paper\'s Fig. 6 delay (vehicles that left within the demand window); "all arrived" counts every vehicle '
        "that arrived in the window, after the drain (a lower bound where the drain was cut short).",
        "",
        "## Figures",
        "",
        *(f"![{name}]({name})" for name in figures.FILES),
        "",
        "## Delay, throughput and communication",
        "",
        tables.main_table(cs),
        "",
        "## Congestion onset",
        "",
        f"The smallest λ of the grid at which the mean throughput falls below "
        f"{paper.ONSET_THROUGHPUT_RATIO:.0%} of ideal (SPEC §7); the paper's values as SPEC §9 states them.",
        "",
        tables.onset_table(cs),
    ]
    findings = tables.finding_lines(cs)
    if findings:
        out += [
            "",
            "## What rowsim's checker found in the SUMO baselines",
            "",
            "SUMO's stock junction models do not keep SPEC bodies apart (docs/sumo.md: opposing left turners turn "
            "together); these runs are kept in every table and figure, as a bound on what SUMO's rules achieve on "
            "this demand rather than a collision-free baseline.",
            "",
            *findings,
        ]
    floor = tables.floor_table(cs)
    if floor:
        out += [
            "",
            "## Delay above the floor",
            "",
            "The overpass floor lets every movement cross the others on a bridge (car following only): no strategy "
            "can have less delay under the same lanes, kinematics and demand. Each strategy's delay minus the "
            "floor's at the same λ and seed (the same demand), averaged over the seeds both were run on.",
            "",
            floor,
        ]
    ratios = tables.ratio_table(cs)
    out += ["", "## Communication ratios", ""]
    if ratios:
        out += [
            "V2X per vehicle of one strategy over another's at the same λ (delay: the same ratio of the Fig. 6 delay).",
            "",
            ratios,
        ]
    else:
        pairs = ", ".join(f"{a} / {b}" for a, b in tables.COMM_RATIOS)
        out.append(f"None: the sweep does not hold both strategies of any of {pairs}.")
    kinds = tables.kind_table(cs)
    if kinds:
        out += ["", "## V2X messages per vehicle by kind", "", "Mean over safe seeds.", "", kinds]
    notes = tables.notes_line(cs)
    if notes:
        out += ["", f"Last-resort rules, over every run: {notes}."]
    return "\n".join(out + _channel_section(rows, figure_files)) + "\n"


def _channel_section(rows: list[dict], figure_files: tuple[str, ...]) -> list[str]:
    """Delay, throughput, messages (with retransmissions), losses and load by channel."""
    shown = [name for name in channel_report.FILES if name in figure_files]
    return [
        "",
        "## The V2X channel",
        "",
        "By strategy, λ and channel (the channel's parameters that vary between the runs): means over the safe "
        "seeds. *Pairs lost*: the share of (message, receiver) pairs the channel lost. *Load*: the V2X bytes per "
        "second sent within `v2x_range_m` of a vehicle (every sender without a range), security overhead included, "
        "as a share of `v2x_capacity_bps`: the mean over vehicles and ticks, and the peak.",
        "",
        *(f"![{name}]({name})" for name in shown),
        *([""] if shown else []),
        channel_report.table(rows),
    ]


def write_report(sweep_dir: Path | list[Path], out_dir: Path | None = None) -> Written:
    """Write the figures and ``report.md`` of ``sweep_dir`` (or of several sweep folders together)
    into ``out_dir`` (default: the first folder)."""
    dirs = [sweep_dir] if isinstance(sweep_dir, Path) else list(sweep_dir)
    rows = load_many(dirs)
    sweep_dir = dirs[0]
    out_dir = out_dir or sweep_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    cs = tables.cells(rows)
    files = figures.draw_all(tables.cells(channel_report.main_rows(rows)[0]), out_dir)
    files += channel_report.draw(rows, out_dir)
    report = out_dir / REPORT_FILE
    write_text(report, markdown(sweep_dir, rows, tuple(p.name for p in files)))
    return Written((*files, report), sum(len(c.unsafe_runs) for c in cs if not c.baseline))
