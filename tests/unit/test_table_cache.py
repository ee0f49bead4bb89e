"""The tables' disk cache (shared.model.table_cache): a hit is the computed table bit for bit, in
its order; anything wrong with a file, the directory or the environment is a recomputation, never
an error. Every test keeps its cache under its own tmp_path."""

from __future__ import annotations

import dataclasses
import importlib.machinery
import logging
import math
from collections.abc import Iterator
from pathlib import Path

import msgpack
import pytest

from shared.model import conflicts, geometry
from shared.model.params import ModelParams
from shared.model.table_cache import (
    ENV_VAR,
    FORMAT_VERSION,
    SUFFIX,
    cache_dir,
    cached,
    file_of,
    load,
    source_path,
    store,
    table_key,
)


def bits(table: conflicts.ConflictTable) -> list:
    """Everything of a conflict table, in its order, floats by their bits (and type)."""
    out = []
    for (a, b), c in table.items():
        numbers = (*c.a_interval, *c.b_interval, c.a_point_s, c.b_point_s, *c.point_xy)
        assert all(type(x) is float for x in numbers)
        out.append((a, b, c.a, c.b, c.kind, [x.hex() for x in numbers]))
    return out


@pytest.fixture(scope="module")
def fresh(params) -> Iterator[conflicts.ConflictTable]:
    """The table computed, no cache asked."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(ENV_VAR, "off")
        table = conflicts.compute_conflict_table(params)
    yield table


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    directory = tmp_path / "cache"
    monkeypatch.setenv(ENV_VAR, str(directory))
    return directory


class Counting:
    """A stand-in for compute_conflict_table: the fresh table, and how often it was asked for."""

    def __init__(self, table: conflicts.ConflictTable):
        self.table = table
        self.calls = 0

    def __call__(self, params: ModelParams) -> conflicts.ConflictTable:
        self.calls += 1
        return self.table


@pytest.fixture
def compute(monkeypatch, fresh) -> Counting:
    counting = Counting(fresh)
    monkeypatch.setattr(conflicts, "compute_conflict_table", counting)
    return counting


def table_of(params: ModelParams) -> conflicts.ConflictTable:
    """conflict_table without its per-process memo: from disk or computed."""
    return conflicts.conflict_table.__wrapped__(params)


def the_file(directory: Path) -> Path:
    (path,) = directory.glob(f"conflict_table-*{SUFFIX}")
    return path


def test_a_miss_computes_and_writes_a_hit_reads_it_bit_for_bit(cache, params, fresh, compute):
    assert bits(table_of(params)) == bits(fresh)
    assert compute.calls == 1 and the_file(cache).is_file()
    hit = table_of(params)
    assert compute.calls == 1  # read, not computed
    assert bits(hit) == bits(fresh) and hit == fresh and list(hit) == list(fresh)
    assert not list(cache.glob("*.tmp"))  # the temporary file was renamed into place


def test_the_real_computation_goes_through_the_cache(cache, params, fresh):
    first = table_of(params)  # computed by the real compute_conflict_table, and stored
    second = table_of(params)  # read back
    assert bits(first) == bits(second) == bits(fresh)


def test_another_parameter_set_misses(cache, params, compute):
    table_of(params)
    other = dataclasses.replace(params, vehicle_width_m=1.7)
    table_of(other)
    assert compute.calls == 2 and len(list(cache.glob(f"*{SUFFIX}"))) == 2


@pytest.mark.parametrize("field", [f.name for f in dataclasses.fields(ModelParams)])
def test_the_key_tells_every_field_apart_to_the_last_bit(params, field):
    value = getattr(params, field)
    changed = math.nextafter(value, math.inf) if isinstance(value, float) else tuple(reversed(value))
    other = dataclasses.replace(params, **{field: changed})
    modules = ["shared.model.conflicts"]
    assert table_key("t", other, modules) != table_key("t", params, modules)
    assert table_key("t", params, modules) == table_key("t", ModelParams(), modules)
    assert table_key("u", params, modules) != table_key("t", params, modules)


@pytest.mark.parametrize(
    "damage",
    [
        pytest.param(lambda data: data[: len(data) // 2], id="truncated"),
        pytest.param(lambda data: b"", id="empty"),
        pytest.param(lambda data: b"\xc1garbage", id="garbage"),
        pytest.param(lambda data: data + b"\x00", id="trailing-byte"),
        pytest.param(lambda data: data.replace(b"cross", b"cr0ss"), id="bad-kind"),
        pytest.param(lambda data: data.replace(b"\xcb", b"\xca", 1), id="a-float-shortened"),
    ],
)
def test_a_damaged_file_is_recomputed_and_repaired(cache, params, fresh, compute, damage, caplog):
    table_of(params)
    path = the_file(cache)
    path.write_bytes(damage(path.read_bytes()))
    with caplog.at_level(logging.DEBUG, logger="rowsim.table_cache"):
        assert bits(table_of(params)) == bits(fresh)
    assert compute.calls == 2
    assert [r.levelno for r in caplog.records] == [logging.DEBUG]  # said, quietly
    assert bits(table_of(params)) == bits(fresh) and compute.calls == 2  # repaired: a hit again


def test_a_file_of_another_format_or_key_is_a_miss(tmp_path):
    store(tmp_path, "t", "k1", [1.5])
    assert load(tmp_path, "t", "k1") == [1.5]
    file_of(tmp_path, "t", "k1").rename(file_of(tmp_path, "t", "k2"))
    assert load(tmp_path, "t", "k2") is None  # the key inside is not the one asked for
    file_of(tmp_path, "t", "k3").write_bytes(msgpack.packb({"format": FORMAT_VERSION + 1, "key": "k3", "payload": 1}))
    assert load(tmp_path, "t", "k3") is None
    file_of(tmp_path, "t", "k4").write_bytes(msgpack.packb([1, 2]))
    assert load(tmp_path, "t", "k4") is None
    file_of(tmp_path, "t", "k5").mkdir()  # unreadable as a file
    assert load(tmp_path, "t", "k5") is None


def test_an_unwritable_directory_still_gives_the_table(tmp_path, monkeypatch, params, fresh, compute):
    (tmp_path / "a-file").write_text("")
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "a-file" / "cache"))  # cannot be made
    assert bits(table_of(params)) == bits(fresh)
    assert bits(table_of(params)) == bits(fresh)
    assert compute.calls == 2


@pytest.mark.parametrize("value", ["", "off", " off "])
def test_the_environment_turns_the_cache_off(tmp_path, monkeypatch, params, fresh, compute, value):
    monkeypatch.setenv(ENV_VAR, value)
    monkeypatch.chdir(tmp_path)
    assert bits(table_of(params)) == bits(fresh) and bits(table_of(params)) == bits(fresh)
    assert compute.calls == 2
    assert list(tmp_path.iterdir()) == []


def test_where_the_cache_is(tmp_path, monkeypatch):
    assert cache_dir({ENV_VAR: str(tmp_path), "XDG_CACHE_HOME": "/x"}) == tmp_path
    assert cache_dir({"XDG_CACHE_HOME": str(tmp_path)}) == tmp_path / "rowsim"
    monkeypatch.setenv("HOME", str(tmp_path))
    assert cache_dir({}) == tmp_path / ".cache" / "rowsim"
    assert cache_dir({"XDG_CACHE_HOME": ""}) == tmp_path / ".cache" / "rowsim"
    assert cache_dir({ENV_VAR: "off"}) is None and cache_dir({ENV_VAR: ""}) is None


def probe(directory: Path, text: str) -> None:
    """Module ``table_cache_probe`` in ``directory``: its source, and a (not loadable) compiled
    extension beside it, which Python would import first, as it does mypyc's."""
    (directory / "table_cache_probe.py").write_text(text)
    (directory / f"table_cache_probe{importlib.machinery.EXTENSION_SUFFIXES[0]}").write_bytes(b"\x7fELF")


