"""What every service process shares, by concern: ``loop`` (the receive loop, stopping on
signals), ``cli_args`` (arguments and ``ROWSIM_*`` variables, logging), ``readiness`` (waiting for
another service), ``settings`` (the variables themselves)."""
