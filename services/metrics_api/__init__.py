"""The metrics service (FastAPI over the bus). Not built yet: see issue 5.

Its aggregation will reuse :mod:`shared.recording` and :mod:`shared.metrics`, the same code that
produces ``summary.json`` for ``rowsim run``.
"""