def test_the_key_follows_the_source_text_also_of_a_compiled_module(tmp_path, monkeypatch, params):
    monkeypatch.syspath_prepend(str(tmp_path))
    probe(tmp_path, "X = 1\n")
    assert source_path("table_cache_probe") == tmp_path / "table_cache_probe.py"
    before = table_key("t", params, ["table_cache_probe"])
    probe(tmp_path, "X = 2\n")
    after = table_key("t", params, ["table_cache_probe"])
    assert before is not None and after is not None and before != after
    probe(tmp_path, "X = 1\n")
    assert table_key("t", params, ["table_cache_probe"]) == before


def test_without_the_source_there_is_no_key_and_no_file(cache, params):
    assert table_key("t", params, ["no_such_module_anywhere"]) is None
    calls = []

    def compute() -> int:
        calls.append(1)
        return 7

    assert cached("t", params, ["no_such_module_anywhere"], compute, int, int) == 7
    assert calls == [1] and not cache.exists()


def test_the_tables_sources_are_found_in_this_tree():
    root = Path(__file__).resolve().parents[2]
    for module in (*conflicts._COMPUTED_BY, *geometry._FACTS_COMPUTED_BY):
        assert source_path(module) == root / (module.replace(".", "/") + ".py")


# --- the paths' sampled facts (shared.model.geometry, which may run compiled: no stand-ins) ---


