"""The API's routers, one per resource, in the order ``create_app`` includes them."""

from . import compare, health, prometheus, runs, stream, view, web

ROUTERS = (health.router, runs.router, compare.router, stream.router, view.router, prometheus.router, web.router)

__all__ = ["ROUTERS"]
