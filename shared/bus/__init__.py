"""The transport port (:class:`Bus`) and its adapters: in-memory and Eclipse Zenoh."""

from shared.bus.memory import MemoryBus, MemoryNetwork
from shared.bus.port import Bus, Delivery, Liveliness, Sample

__all__ = ["Bus", "Delivery", "Liveliness", "MemoryBus", "MemoryNetwork", "Sample"]
