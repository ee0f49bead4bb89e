"""The transport port (:class:`Bus`) and its adapters: in-memory and Eclipse Zenoh."""

from .port import Bus, Delivery
from .memory import MemoryBus, MemoryNetwork

__all__ = ["Bus", "Delivery", "MemoryBus", "MemoryNetwork"]
