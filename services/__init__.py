"""The services of rowsim: clock, vehicle agents, metrics API. Each has ``main(config)``."""

from pathlib import Path

from shared import check_extensions

check_extensions(Path(__file__).parent)  # the vehicle agent's modules are compiled (setup.py)
