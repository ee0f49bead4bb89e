"""The metrics service: watches runs on the bus (``watcher``), keeps them in SQLite (``store``)
and answers over REST (``app``). Its figures come from :mod:`shared.results.recording` and
:mod:`shared.results.metrics`, the same code that writes ``summary.json`` for ``rowsim run``.
"""
