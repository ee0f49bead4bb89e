"""The clock: drives 0.1 s ticks in lockstep over the live agent processes."""
