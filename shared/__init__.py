"""rowsim's shared code: the model, the protocol, the strategies, the bus, results, the runtime.

Some modules are compiled to C extensions at install (setup.py, mypyc); Python then imports the
extension instead of the ``.py`` beside it. In a source tree (an editable install) an edited
module would go on running from its old extension without a word, so importing a package of
rowsim first checks that no extension is older than its source (:func:`check_extensions`).
"""

from __future__ import annotations

from pathlib import Path


def stale_extensions(package_dir: Path) -> list[Path]:
    """Sources under ``package_dir`` modified after the extension compiled from them (none
    outside a source tree: an installed package has no ``setup.py`` beside it).

    A module's extension is a small stub that loads mypyc's one shared library (``*__mypyc*.so``
    at the tree's root); ``setup.py build_ext --inplace`` rewrites only that library when a stub
    is unchanged, so a module was built when the later of the two was.
    """
    root = package_dir.parent
    if not (root / "setup.py").is_file():
        return []
    shared_lib = max((lib.stat().st_mtime for lib in root.glob("*__mypyc*.so")), default=0.0)
    stale = []
    for ext in package_dir.rglob("*.so"):
        source = ext.with_name(ext.name.split(".", 1)[0] + ".py")
        if source.is_file() and source.stat().st_mtime > max(ext.stat().st_mtime, shared_lib):
            stale.append(source)
    return sorted(stale)


def check_extensions(package_dir: Path) -> None:
    """Refuse to import from a source tree whose compiled modules are older than their source."""
    stale = stale_extensions(package_dir)
    if stale:
        names = ", ".join(str(p.relative_to(package_dir.parent)) for p in stale)
        raise ImportError(
            f"compiled modules older than their source: {names}. Rebuild them with `pip install -e .`, "
            "or run every module as Python: `find shared services -name '*.so' -delete`"
        )


check_extensions(Path(__file__).parent)
