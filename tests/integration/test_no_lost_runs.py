"""No lost runs, as a user meets them (issue 17): a bad ``--out`` or ``--db`` of every command is
exit 2 with the reason before anything is computed, and a disk that fills up after a run prints
the run's figures, names the file it could not write, exits 1 and leaves no truncated file."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration

QUICK = ["--duration", "30", "--transport", "inprocess", "--quiet"]


def rowsim(*args: str, env: dict | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    base = {k: v for k, v in os.environ.items() if not k.startswith("ROWSIM_") or k == "ROWSIM_CACHE_DIR"}
    return subprocess.run(
        [sys.executable, "-m", "rowsim.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**base, **(env or {})},
    )


@pytest.fixture
def places(tmp_path) -> dict[str, Path]:
    (tmp_path / "file").write_text("x")
    (tmp_path / "notes.sqlite").write_text("a text file, not a database")
    return {"file": tmp_path / "file", "notes": tmp_path / "notes.sqlite", "dir": tmp_path}


CASES = [
    (["run", *QUICK, "--out", "{file}"], "--out {file}: is a file, not a folder"),
    (["run", *QUICK, "--out", "{file}/sub"], "--out {file}/sub: lies under {file}, which is a file"),
    (["run", *QUICK, "--out", "{dir}/run", "--db", "{notes}"], "--db {notes}: not an SQLite database"),
    (["run", *QUICK, "--out", "{dir}/run", "--db", "{dir}"], "--db {dir}: is a folder, not an SQLite file"),
    (["run", *QUICK, "--out", "{dir}/run", "--db", "{file}/s.sqlite"], "its folder {file}: is a file"),
    (["sweep", "--rates", "200", "--seeds", "1", "--duration", "30", "--out", "{file}"], "--out {file}: is a file"),
    (["report", "{dir}", "--out", "{file}/r"], "--out {file}/r: lies under {file}"),
    (["metrics-api", "--port", "8765", "--db", "{notes}"], "--db {notes}: not an SQLite database"),
    (["up", "--db", "{notes}"], "--db {notes}: not an SQLite database"),
]


@pytest.mark.parametrize("args, reason", CASES, ids=[f"{a[0]}-{i}" for i, (a, _) in enumerate(CASES)])
def test_a_bad_destination_is_exit_2_before_the_run(places, args, reason):
    res = rowsim(*(a.format(**places) for a in args))
    assert res.returncode == 2, res.stderr
    assert reason.format(**places) in res.stderr
    assert res.stdout == ""  # no figures: nothing was computed
    assert not (places["dir"] / "run").exists()


def test_rowsim_up_names_a_bad_rowsim_db(places):
    res = rowsim("up", env={"ROWSIM_DB": str(places["notes"])})
    assert res.returncode == 2 and f"ROWSIM_DB {places['notes']}: not an SQLite database" in res.stderr


@pytest.fixture
def tiny_fs(tmp_path):
    """A 64 KiB tmpfs (skipped where mounting is not allowed)."""
    mnt = tmp_path / "fs"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=True)


def test_a_full_disk_after_the_run_prints_its_figures_and_names_the_file(tiny_fs):
    out = tiny_fs / "run"
    res = rowsim("run", *QUICK, "--rate", "400", "--trace", "--out", str(out), "--no-db")
    assert res.returncode == 1, res.stderr
    assert "throughput / ideal" in res.stdout and "NOT WRITTEN" in res.stdout  # the run's figures
    assert f"results not written: [Errno 28] cannot write {out}/trace.csv: No space left on device" in res.stderr
    assert sorted(p.name for p in out.iterdir()) == []  # no summary.json beside a cut trace.csv


def test_a_full_disk_keeps_the_previous_run_whole(tiny_fs):
    out = tiny_fs / "run"
    first = rowsim("run", *QUICK, "--duration", "5", "--out", str(out), "--no-db")
    assert first.returncode == 0, first.stderr
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    res = rowsim("run", *QUICK, "--rate", "400", "--seed", "2", "--trace", "--out", str(out), "--no-db")
    assert res.returncode == 1 and "No space left on device" in res.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert json.loads(before["summary.json"])["duration_s"] == 5


def test_a_read_only_mount_is_exit_2_before_the_run(tiny_fs):
    subprocess.run(["mount", "-o", "remount,ro", str(tiny_fs)], check=True)
    res = rowsim("run", *QUICK, "--out", str(tiny_fs / "run"), "--db", str(tiny_fs / "s.sqlite"))
    assert res.returncode == 2 and "Read-only file system" in res.stderr and res.stdout == ""
