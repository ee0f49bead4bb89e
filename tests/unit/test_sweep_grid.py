"""The sweep's grid, its folder rules and its command-line errors (no run is played here)."""

import json

import pytest

from rowsim.cli import main
from rowsim.sweep import (
    Cell,
    Sweep,
    SweepConflict,
    check_folder,
    parse_grid,
    parse_rates,
    parse_seeds,
    parse_strategies,
    seeds_up_to,
)
from shared.config import RunConfig
from shared.model.params import ConfigError
from shared.strategies import REGISTRY


def test_rates_as_a_range_include_the_last_and_as_a_list_keep_their_order():
    assert parse_rates("100:800:100") == (100, 200, 300, 400, 500, 600, 700, 800)
    assert parse_rates("0.5:1.5:0.5") == (0.5, 1.0, 1.5)
    assert parse_rates("600,200") == (600.0, 200.0)


@pytest.mark.parametrize(
    "text, message",
    [
        ("800:100:100", "LAST >= FIRST"),
        ("100:800:0", "step > 0"),
        ("100:800", "FIRST:LAST:STEP"),
        ("a,b", "comma-separated"),
        ("200,200", "listed more than once"),
    ],
)
def test_bad_rates_say_what_is_wrong(text, message):
    with pytest.raises(ConfigError, match=message):
        parse_rates(text)


def test_strategies_are_those_of_shared_params():
    assert parse_strategies(",".join(REGISTRY.names)) == REGISTRY.names
    with pytest.raises(ConfigError, match="unknown strategy 'teleport'"):
        parse_strategies("rss,teleport")
    with pytest.raises(ConfigError, match="listed more than once"):
        parse_strategies("rss,rss")
    with pytest.raises(ConfigError, match=">= 1"):
        seeds_up_to(0)


