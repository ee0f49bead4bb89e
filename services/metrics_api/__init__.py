"""The metrics service: watches runs on the bus (``watcher``), keeps them in SQLite (``store``)
and answers over REST (``app``). Its figures come from :mod:`shared.recording` and
:mod:`shared.metrics`, the same code that writes ``summary.json`` for ``rowsim run``.
"""
