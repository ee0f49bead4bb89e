"""SIGTERM and SIGHUP to ``rowsim run``, ``rowsim sweep`` and ``rowsim up`` mid-run stop every child
process and wait for it, as SIGINT does (issue 17): each command is started as a user starts it,
its process tree is read from /proc once every child is up, the signal goes to the command's own
process only (not its group, so that nothing but the command can stop the children), and after it
exits no process of that tree is left. Exit codes: 128 + the signal's number for a run and a
sweep (143 SIGTERM, 129 SIGHUP), 0 for ``rowsim up`` (a stack stopped on request, as after Ctrl-C).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rowsim.launcher import free_port

pytestmark = pytest.mark.integration

SIGNALS = [signal.SIGTERM, signal.SIGHUP]


def _stat(pid: int) -> list[str] | None:
    """Fields of /proc/<pid>/stat after the command name (state first), or None if gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None


def tree(pid: int) -> dict[tuple[int, str], str]:
    """Every descendant of ``pid`` as (pid, start time) → command line: the start time tells a
    process from a later one that reuses its pid."""
    parents: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and (st := _stat(int(entry.name))) is not None:
            parents.setdefault(int(st[1]), []).append(int(entry.name))
    out, todo = {}, [pid]
    while todo:
        for child in parents.get(todo.pop(), []):
            st = _stat(child)
            try:
                cmd = Path(f"/proc/{child}/cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            if st is not None:
                out[(child, st[19])] = cmd
                todo.append(child)
    return out


def alive(key: tuple[int, str]) -> bool:
    st = _stat(key[0])
    return st is not None and st[19] == key[1] and st[0] != "Z"  # a zombie holds nothing


def wait_for_tree(proc: subprocess.Popen, wanted: dict[str, int], timeout_s: float = 120.0) -> dict:
    """The command's process tree once it has at least ``wanted[fragment]`` processes whose
    command line holds each fragment (a guard against a command that never gets there)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert proc.poll() is None, f"exited early with {proc.returncode}"
        t = tree(proc.pid)
        if all(sum(frag in cmd for cmd in t.values()) >= n for frag, n in wanted.items()):
            return t
        time.sleep(0.2)
    raise AssertionError(f"not every child started: wanted {wanted}, have {list(tree(proc.pid).values())}")


def wait_for_log(proc: subprocess.Popen, cwd: Path, pattern: re.Pattern, timeout_s: float = 120.0) -> None:
    """Until the command's output (``cwd/output.log``) matches ``pattern``."""
    deadline = time.monotonic() + timeout_s
    while not pattern.search((cwd / "output.log").read_text()):
        assert proc.poll() is None and time.monotonic() < deadline, (cwd / "output.log").read_text()
        time.sleep(0.2)


def stop_and_check(
    proc: subprocess.Popen, cwd: Path, sig: int, expected_code: int, linger_s: float = 0.0, at_once: str = ""
) -> str:
    """Send ``sig`` to the command started in ``cwd``, wait for it, check its exit code and that
    its tree is gone; returns what it printed. ``linger_s``: how long a child not waited for may
    take to notice (multiprocessing's resource tracker, which exits when its pipe closes), except
    those whose command line holds ``at_once``, which must be gone when the command has exited."""
    before = tree(proc.pid)
    left: list[str] = []
    try:
        proc.send_signal(sig)
        proc.wait(timeout=60)
        left = [cmd for k, cmd in before.items() if at_once and at_once in cmd and alive(k)]
        deadline = time.monotonic() + linger_s
        while any(alive(k) for k in before) and time.monotonic() < deadline:
            time.sleep(0.1)
        left += [cmd for k, cmd in before.items() if alive(k) and cmd not in left]
    finally:  # whatever happened, leave nothing behind
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for k in before:
            if alive(k):
                os.kill(k[0], signal.SIGKILL)
    printed = (cwd / "output.log").read_text()  # see start()
    assert proc.returncode == expected_code, printed
    assert left == [], f"left running after {signal.Signals(sig).name}: {left}; it printed: {printed}"
    return printed


def start(*args: str, cwd: Path) -> subprocess.Popen:
    """``rowsim ARGS`` in a session of its own, both output streams to ``cwd/output.log`` (a
    file, not a pipe: an orphaned child would hold a pipe open)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROWSIM_") or k == "ROWSIM_CACHE_DIR"}
    with open(cwd / "output.log", "w") as log:
        return subprocess.Popen(
            [sys.executable, "-m", "rowsim.cli", *args],
            env=env,
            cwd=cwd,
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=log,
            start_new_session=True,  # nothing the test does reaches it but the signal it sends
        )


@pytest.mark.parametrize(
    "sig, router",
    [*((s, "clock") for s in SIGNALS), (signal.SIGTERM, "process")],
    ids=lambda x: x.name if isinstance(x, signal.Signals) else x,
)
def test_a_signal_to_rowsim_run_stops_the_router_clock_agents_and_manager(tmp_path, sig, router):
    proc = start(
        "run", "--strategy", "aim", "--rate", "400", "--duration", "3000", "--agents", "2",
        "--router", router, "--out", str(tmp_path / "run"), "--no-db", cwd=tmp_path,
    )  # fmt: skip
    # the router: the clock's own (its --listen) by default, else a process of its own
    routers = {"services.router": 1} if router == "process" else {"--listen": 1}
    t = wait_for_tree(
        proc, {**routers, "services.clock": 1, "services.vehicle_agent": 2, "services.intersection_manager": 1}
    )
    assert sum("services.router" in cmd for cmd in t.values()) == (router == "process")
    wait_for_log(proc, tmp_path, re.compile(r"t = +[1-9][0-9.]* s \(demand\)"))  # ticking: mid-run
    err = stop_and_check(proc, tmp_path, sig, 128 + sig)
    assert f"stopped by {signal.Signals(sig).name}" in err
    assert not (tmp_path / "run" / "summary.json").exists()  # a run cut short is not presented as one


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: s.name)
def test_a_signal_to_rowsim_sweep_stops_its_workers(tmp_path, sig):
    out = tmp_path / "sweep"
    proc = start(
        "sweep", "--strategies", "rss,rwa", "--rates", "600", "--seeds", "1", "--duration", "3000",
        "--jobs", "2", "--out", str(out), cwd=tmp_path,
    )  # fmt: skip
    wait_for_tree(proc, {"multiprocessing.spawn": 2})
    err = stop_and_check(proc, tmp_path, sig, 128 + sig, linger_s=10.0)
    assert f"interrupted by {signal.Signals(sig).name}" in err, err
    assert not list(out.glob("*/*/*/summary.json")), err  # the cells in progress are lost, not half-written
    assert (out / "runs.csv").read_text().count("\n") == 1, err  # the header alone: no finished run


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: s.name)
def test_a_signal_to_rowsim_up_stops_the_whole_stack(tmp_path, sig):
    proc = start(
        "up", "--strategy", "rss", "--duration", "3000", "--agents", "2", "--port", str(free_port()),
        "--router-port", str(free_port()), "--db", str(tmp_path / "s.sqlite"), cwd=tmp_path,
    )  # fmt: skip
    wait_for_tree(
        proc, {"services.router": 1, "services.metrics_api": 1, "services.clock": 1, "services.vehicle_agent": 2}
    )
    wait_for_log(proc, tmp_path, re.compile(r"demo run \S+ started"))
    err = stop_and_check(proc, tmp_path, sig, 0)
    assert f"{signal.Signals(sig).name}: stopping" in err


def _sumo_available() -> bool:
    from rowsim.sumo.binaries import sumo_available

    return sumo_available()


@pytest.mark.skipif(not _sumo_available(), reason="needs the sumo extra")
def test_a_signal_to_a_sweep_leaves_no_sumo_behind(tmp_path):
    """A SUMO cell's ``sumo`` is a grandchild: its worker dies at once on SIGTERM, and the kernel
    kills the ``sumo`` with it (``rowsim.sumo.binaries.die_with_parent``)."""
    proc = start(
        "sweep", "--strategies", "sumo_priority", "--rates", "800", "--seeds", "1", "--duration", "3600",
        "--jobs", "1", "--out", str(tmp_path / "sweep"), cwd=tmp_path,
    )  # fmt: skip
    wait_for_tree(proc, {"multiprocessing.spawn": 1, "--route-files=demand.rou.xml": 1})  # sumo itself
    stop_and_check(proc, tmp_path, signal.SIGTERM, 128 + signal.SIGTERM, linger_s=10.0, at_once="demand.rou.xml")
