"""Tables derived from the model's parameters, kept on disk between processes.

The conflict table (``shared.model.conflicts``) and the paths' sampled facts
(``shared.model.geometry``) cost every process that builds them about a second of CPU, the same
second each time. A table is stored once per **key**: the SHA-256 of this format's version, the
table's name, every field of the :class:`~shared.model.params.ModelParams` (floats by
``float.hex``, so exact), the source text of the modules that compute it (and of this one), and the
numpy, Python, libc and machine it was computed with. Anything else changes the key, and the table
is computed afresh.

Where: ``$ROWSIM_CACHE_DIR``, else ``$XDG_CACHE_HOME/rowsim``, else ``~/.cache/rowsim``;
``ROWSIM_CACHE_DIR=""`` or ``off`` turns the cache off. Files are msgpack (floats as IEEE
doubles, which round-trip bit for bit), never pickle, written to a temporary file in the same
directory and renamed into place, so a reader never sees half a file. A missing, unreadable,
corrupt or foreign file is a miss, and an unwritable directory only means the table is computed
every time: the cache can make a process faster, never change what it computes or make it fail.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import logging
import os
import platform
import sys
import tempfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import msgpack
import numpy as np

log = logging.getLogger("rowsim.table_cache")

#: bumped whenever the layout of a cache file changes
FORMAT_VERSION = 1
#: the environment variable naming the cache's directory ("" or "off": no cache)
ENV_VAR = "ROWSIM_CACHE_DIR"
#: a file's extension
SUFFIX = ".msgpack"

T = TypeVar("T")


def cache_dir(environ: Mapping[str, str] = os.environ) -> Path | None:
    """The directory tables are kept in, or None when the cache is turned off."""
    explicit = environ.get(ENV_VAR)
    if explicit is not None:
        return None if explicit.strip() in ("", "off") else Path(explicit)
    xdg = environ.get("XDG_CACHE_HOME", "")
    if xdg:
        return Path(xdg) / "rowsim"
    try:
        return Path.home() / ".cache" / "rowsim"
    except RuntimeError:  # no home directory to be found
        return None


def source_path(module: str) -> Path | None:
    """The ``.py`` file of an importable module, also when Python runs its compiled extension
    (mypyc's ``.so`` beside it); None if there is none."""
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None:
        return None
    origin = Path(spec.origin)
    source = origin if origin.suffix == ".py" else origin.with_name(module.rpartition(".")[2] + ".py")
    return source if source.is_file() else None


def source_digest(paths: Iterable[Path]) -> str:
    """SHA-256 of the given files' bytes, each with its name and length (hex)."""
    h = hashlib.sha256()
    for path in paths:
        data = path.read_bytes()
        h.update(f"{path.name}:{len(data)}:".encode())
        h.update(data)
    return h.hexdigest()


def exact(value: Any) -> Any:
    """A parameter's value in a form msgpack packs exactly: floats by ``float.hex``, tuples as
    lists; TypeError for anything else than bool, int, str, float and tuples of them."""
    if isinstance(value, float):
        return ["f", value.hex()]
    if isinstance(value, bool | int | str):
        return value
    if isinstance(value, tuple):
        return ["t", [exact(v) for v in value]]
    raise TypeError(f"no exact key for a parameter of type {type(value).__name__}")


def table_key(name: str, params: Any, modules: Sequence[str]) -> str | None:
    """The key of table ``name`` of the dataclass ``params`` computed by ``modules`` (hex), or None
    when a module's source cannot be found (then nothing says which code a file came from)."""
    paths = [source_path(m) for m in (*modules, __name__)]
    if any(p is None for p in paths):
        return None
    fields = [[f.name, exact(getattr(params, f.name))] for f in dataclasses.fields(params)]
    ident = [
        FORMAT_VERSION,
        name,
        type(params).__qualname__,
        fields,
        source_digest(p for p in paths if p is not None),
        np.__version__,
        platform.python_implementation(),
        list(sys.version_info[:3]),
        list(platform.libc_ver()),
        platform.machine(),
    ]
    return hashlib.sha256(msgpack.packb(ident, use_bin_type=True)).hexdigest()


def file_of(directory: Path, name: str, key: str) -> Path:
    """Where table ``name`` of ``key`` is kept."""
    return directory / f"{name}-{key}{SUFFIX}"


def load(directory: Path, name: str, key: str) -> Any | None:
    """The payload stored for ``key``, or None if there is no readable, well-formed file of this
    format holding that key."""
    path = file_of(directory, name, key)
    try:
        data = msgpack.unpackb(path.read_bytes(), raw=False, strict_map_key=True)
    except FileNotFoundError:
        return None
    except (OSError, ValueError, TypeError, msgpack.UnpackException) as exc:
        log.debug("table cache: %s unreadable (%s)", path, exc)
        return None
    if not isinstance(data, dict) or data.get("format") != FORMAT_VERSION or data.get("key") != key:
        log.debug("table cache: %s is not a table of format %d and key %s", path, FORMAT_VERSION, key)
        return None
    return data.get("payload")


def store(directory: Path, name: str, key: str, payload: Any) -> None:
    """Write ``payload`` for ``key`` atomically (a temporary file renamed into place); any
    failure to write is logged at DEBUG and otherwise ignored."""
    data = msgpack.packb({"format": FORMAT_VERSION, "key": key, "payload": payload}, use_bin_type=True)
    tmp: str | None = None
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{name}-", suffix=".tmp", dir=directory)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, file_of(directory, name, key))
        tmp = None
    except OSError as exc:
        log.debug("table cache: cannot write %s to %s (%s)", name, directory, exc)
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


def cached(
    name: str,
    params: Any,
    modules: Sequence[str],
    compute: Callable[[], T],
    encode: Callable[[T], Any],
    decode: Callable[[Any], T],
    environ: Mapping[str, str] = os.environ,
) -> T:
    """Table ``name`` of ``params``: decoded from its file when there is a good one, else
    ``compute()``'d and stored. ``decode`` raises ValueError, TypeError, KeyError or IndexError
    on a payload it cannot take (then the table is computed and the file rewritten)."""
    directory = cache_dir(environ)
    key = table_key(name, params, modules) if directory is not None else None
    if directory is None or key is None:
        return compute()
    payload = load(directory, name, key)
    if payload is not None:
        try:
            return decode(payload)
        except (ValueError, TypeError, KeyError, IndexError) as exc:
            log.debug("table cache: %s of key %s does not decode (%s)", name, key, exc)
    table = compute()
    store(directory, name, key, encode(table))
    return table
