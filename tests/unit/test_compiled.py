"""The guard against compiled modules older than their source (shared.check_extensions; setup.py
compiles the hot modules with mypyc, and Python imports an extension before the .py beside it)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from shared import check_extensions, stale_extensions

EXT = "kinematics.cpython-311-x86_64-linux-gnu.so"


def tree(root: Path, with_setup: bool = True) -> Path:
    """A source tree: setup.py beside package ``pkg``, one module and its extension, the
    extension 10 s older than the source."""
    pkg = root / "pkg" / "model"
    pkg.mkdir(parents=True)
    if with_setup:
        (root / "setup.py").write_text("")
    (pkg / "kinematics.py").write_text("")
    (pkg / EXT).write_bytes(b"")
    t = (pkg / "kinematics.py").stat().st_mtime
    os.utime(pkg / EXT, (t - 10, t - 10))
    return root / "pkg"


def test_an_extension_older_than_its_source_refuses_the_import(tmp_path):
    pkg = tree(tmp_path)
    assert stale_extensions(pkg) == [pkg / "model" / "kinematics.py"]
    with pytest.raises(ImportError, match="pkg/model/kinematics.py"):
        check_extensions(pkg)


def test_a_rebuilt_extension_is_fresh(tmp_path):
    pkg = tree(tmp_path)
    t = (pkg / "model" / "kinematics.py").stat().st_mtime
    os.utime(pkg / "model" / EXT, (t + 1, t + 1))
    assert stale_extensions(pkg) == []


def test_a_rebuilt_shared_library_makes_unchanged_stubs_fresh(tmp_path):
    """``setup.py build_ext --inplace`` rewrites mypyc's shared library, not an unchanged stub."""
    pkg = tree(tmp_path)
    t = (pkg / "model" / "kinematics.py").stat().st_mtime
    lib = tmp_path / "0123abcd__mypyc.cpython-311-x86_64-linux-gnu.so"
    lib.write_bytes(b"")
    os.utime(lib, (t - 5, t - 5))
    assert stale_extensions(pkg) == [pkg / "model" / "kinematics.py"]  # built before the edit
    os.utime(lib, (t + 1, t + 1))
    assert stale_extensions(pkg) == []


def test_an_installed_package_is_not_checked(tmp_path):
    """Without setup.py beside it (site-packages), file times say nothing about the build."""
    assert stale_extensions(tree(tmp_path, with_setup=False)) == []


def test_this_checkout_has_no_stale_extension():
    for package in ("shared", "services"):
        assert stale_extensions(Path(__file__).parents[2] / package) == []
