"""rowsim: the command-line tool and the two ways to lay a run out on processes.

* :func:`rowsim.inprocess.run_inprocess` — every node in this process over the in-memory bus;
* :func:`rowsim.launcher.run_distributed` — the clock and the vehicle agents as separate
  processes over Eclipse Zenoh, this process being the router and the recorder.

Both run the same node code (clock, agent hosts, recorder) and give identical results.
"""