def facts_bits(facts) -> list:
    occupancy, divergence = facts
    for x in (*(v for pair in occupancy.values() for v in pair), *divergence.values()):
        assert type(x) is float
    return [
        [(k, lo.hex(), hi.hex()) for k, (lo, hi) in occupancy.items()],
        [(k, d.hex()) for k, d in divergence.items()],
    ]


def facts_of(params: ModelParams):
    """geometry._path_facts without its per-process memo: from disk or computed."""
    return geometry._path_facts.__wrapped__(params)


def test_the_path_facts_read_back_bit_for_bit(cache, params):
    fresh = geometry.compute_path_facts(params)
    assert facts_bits(facts_of(params)) == facts_bits(fresh)  # computed and stored
    (path,) = cache.glob(f"path_facts-*{SUFFIX}")
    assert facts_bits(facts_of(params)) == facts_bits(fresh)  # read back
    # what is read is the file: a value changed in it comes back (and a World of them is built)
    occupancy, divergence = geometry.compute_path_facts(params)
    divergence[(5, "S", "L")] = 123.25
    key = path.name.removeprefix("path_facts-").removesuffix(SUFFIX)
    store(cache, "path_facts", key, geometry.encode_facts((occupancy, divergence)))
    assert facts_of(params)[1][(5, "S", "L")] == 123.25


@pytest.mark.parametrize(
    "payload",
    [
        pytest.param(lambda rows: rows[:1], id="one-part"),
        pytest.param(lambda rows: [rows[0][:-1], rows[1]], id="a-path-missing"),
        pytest.param(lambda rows: [rows[0], rows[1] + rows[1][:1]], id="a-pair-twice"),
        pytest.param(lambda rows: [rows[0], [[1, "S", "L", 2]] + rows[1][1:]], id="an-int-length"),
        pytest.param(lambda rows: [[[1.0, "S", 1.0, 2.0]] + rows[0][1:], rows[1]], id="a-float-lane"),
        pytest.param(lambda rows: [[r[:3] for r in rows[0]], rows[1]], id="short-rows"),
        pytest.param(lambda rows: 5, id="a-number"),
    ],
)
def test_path_facts_it_did_not_write_are_recomputed(cache, params, payload):
    fresh = geometry.compute_path_facts(params)
    facts_of(params)
    (path,) = cache.glob(f"path_facts-*{SUFFIX}")
    key = path.name.removeprefix("path_facts-").removesuffix(SUFFIX)
    store(cache, "path_facts", key, payload(geometry.encode_facts(fresh)))
    assert facts_bits(facts_of(params)) == facts_bits(fresh)
    assert geometry.decode_facts(load(cache, "path_facts", key)) is not None  # repaired
