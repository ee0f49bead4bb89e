"""``rowsim sweep``: every (strategy, λ, seed) of a grid, in worker processes, resumable.

Each cell is one in-process run (``rowsim.inprocess``: the same agent code as over Zenoh, with
bit-identical results) written to ``DIR/<strategy>/rate<λ>/seed<k>/`` exactly as ``rowsim run
--out`` writes a run. A cell is written to ``seed<k>.partial/`` and renamed when complete, so a
folder with a ``summary.json`` is a finished run: an interrupted sweep, started again, skips
those whose configuration matches and refuses (:class:`SweepConflict`) to mix in any that does
not. ``DIR/sweep.json`` holds the settings, ``DIR/runs.csv`` one row per run (``rowsim.runs_csv``).

Workers (a ``concurrent.futures`` process pool) are started with the ``spawn`` method: a fresh
interpreter each, never a fork of this one (a forked Zenoh session hangs; the in-process runs
open none, but nothing here relies on that).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import multiprocessing
import os
import shutil
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

from shared.config import RunConfig, parse_param
from shared.model.channel import ChannelParams
from shared.model.params import ConfigError
from shared.results.files import write_text
from shared.runtime.loop import Stopped
from shared.strategies import REGISTRY

from . import runs_csv
from .play import play
from .progress import SweepProgress

SETTINGS_FILE = "sweep.json"
RUNS_FILE = "runs.csv"


class SweepConflict(RuntimeError):
    """The sweep folder holds runs or settings that differ from the sweep asked for."""


# --- the grid ---------------------------------------------------------------------------------
def parse_strategies(text: str) -> tuple[str, ...]:
    """``"rss,rwa"`` → ("rss", "rwa"); every name must be in ``shared.strategies.REGISTRY``."""
    names = tuple(s.strip() for s in text.split(","))
    unknown = [s for s in names if s not in REGISTRY.names]
    if not names or unknown:
        raise ConfigError(
            f"--strategies: unknown strategy {', '.join(map(repr, unknown)) or repr(text)}; "
            f"choose from {', '.join(REGISTRY.names)}"
        )
    _no_repeats("--strategies", names)
    return names


def parse_rates(text: str) -> tuple[float, ...]:
    """λ in veh/(lane·h): ``"100:800:100"`` (first:last:step, last included) or ``"200,600"``."""
    parts = text.split(":") if ":" in text else text.split(",")
    try:
        numbers = [float(x) for x in parts]
    except ValueError:
        raise ConfigError(f"--rates takes FIRST:LAST:STEP or a comma-separated list of numbers, got {text!r}") from None
    if ":" in text:
        if len(numbers) != 3:
            raise ConfigError(f"--rates takes FIRST:LAST:STEP or a comma-separated list of numbers, got {text!r}")
        first, last, step = numbers
        if not (all(map(math.isfinite, numbers)) and step > 0 and last >= first):
            raise ConfigError(f"--rates FIRST:LAST:STEP needs a step > 0 and LAST >= FIRST, got {text!r}")
        n = int(math.floor((last - first) / step + 1e-9)) + 1
        numbers = [round(first + i * step, 9) for i in range(n)]
    rates = tuple(numbers)
    _no_repeats("--rates", rates)
    return rates


def seeds_up_to(n: int) -> tuple[int, ...]:
    """Seeds 1 … n."""
    if not (isinstance(n, int) and n >= 1):
        raise ConfigError(f"--seeds must be a whole number >= 1, got {n!r}")
    return tuple(range(1, n + 1))


def parse_seeds(text: str) -> tuple[int, ...]:
    """``--seeds``: ``"5"`` → seeds 1 … 5; ``"4:5"`` → 4, 5 (FIRST:LAST, LAST included);
    ``"2,7"`` → 2, 7. Seeds are whole numbers >= 1, each at most once (the runs of seeds 1–3 and of
    seeds 4–5 in two folders then make one five-seed report: ``rowsim report A B``)."""
    text = str(text).strip()
    try:
        numbers = [int(x) for x in text.replace(":", ",").split(",")]
    except ValueError:
        raise ConfigError(
            f"--seeds must be N, FIRST:LAST or a comma-separated list of whole numbers, got {text!r}"
        ) from None
    if ":" in text:
        if len(numbers) != 2 or numbers[1] < numbers[0]:
            raise ConfigError(f"--seeds FIRST:LAST needs two numbers with LAST >= FIRST, got {text!r}")
        numbers = list(range(numbers[0], numbers[1] + 1))
    elif len(numbers) == 1:
        return seeds_up_to(numbers[0])
    if min(numbers) < 1:
        raise ConfigError(f"--seeds must be whole numbers >= 1, got {text!r}")
    if len(set(numbers)) != len(numbers):
        raise ConfigError(f"--seeds lists a seed more than once: {text!r}")
    return tuple(numbers)


#: the parameters ``--grid`` takes: the channel's numbers (the report tells their axes apart)
GRID_PARAMS = tuple(f.name for f in dataclasses.fields(ChannelParams) if str(f.type) in ("float", "int"))

#: a grid axis: a flat parameter name and its values, in the order given
Axis = tuple[str, tuple[float | int, ...]]


def parse_grid(items: list[str]) -> tuple[Axis, ...]:
    """``["v2x_loss=0,0.1", "v2x_latency_ticks=0,2"]`` → the axes, each NAME a channel parameter
    of :data:`GRID_PARAMS`, each value checked as ``--param`` checks it."""
    axes: list[Axis] = []
    for item in items:
        name, eq, text = item.partition("=")
        name = name.strip()
        if not eq or name not in GRID_PARAMS or not text.strip():
            raise ConfigError(f"--grid takes NAME=V1,V2,… with NAME one of: {', '.join(GRID_PARAMS)}; got {item!r}")
        if any(name == n for n, _ in axes):
            raise ConfigError(f"--grid: {name} is given twice")
        values = tuple(parse_param(name, v.strip()) for v in text.split(","))
        _no_repeats(f"--grid {name}", values)
        axes.append((name, values))
    return tuple(axes)


def _no_repeats(option: str, values: tuple) -> None:
    twice = sorted({v for v in values if values.count(v) > 1}, key=str)
    if twice:
        raise ConfigError(f"{option}: listed more than once: {', '.join(map(str, twice))}")


def _text(value: float | int) -> str:
    """A grid value in a folder name: short (``0.1``, ``6e+06``) where that reads back exactly."""
    short = f"{value:g}"
    return short if float(short) == value else repr(value)


@dataclass(frozen=True)
class Cell:
    """One run of the grid."""

    strategy: str
    rate_veh_per_lane_h: float
    seed: int
    #: the values of the sweep's grid axes (``--grid``), in axis order
    params: tuple[tuple[str, float | int], ...] = ()

    @property
    def folder(self) -> str:
        """Its run folder, relative to the sweep folder (``rwa/rate800/v2x_loss0.1/seed1``)."""
        axes = "".join(f"{name}{_text(value)}/" for name, value in self.params)
        return f"{self.strategy}/rate{self.rate_veh_per_lane_h:g}/{axes}seed{self.seed}"

    def label(self) -> str:
        axes = "".join(f" {name}={_text(value)}" for name, value in self.params)
        return f"{self.strategy} λ={self.rate_veh_per_lane_h:g}{axes} seed {self.seed}"


@dataclass(frozen=True)
class Sweep:
    """The grid and the configuration every cell shares (``base``'s strategy, rate and seed are
    replaced by the cell's)."""

    strategies: tuple[str, ...]
    rates_veh_per_lane_h: tuple[float, ...]
    seeds: tuple[int, ...]
    base: RunConfig
    keep_trace: bool = False
    #: more axes (``--grid NAME=V1,V2``): channel parameters, each value crossed with every other
    grid: tuple[Axis, ...] = ()

    def cells(self) -> list[Cell]:
        names = [name for name, _ in self.grid]
        combos = [tuple(zip(names, vs)) for vs in itertools.product(*(values for _, values in self.grid))]
        return [
            Cell(s, r, k, p)
            for s in self.strategies
            for r in self.rates_veh_per_lane_h
            for p in combos
            for k in self.seeds
        ]

    def config(self, cell: Cell) -> RunConfig:
        base = self.base.with_params(dict(cell.params)) if cell.params else self.base
        return dataclasses.replace(
            base, strategy=cell.strategy, rate_veh_per_lane_h=cell.rate_veh_per_lane_h, seed=cell.seed
        )

    def validate(self) -> Sweep:
        for cell in self.cells():
            self.config(cell).validate()
        return self

    def shared_settings(self) -> dict:
        """What every run of the sweep folder must share: the configuration but the grid's axes."""
        d = self.base.to_dict()
        for k in ("strategy", "rate_veh_per_lane_h", "seed"):
            d.pop(k)
        d["model"] = {k: v for k, v in d["model"].items() if k not in dict(self.grid)}
        return {"config": d, "trace": self.keep_trace}

    def to_dict(self) -> dict:
        return {
            "strategies": list(self.strategies),
            "rates_veh_per_lane_h": list(self.rates_veh_per_lane_h),
            "seeds": list(self.seeds),
            **({"grid": {name: list(values) for name, values in self.grid}} if self.grid else {}),
            **self.shared_settings(),
        }


# --- one cell, in a worker process ------------------------------------------------------------
def run_cell(job: tuple[dict, str, bool]) -> dict:
    """Play one cell and write its folder; returns its summary, or the error that stopped it."""
    config_dict, folder, keep_trace = job
    final = Path(folder)
    partial = final.with_name(final.name + ".partial")
    try:
        played = play(RunConfig.from_dict(config_dict), "inprocess", keep_trace=keep_trace, run_id="sweep")
        shutil.rmtree(partial, ignore_errors=True)
        played.write(partial, keep_trace)
        os.replace(partial, final)
        return {"summary": played.summary}
    except Exception as exc:  # reported by the parent, which goes on with the other cells
        return {"error": f"{type(exc).__name__}: {exc}"}


# --- the sweep ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class SweepResult:
    """What a sweep invocation did: cells of the grid, skipped (done before), failed, unsafe (done or new)."""

    cells: int
    skipped: int  # already done before this invocation
    failed: tuple[tuple[Cell, str], ...]
    unsafe: tuple[Cell, ...]
    #: 0, or the exit code of the signal that interrupted it (128 + its number: SIGINT 130)
    interrupted: int = 0
    #: baseline runs (SUMO's) in which rowsim's checker found violations: findings, not failures
    findings: tuple[Cell, ...] = ()


def _differences(asked: dict, found: dict, prefix: str = "") -> list[str]:
    """What differs between two nested settings dicts, one line per leaf."""
    out = []
    for k in sorted(set(asked) | set(found)):
        va, vb = asked.get(k), found.get(k)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += _differences(va, vb, f"{prefix}{k}.")
        elif va != vb:
            out.append(f"{prefix}{k} is {va!r} now, {vb!r} there")
    return out


def _with_new_defaults(config: dict) -> dict:
    """A configuration written by an older rowsim, with the parameters added since (new strategies'
    own, for one) at their defaults: the same configuration that rowsim ran."""
    model = dict(RunConfig().to_dict()["model"])
    model.update(config.get("model") or {})
    return {**config, "model": model}


def check_folder(out_dir: Path, sweep: Sweep) -> list[Cell]:
    """The cells already done; raises :class:`SweepConflict` if anything there differs."""
    settings = out_dir / SETTINGS_FILE
    if settings.exists():
        try:
            theirs = json.loads(settings.read_text())
            theirs = {"config": _with_new_defaults(theirs["config"]), "trace": theirs["trace"]}
            for name, _ in sweep.grid:  # an axis now: its value is the cell's, not the folder's
                theirs["config"]["model"].pop(name, None)
        except (ValueError, KeyError, TypeError):
            raise SweepConflict(f"{settings} is not a rowsim sweep's settings file") from None
        diff = _differences(sweep.shared_settings(), theirs)
        if diff:
            raise SweepConflict(
                f"{out_dir} holds a sweep with other settings ({'; '.join(diff)}); "
                "use another --out, or the same settings to resume or extend it"
            )
    done = []
    for cell in sweep.cells():
        folder = out_dir / cell.folder
        summary = folder / "summary.json"
        if summary.exists():
            try:
                theirs = _with_new_defaults(json.loads(summary.read_text())["config"])
            except (ValueError, KeyError, TypeError):
                raise SweepConflict(f"{summary} is not a run's summary; remove {folder} to run it again") from None
            diff = _differences(sweep.config(cell).to_dict(), theirs)
            if diff:
                raise SweepConflict(f"{folder} holds a run with another configuration ({'; '.join(diff)})")
            done.append(cell)
        elif folder.exists():
            raise SweepConflict(f"{folder} exists but holds no summary.json; remove it to run that cell")
    return done


def write_runs_csv(out_dir: Path, sweep: Sweep) -> int:
    """``runs.csv`` of every finished cell of the grid, in grid order; returns the number of rows."""
    rows = []
    for cell in sweep.cells():
        p = out_dir / cell.folder / "summary.json"
        if p.exists():
            rows.append(runs_csv.flatten(json.loads(p.read_text()), cell.folder))
    runs_csv.write(out_dir / RUNS_FILE, rows)
    return len(rows)


def run_sweep(sweep: Sweep, out_dir: Path, jobs: int | None = None, stream=sys.stderr) -> SweepResult:
    """Run every cell of ``sweep`` not yet done in ``out_dir`` on ``jobs`` worker processes (default:
    one per core), printing a line per finished cell; then write ``runs.csv``."""
    sweep.validate()
    if jobs is None:
        jobs = os.cpu_count() or 1
    if jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {jobs}")
    out_dir = Path(out_dir)
    done = set(check_folder(out_dir, sweep))
    out_dir.mkdir(parents=True, exist_ok=True)
    write_text(out_dir / SETTINGS_FILE, json.dumps(sweep.to_dict(), indent=2) + "\n")
    # the busiest cells first, so that the last ones to finish are short
    todo = sorted((c for c in sweep.cells() if c not in done), key=lambda c: -c.rate_veh_per_lane_h)
    bar = SweepProgress(total=len(sweep.cells()), skipped=len(done), workers=min(jobs, len(todo)), stream=stream)
    failed, unsafe, interrupted = [], [c for c in done if not _safe(out_dir / c.folder)], 0
    findings = [c for c in unsafe if _is_baseline(c)]
    unsafe = [c for c in unsafe if not _is_baseline(c)]
    if todo:
        for c in todo:
            (out_dir / c.folder).parent.mkdir(parents=True, exist_ok=True)
        spawn = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(jobs, len(todo)), mp_context=spawn) as pool:
            futures: dict = {}

            def collect(fut) -> None:
                cell = futures[fut]
                try:
                    res = fut.result()
                except BrokenProcessPool as exc:  # a worker was killed (out of memory, a signal)
                    res = {"error": f"a worker process died: {exc}"}
                if "error" in res:
                    failed.append((cell, res["error"]))
                    bar.failed(cell.label(), res["error"])
                    return
                if not res["summary"]["safe"]["safe"]:
                    (findings if _is_baseline(cell) else unsafe).append(cell)
                bar.finished(cell.label(), res["summary"])

            try:
                for c in todo:
                    job = (sweep.config(c).to_dict(), str(out_dir / c.folder), sweep.keep_trace)
                    futures[pool.submit(run_cell, job)] = c
                for fut in as_completed(futures):
                    collect(fut)
            except (KeyboardInterrupt, Stopped) as why:  # runs in progress are lost; finished ones are on disk
                interrupted = getattr(why, "exit_code", 130)  # SIGINT 130, SIGTERM 143, SIGHUP 129
                bar.note(f"interrupted by {why or 'SIGINT'}: stopping the worker processes")
                _terminate_workers(pool)
    write_runs_csv(out_dir, sweep)
    return SweepResult(len(sweep.cells()), len(done), tuple(failed), tuple(unsafe), interrupted, tuple(findings))


def _terminate_workers(pool: ProcessPoolExecutor) -> None:
    """Stop every worker now and drop the cells not started."""
    terminate = getattr(pool, "terminate_workers", None)  # Python 3.14 and later
    if terminate is not None:
        terminate()
        return
    workers = list((getattr(pool, "_processes", None) or {}).values())  # before 3.14 there is no public way
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in workers:
        proc.terminate()


def _is_baseline(cell: Cell) -> bool:
    """A run that SUMO plays: what rowsim's checker finds in it is a finding about SUMO."""
    return REGISTRY[cell.strategy].engine != "agents"


def _safe(folder: Path) -> bool:
    return json.loads((folder / "summary.json").read_text())["safe"]["safe"]
