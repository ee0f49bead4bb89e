"""No lost runs (issue 17): result files are written atomically — a write that fails (a full disk,
ENOSPC, after any number of bytes) leaves the old files or none, never a truncated one, and says
which file — and a destination that cannot be written is found before a run.

Two full disks: a write that raises ENOSPC after N bytes (every writer, any N), and a real one (a
64 KiB tmpfs, where the test can mount one; root in a container usually can).
"""

from __future__ import annotations

import errno
import io
import os
import subprocess
from dataclasses import replace
from pathlib import Path

import pytest

from rowsim import figures, runs_csv
from rowsim.inprocess import run_inprocess
from shared.config import RunConfig
from shared.results.files import BadDestination, FileSet, ResultsNotWritten, check_db, check_out_dir, write_text
from shared.results.outputs import build_summary, write_outputs


@pytest.fixture(scope="module")
def played():
    """A short run with its trace: (result, summary)."""
    result = run_inprocess(RunConfig(rate_veh_per_lane_h=400, duration_s=20, seed=3, agents=1), keep_trace=True)
    return result, build_summary(result)


def full_disk_after(monkeypatch, limit: int) -> None:
    """Every file opened by ``shared.results.files`` from now on fails with ENOSPC once ``limit``
    bytes have gone to it (what a file system with ``limit`` bytes free does)."""

    class Full(io.FileIO):
        def write(self, b) -> int:
            room = limit - self.tell()
            if len(b) > room:
                if room > 0:
                    super().write(bytes(b)[:room])
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return super().write(b)

    def fdopen(fd, mode="r", buffering=-1, encoding=None, newline=None, **_):
        raw = io.BufferedWriter(Full(fd, "w"))
        return raw if "b" in mode else io.TextIOWrapper(raw, encoding=encoding, newline=newline)

    monkeypatch.setattr(os, "fdopen", fdopen)


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (hidden temporary ones too) and its bytes."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_run_folder_is_written_whole(tmp_path, played):
    result, summary = played
    write_outputs(tmp_path / "run", result, summary)
    files = snapshot(tmp_path / "run")
    assert sorted(files) == ["summary.json", "trace.csv", "vehicles.csv"]
    assert all(oct((tmp_path / "run" / n).stat().st_mode & 0o777) == oct(0o666 & ~_umask()) for n in files)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@pytest.mark.parametrize("limit", [0, 1, 100, 8192, 50_000])
def test_a_full_disk_leaves_the_old_run_folder_and_no_truncated_file(tmp_path, played, monkeypatch, limit):
    result, summary = played
    folder = tmp_path / "run"
    older = replace(result, trace=result.trace[: len(result.trace) // 3])  # a different, earlier run
    write_outputs(folder, older, {**summary, "seed": 99})
    before = snapshot(folder)
    full_disk_after(monkeypatch, limit)
    with pytest.raises(ResultsNotWritten, match=r"cannot write .*(vehicles|trace)\.csv: No space left") as err:
        write_outputs(folder, result, summary)
    assert err.value.errno == errno.ENOSPC
    assert snapshot(folder) == before  # the old state, whole, and no temporary file left


def test_a_full_disk_leaves_no_file_in_a_new_folder(tmp_path, played, monkeypatch):
    full_disk_after(monkeypatch, 5000)
    with pytest.raises(ResultsNotWritten):
        write_outputs(tmp_path / "run", *played)
    assert snapshot(tmp_path / "run") == {}  # no summary.json presents an incomplete run as complete


def _figure():
    fig, (ax,) = figures._new()
    ax.plot(range(100), range(100))
    return fig


WRITERS = {
    "report.md": lambda d, summary: write_text(d / "report.md", "# report\n" * 1000),
    "runs.csv": lambda d, summary: runs_csv.write(
        d / "runs.csv", [runs_csv.flatten(summary, "rss/rate400/seed3")] * 50
    ),
    "figure": lambda d, summary: figures._save(_figure(), d / "fig.png"),
}


@pytest.mark.parametrize("name", WRITERS)
def test_every_other_writer_keeps_the_old_file_on_a_full_disk(tmp_path, played, monkeypatch, name):
    WRITERS[name](tmp_path, played[1])  # the old state
    before = snapshot(tmp_path)
    full_disk_after(monkeypatch, 200)
    with pytest.raises(ResultsNotWritten, match="No space left"):
        WRITERS[name](tmp_path, played[1])
    assert snapshot(tmp_path) == before


def test_a_failed_write_in_a_file_set_publishes_none_of_its_files(tmp_path):
    (tmp_path / "a").write_text("old a")
    with pytest.raises(RuntimeError), FileSet() as files:
        with files.open(tmp_path / "a") as f:
            f.write("new a")
        with files.open(tmp_path / "b") as f:
            f.write("new b")
        raise RuntimeError("interrupted before the end")
    assert snapshot(tmp_path) == {"a": b"old a"}


# --- destinations, before a run --------------------------------------------------------------
def test_good_destinations_pass_and_nothing_is_created(tmp_path):
    check_out_dir(tmp_path / "new" / "deeper")
    check_db(tmp_path / "new" / "store.sqlite")
    (tmp_path / "empty.sqlite").touch()
    check_db(tmp_path / "empty.sqlite")  # an empty file is an empty database
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.sqlite"]


def test_bad_destinations_are_named_with_the_reason(tmp_path):
    (tmp_path / "file").write_text("x")
    (tmp_path / "notes.sqlite").write_text("not a database, longer than its header")
    cases = [
        (check_out_dir, tmp_path / "file", "is a file, not a folder"),
        (check_out_dir, tmp_path / "file" / "sub", "lies under .*file, which is a file"),
        (check_db, tmp_path, "is a folder, not an SQLite file"),
        (check_db, tmp_path / "file" / "x.sqlite", "is a file, not a folder"),
        (check_db, tmp_path / "notes.sqlite", "not an SQLite database"),
    ]
    for check, path, reason in cases:
        with pytest.raises(BadDestination, match=reason):
            check(path)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes in a read-only folder (the tmpfs test covers it)")
def test_a_read_only_folder_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o555)
    with pytest.raises(BadDestination, match="cannot write in"):
        check_out_dir(ro / "run")


@pytest.fixture
def tiny_fs(tmp_path):
    """A 64 KiB tmpfs at ``tmp_path/fs`` (skipped where mounting is not allowed)."""
    mnt = tmp_path / "fs"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=True)


def test_a_real_full_disk_leaves_the_old_folder(tiny_fs, played):
    result, summary = played
    short = replace(result, trace=result.trace[:50])
    write_outputs(tiny_fs / "run", short, summary)  # fits
    before = snapshot(tiny_fs / "run")
    with pytest.raises(ResultsNotWritten, match=r"trace\.csv: No space left on device"):
        write_outputs(tiny_fs / "run", result, summary)  # its trace does not fit
    assert snapshot(tiny_fs / "run") == before


def test_a_read_only_mount_is_refused_before_a_run(tiny_fs):
    subprocess.run(["mount", "-o", "remount,ro", str(tiny_fs)], check=True)
    with pytest.raises(BadDestination, match="cannot write in .*Read-only file system"):
        check_out_dir(tiny_fs / "run")
    with pytest.raises(BadDestination, match="Read-only file system"):
        check_db(tiny_fs / "store.sqlite")
