"""Where results go: a destination checked before a run starts, and files written atomically.

Every result file (a run's ``summary.json``, ``vehicles.csv``, ``trace.csv``; a sweep's
``sweep.json`` and ``runs.csv``; a report's ``report.md`` and figures) is written through
:class:`FileSet`: each file to a temporary file beside it (same folder, so the same file system),
flushed and fsynced, and only once all of them are complete renamed over their names with
``os.replace`` (atomic on POSIX), the folder fsynced after. A write that fails — a full disk
(ENOSPC), a folder made read-only (EACCES, EROFS) — removes the temporary files and raises
:class:`ResultsNotWritten` naming the file: the folder keeps its old state, never a truncated
file that looks complete.

:func:`check_out_dir` and :func:`check_db` say before a run whether its folder and its SQLite
store can be written at all, so that a run is not computed to be lost.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

#: the first bytes of every SQLite 3 database file (sqlite.org/fileformat.html, 1.3)
SQLITE_HEADER = b"SQLite format 3\x00"


class ResultsNotWritten(OSError):
    """A result file could not be written; the message names it (its ``errno`` is the cause's)."""


class BadDestination(ValueError):
    """An ``--out`` or ``--db`` that cannot be written, found before the run."""


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class FileSet:
    """Files published together: ``with FileSet() as files: with files.open(path) as f: ...``.

    Files are renamed into place in the order they were opened, when the ``with`` block ends
    without an exception (open the file that marks a complete folder, ``summary.json``, last).
    """

    def __init__(self) -> None:
        self._staged: list[tuple[Path, Path]] = []  # (temporary, final)

    @contextlib.contextmanager
    def open(self, path: Path, mode: str = "w", **kwargs: Any) -> Iterator[IO[Any]]:
        """A file object that writes to a temporary file beside ``path`` (``mode`` "w" or "wb";
        text is UTF-8 unless ``encoding`` says otherwise)."""
        path = Path(path)
        if "b" not in mode:
            kwargs.setdefault("encoding", "utf-8")
        tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
        try:  # the mode a plain open() gives (0o666 less the umask), not mkstemp's 0o600
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except OSError as exc:
            raise ResultsNotWritten(exc.errno, f"cannot write {path}: {exc.strerror}") from exc
        self._staged.append((tmp, path))
        try:
            with os.fdopen(fd, mode, **kwargs) as f:
                yield f
                f.flush()
                os.fsync(f.fileno())
        except OSError as exc:
            raise ResultsNotWritten(exc.errno, f"cannot write {path}: {exc.strerror or exc}") from exc

    def commit(self) -> None:
        folders = []
        for tmp, path in self._staged:
            try:
                os.replace(tmp, path)
            except OSError as exc:
                raise ResultsNotWritten(exc.errno, f"cannot write {path}: {exc.strerror}") from exc
            if path.parent not in folders:
                folders.append(path.parent)
        self._staged = []
        for folder in folders:
            _fsync_dir(folder)

    def discard(self) -> None:
        for tmp, _ in self._staged:
            with contextlib.suppress(OSError):
                tmp.unlink()
        self._staged = []

    def __enter__(self) -> FileSet:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            try:
                self.commit()
            finally:
                self.discard()  # whatever a failed rename left
        else:
            self.discard()


@contextlib.contextmanager
def open_in(files: FileSet | None, path: Path, mode: str = "w", **kwargs: Any) -> Iterator[IO[Any]]:
    """``files.open(path)``, or with ``files`` None a file set of its own, published on exit."""
    if files is not None:
        with files.open(path, mode, **kwargs) as f:
            yield f
        return
    with FileSet() as own, own.open(path, mode, **kwargs) as f:
        yield f


def write_text(path: Path, text: str) -> None:
    """``path`` holds ``text`` (UTF-8), written atomically."""
    with FileSet() as files, files.open(path) as f:
        f.write(text)


def make_dir(folder: Path) -> Path:
    """``folder`` and its parents, created; :class:`ResultsNotWritten` naming it if that fails."""
    try:
        Path(folder).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ResultsNotWritten(exc.errno, f"cannot create the folder {folder}: {exc.strerror}") from exc
    return Path(folder)


def _nearest_existing(path: Path) -> Path:
    """``path`` or its closest ancestor that exists (lexically: ``..`` is not resolved)."""
    p = Path(os.path.abspath(path))
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _probe_writable(folder: Path, what: str) -> None:
    """Create and remove a file in ``folder``: the only test that also holds for root and for
    read-only mounts."""
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise BadDestination(f"{what}: cannot write in {folder}: {exc.strerror}") from None


def check_out_dir(path: Path, what: str = "--out") -> None:
    """Raise :class:`BadDestination` if ``path`` cannot become a folder of result files: it is a
    file, it lies under a file, or the folder it is (or would be created in) cannot be written.
    Creates nothing."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise BadDestination(f"{what} {path}: is a file, not a folder")
    base = _nearest_existing(path)
    if not base.is_dir():
        raise BadDestination(f"{what} {path}: lies under {base}, which is a file, not a folder")
    _probe_writable(base, f"{what} {path}")


def check_db(path: Path, what: str = "--db") -> None:
    """Raise :class:`BadDestination` if ``path`` cannot be the run store: a folder, under a file,
    in a folder that cannot be written, or an existing file that is not an SQLite database (or
    cannot be written). Creates nothing."""
    path = Path(path)
    if path.is_dir():
        raise BadDestination(f"{what} {path}: is a folder, not an SQLite file")
    if not path.exists():
        check_out_dir(path.parent, f"{what} {path}: its folder")
        return
    try:
        with open(path, "rb") as f:
            head = f.read(len(SQLITE_HEADER))
    except OSError as exc:
        raise BadDestination(f"{what} {path}: cannot be read: {exc.strerror}") from None
    if head and head != SQLITE_HEADER:  # an empty file is an empty database
        raise BadDestination(f"{what} {path}: not an SQLite database")
    if not os.access(path, os.R_OK | os.W_OK):
        raise BadDestination(f"{what} {path}: cannot be written (permission denied)")
    _probe_writable(path.parent, f"{what} {path}")  # SQLite writes its journal beside it
