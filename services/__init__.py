"""The services of rowsim: clock, vehicle agents, metrics API. Each has ``main(config)``."""
