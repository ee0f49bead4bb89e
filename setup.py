"""Build hook: compile rowsim's hot modules to C extensions with mypyc (issue 16, "Speed").

Everything else about the package is in pyproject.toml. The listed modules stay plain Python
source — the .py files are what is read, reviewed and type-checked — and mypyc turns each into
an extension module that Python imports in its place. Results are bit for bit the ones of the
pure-Python modules (tests/integration/test_reference_runs.py): the C code does the same IEEE
double operations in the same order, and ``-ffp-contract=off`` keeps the compiler from fusing a
multiply and an add into one rounding (an FMA), whatever CFLAGS or -march a machine adds.

No silent fallback: if compiling fails (no C compiler, no Python headers), the install fails,
so that a run's speed never depends on what happened to work on the machine.
``ROWSIM_PURE=1 pip install -e .`` installs without compiling (every module as Python).

An editable install builds the extensions beside their sources: after editing a listed module,
reinstall (``pip install -e .``), or the extension built from the old source is what runs.
"""

from __future__ import annotations

import os

from setuptools import setup

#: the modules compiled, from a profile of an in-process RWA run at λ = 800 (issue 16):
#: the vehicle agent and its host, the strategies' driving rules and kinematics, perception, the
#: safety checker, the frame codec, the acceptance rules and the recorder; and MCTS's planners;
#: and the model's parameters, so that every strategy reads their fields natively
COMPILED = [
    "shared/model/params.py",
    "shared/model/kinematics.py",
    "shared/model/geometry.py",
    "shared/model/perception.py",
    "shared/model/records.py",  # VehicleRecord: built per vehicle-tick by every process that decodes a frame
    "shared/strategies/step.py",
    "shared/strategies/driving.py",
    "shared/strategies/rss/strategy.py",
    "shared/strategies/rwa/areas.py",
    "shared/strategies/rwa/strategy.py",
    "shared/strategies/mcts/schedule.py",
    "shared/strategies/mcts/subzones.py",
    "shared/strategies/mcts/draws.py",
    "shared/strategies/mcts/search.py",
    "shared/strategies/mcts/beam.py",
    "shared/strategies/mcts/strategy.py",
    "shared/results/safety.py",
    "shared/results/recording.py",
    "shared/protocol/messages.py",
    "shared/protocol/fields.py",
    "shared/protocol/acceptance.py",
    "shared/protocol/parts.py",
    "shared/protocol/topics.py",
    "shared/protocol/sequence.py",
    "shared/protocol/delivery.py",
    "shared/model/point_queue.py",
    "shared/bus/port.py",  # Sample: one built per sample published (a frozen dataclass: interpreted __init__)
    "shared/bus/memory.py",  # the in-process run's delivery loop
    "services/vehicle_agent/agent.py",
    "services/vehicle_agent/host.py",
    "services/clock/core.py",
]

#: no fused multiply-add: every product and sum rounded on its own, as CPython does
NO_FMA = "-ffp-contract=off"


def ext_modules() -> list:
    """mypyc's extensions for :data:`COMPILED`, or none under ROWSIM_PURE=1."""
    if os.environ.get("ROWSIM_PURE", "") not in ("", "0"):
        return []
    from mypyc.build import mypycify  # build-system.requires brings it (mypy)

    extensions = mypycify(COMPILED, opt_level="3")
    for ext in extensions:
        ext.extra_compile_args = [*ext.extra_compile_args, NO_FMA]
    return extensions


setup(ext_modules=ext_modules())