def test_seeds_as_a_count_a_range_or_a_list():
    assert parse_seeds("3") == (1, 2, 3)
    assert parse_seeds("4:5") == (4, 5)
    assert parse_seeds("2,7") == (2, 7)
    for text, message in [
        ("0", ">= 1"),
        ("5:4", "LAST >= FIRST"),
        ("0:2", ">= 1"),
        ("2,2", "more than once"),
        ("four", "N, FIRST:LAST or a comma-separated list"),
        ("1.5", "N, FIRST:LAST"),
    ]:
        with pytest.raises(ConfigError, match=message):
            parse_seeds(text)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--strategies", "rss,teleport"], "unknown strategy"),
        (["--rates", "800:100:100"], "LAST >= FIRST"),
        (["--rates", "5000"], "rate_veh_per_lane_h must be a number in [0, 3600]"),
        (["--seeds", "0"], "--seeds must be"),
        (["--jobs", "0"], "--jobs must be"),
        (["--duration", "0"], "duration_s must be a number in (0, 86400] s"),
        (["--param", "warp=1"], "--param takes NAME=VALUE"),
    ],
)
def test_bad_sweep_arguments_exit_2_and_write_nothing(tmp_path, capsys, args, message):
    assert main(["sweep", "--out", str(tmp_path / "x"), *args]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_report_of_a_folder_without_runs_exits_2(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no runs.csv" in capsys.readouterr().err


def small_sweep(**base) -> Sweep:
    cfg = RunConfig(**{"duration_s": 60, "agents": 1, "max_drain_s": 60, **base})
    return Sweep(("rss", "rwa"), (200.0,), (1, 2), cfg)


def fake_run(folder, config: RunConfig):
    folder.mkdir(parents=True)
    (folder / "summary.json").write_text(json.dumps({"config": config.to_dict()}))


def test_a_cell_with_the_same_configuration_is_done_and_one_with_another_is_refused(tmp_path):
    sweep = small_sweep()
    cell = Cell("rwa", 200.0, 2)
    assert cell.folder == "rwa/rate200/seed2"
    fake_run(tmp_path / cell.folder, sweep.config(cell))
    (tmp_path / "rss/rate200/seed1.partial").mkdir(parents=True)  # left by an interrupted sweep: redone
    assert check_folder(tmp_path, sweep) == [cell]
    other = small_sweep(max_drain_s=30)
    with pytest.raises(
        SweepConflict, match=r"rwa/rate200/seed2 holds a run with another configuration \(max_drain_s is 30"
    ):
        check_folder(tmp_path, other)


def test_a_folder_without_its_summary_or_with_other_settings_is_refused(tmp_path):
    sweep = small_sweep()
    (tmp_path / "rss/rate200/seed1").mkdir(parents=True)
    with pytest.raises(SweepConflict, match="holds no summary.json"):
        check_folder(tmp_path, sweep)
    (tmp_path / "rss/rate200/seed1").rmdir()
    other = Sweep(
        sweep.strategies,
        sweep.rates_veh_per_lane_h,
        sweep.seeds,
        RunConfig(duration_s=60, agents=1, max_drain_s=60),
        keep_trace=True,
    )
    (tmp_path / "sweep.json").write_text(json.dumps(other.to_dict()))
    with pytest.raises(SweepConflict, match="trace is False now, True there"):
        check_folder(tmp_path, sweep)
    # a wider grid with the same settings extends the sweep
    (tmp_path / "sweep.json").write_text(json.dumps(sweep.to_dict()))
    wider = Sweep(("rss",), (200.0, 400.0), (1, 2, 3), sweep.base)
    assert check_folder(tmp_path, wider) == []


def test_a_folder_from_before_a_strategy_was_added_resumes_but_not_one_with_other_values(tmp_path):
    """A parameter this version added (a new strategy's own, for one) is absent from an older
    folder's configurations: at its default it is the configuration that rowsim ran."""
    sweep = small_sweep()
    cell = Cell("rss", 200.0, 1)
    older = sweep.config(cell).to_dict()
    del older["model"]["aim_tile_m"], older["model"]["mcts_iterations"]
    (tmp_path / cell.folder).mkdir(parents=True)
    (tmp_path / cell.folder / "summary.json").write_text(json.dumps({"config": older}))
    settings = sweep.to_dict()
    del settings["config"]["model"]["aim_tile_m"]
    (tmp_path / "sweep.json").write_text(json.dumps(settings))
    assert check_folder(tmp_path, sweep) == [cell]
    changed = Sweep(
        sweep.strategies, sweep.rates_veh_per_lane_h, sweep.seeds, sweep.base.with_params({"aim_tile_m": 0.5})
    )
    with pytest.raises(SweepConflict, match="aim_tile_m is 0.5 now, 1.0 there"):
        check_folder(tmp_path, changed)


def test_channel_parameters_are_grid_axes():
    axes = parse_grid(["v2x_loss=0,0.05,0.1", "v2x_latency_ticks=0,2"])
    assert axes == (("v2x_loss", (0.0, 0.05, 0.1)), ("v2x_latency_ticks", (0, 2)))
    sweep = Sweep(("rwa",), (800.0,), (1,), RunConfig(duration_s=60, agents=1), grid=axes)
    cells = sweep.cells()
    assert len(cells) == 6 and len({c.folder for c in cells}) == 6
    cell = cells[3]  # axes vary in order, the last fastest
    assert cell.params == (("v2x_loss", 0.05), ("v2x_latency_ticks", 2))
    assert cell.folder == "rwa/rate800/v2x_loss0.05/v2x_latency_ticks2/seed1"
    assert "v2x_loss=0.05 v2x_latency_ticks=2" in cell.label()
    cfg = sweep.config(cell)
    assert cfg.channel.v2x_loss == 0.05 and cfg.channel.v2x_latency_ticks == 2 and cfg.strategy == "rwa"
    assert "v2x_loss" not in sweep.shared_settings()["config"]["model"]  # an axis, not a shared setting
    assert sweep.to_dict()["grid"] == {"v2x_loss": [0.0, 0.05, 0.1], "v2x_latency_ticks": [0, 2]}
    assert Cell("rwa", 800.0, 1, (("v2x_loss", 0.1 + 1e-12),)).folder == f"rwa/rate800/v2x_loss{0.1 + 1e-12!r}/seed1"


@pytest.mark.parametrize(
    "items, message",
    [
        (["v2x_loss"], "NAME=V1,V2"),
        (["standstill_gap_m=1,2"], "NAME=V1,V2"),  # not a channel parameter
        (["v2x_loss=0,0"], "listed more than once"),
        (["v2x_loss=0", "v2x_loss=0.1"], "given twice"),
        (["v2x_latency_ticks=0.5"], "not a valid value"),
    ],
)
def test_bad_grid_axes_say_what_is_wrong(items, message):
    with pytest.raises(ConfigError, match=message):
        parse_grid(items)


def test_a_grid_value_out_of_range_exits_2_and_writes_nothing(tmp_path, capsys):
    assert main(["sweep", "--out", str(tmp_path / "x"), "--grid", "v2x_loss=0,1.5"]) == 2
    assert "v2x_loss must be a number in [0, 0.99]" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_a_folder_from_before_the_channel_resumes_with_the_ideal_channel(tmp_path):
    """Summaries and settings written before the channel existed lack the v2x_* parameters: at
    their defaults (the ideal channel) they are the configuration that rowsim ran."""
    sweep = small_sweep()
    cell = Cell("rss", 200.0, 1)
    older = sweep.config(cell).to_dict()
    older["model"] = {k: v for k, v in older["model"].items() if not k.startswith("v2x_")}
    fake = tmp_path / cell.folder
    fake.mkdir(parents=True)
    (fake / "summary.json").write_text(json.dumps({"config": older}))
    settings = sweep.to_dict()
    settings["config"]["model"] = {k: v for k, v in settings["config"]["model"].items() if not k.startswith("v2x_")}
    (tmp_path / "sweep.json").write_text(json.dumps(settings))
    assert check_folder(tmp_path, sweep) == [cell]
    lossy = Sweep(sweep.strategies, sweep.rates_veh_per_lane_h, sweep.seeds, sweep.base.with_params({"v2x_loss": 0.1}))
    with pytest.raises(SweepConflict, match="v2x_loss is 0.1 now, 0.0 there"):
        check_folder(tmp_path, lossy)
    # the same folder extended by a loss axis: its settings hold, the old cell is not one of the grid
    gridded = Sweep(
        sweep.strategies, sweep.rates_veh_per_lane_h, sweep.seeds, sweep.base, grid=parse_grid(["v2x_loss=0,0.1"])
    )
    assert check_folder(tmp_path, gridded) == []
