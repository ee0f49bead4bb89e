"""Where the SUMO binaries are: the ``eclipse-sumo`` PyPI package (``pip install -e '.[sumo]'``).

Nothing here is cached at module level: every call looks again, so a test that installs or
removes SUMO sees the change.
"""

from __future__ import annotations

import importlib
import os
import signal
import subprocess
from pathlib import Path

INSTALL_HINT = "SUMO is not installed: pip install -e '.[sumo]' (the eclipse-sumo package from PyPI)"


class SumoMissing(RuntimeError):
    """The ``sumo`` package cannot be imported, or its binaries do not run."""


class SumoFailed(RuntimeError):
    """A SUMO binary (netconvert, sumo) exited with an error; the message quotes its log."""


def sumo_home() -> Path:
    """The folder with ``bin/sumo`` and ``bin/netconvert`` of the installed ``eclipse-sumo``.

    Raises :class:`SumoMissing` with the install command when the package is absent.
    """
    try:
        sumo = importlib.import_module("sumo")  # the eclipse-sumo wheel (untyped)
    except ImportError as e:
        raise SumoMissing(INSTALL_HINT) from e
    home = Path(sumo.SUMO_HOME)
    if not (home / "bin" / "sumo").exists():
        raise SumoMissing(f"{INSTALL_HINT}; found the sumo package but no {home / 'bin' / 'sumo'}")
    return home


def binary(name: str) -> Path:
    """Path of one SUMO tool, e.g. ``binary("netconvert")``."""
    path = sumo_home() / "bin" / name
    if not path.exists():
        raise SumoMissing(f"{INSTALL_HINT}; no {path}")
    return path


def environment() -> dict[str, str]:
    """The environment SUMO's binaries run in: ours with ``SUMO_HOME`` set (silences its warning)."""
    env = dict(os.environ)
    env["SUMO_HOME"] = str(sumo_home())
    return env


#: prctl(2) option: the signal the calling process gets when its parent dies
PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """In a SUMO child, before it execs (``preexec_fn``): the kernel kills it when the process that
    started it dies, even by a signal that gives no chance to clean up (a sweep's worker stopped
    by SIGTERM), so that no ``sumo`` outlives the run it belongs to. Linux only; a no-op elsewhere."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        pass


def run_tool(name: str, args: list[str], cwd: Path, timeout_s: float | None = None) -> subprocess.CompletedProcess:
    """Run a SUMO tool in ``cwd``; raise :class:`SumoFailed` with its output if it fails."""
    cmd = [str(binary(name)), *args]
    proc = subprocess.run(
        cmd,
        cwd=cwd,
        env=environment(),
        capture_output=True,
        text=True,
        timeout=timeout_s,
        preexec_fn=die_with_parent,
    )
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout)[-3000:]
        raise SumoFailed(f"{name} exited with {proc.returncode} in {cwd}:\n{tail}")
    return proc


def sumo_version() -> str:
    """The first line of ``sumo --version``, e.g. ``Eclipse SUMO sumo 1.28.0``."""
    proc = subprocess.run(
        [str(binary("sumo")), "--version"], env=environment(), capture_output=True, text=True, timeout=30
    )
    return proc.stdout.splitlines()[0].strip() if proc.stdout else ""


def sumo_available() -> bool:
    """True when the ``sumo`` package imports and its ``sumo`` and ``netconvert`` binaries run."""
    try:
        for tool in ("sumo", "netconvert"):
            proc = subprocess.run(
                [str(binary(tool)), "--version"], env=environment(), capture_output=True, text=True, timeout=30
            )
            if proc.returncode != 0:
                return False
    except (SumoMissing, OSError, subprocess.TimeoutExpired):
        return False
    return True
