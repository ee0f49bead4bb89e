"""A Zenoh router as its own process (no ``zenohd`` exists on PyPI; a Python session in router
mode is a complete router). It runs no Python code per message, so routing never waits for a GIL."""
