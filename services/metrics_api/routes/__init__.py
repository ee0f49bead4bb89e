"""The API's routers, one per resource, in the order ``create_app`` includes them."""

from . import compare, health, prometheus, runs, stream

ROUTERS = (health.router, runs.router, compare.router, stream.router, prometheus.router)

__all__ = ["ROUTERS"]
