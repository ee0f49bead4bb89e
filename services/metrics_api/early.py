"""Messages of runs not announced yet, held until their ``RunInfo`` arrives — bounded in total.

Traffic of a run id can reach the watcher before the run's ``RunInfo`` (nothing orders the
clock's announcement against the agents' first messages). The buffer holds such messages for
every run id together within two limits — a count of messages and a count of bytes (payload and
key) — and when either would be exceeded it drops the oldest message held, whatever its run id,
and counts it. So a flood to run ids that are never announced costs at most the limits, and
a run announced later gets whatever of its early traffic is still held.
"""

from __future__ import annotations

from collections import OrderedDict, deque
from dataclasses import dataclass

from shared.bus import Sample

#: default limits of the buffer: messages, and bytes of payload and key (all run ids together)
MAX_EARLY_MESSAGES = 10_000
MAX_EARLY_BYTES = 32 * 1024 * 1024


@dataclass
class EarlyStats:
    held_messages: int
    held_bytes: int
    held_run_ids: int
    dropped_messages: int
    dropped_bytes: int


class EarlyBuffer:
    """Held messages by run id, oldest dropped first once ``max_messages`` or ``max_bytes`` is reached."""

    def __init__(self, max_messages: int = MAX_EARLY_MESSAGES, max_bytes: int = MAX_EARLY_BYTES):
        if max_messages < 0 or max_bytes < 0:
            raise ValueError("the early-message buffer's limits are counts, ≥ 0")
        self.max_messages = max_messages
        self.max_bytes = max_bytes
        self._held: OrderedDict[int, tuple[str, Sample, int]] = OrderedDict()  # seq → (run id, message, bytes)
        self._by_run: dict[str, deque[int]] = {}  # run id → its seqs, oldest first
        self._seq = 0
        self._bytes = 0
        self.dropped_messages = 0
        self.dropped_bytes = 0

    def add(self, run_id: str, sample: Sample) -> None:
        """Hold ``sample`` for ``run_id``, dropping the oldest held messages to make room (a message
        larger than the whole byte limit is dropped itself)."""
        size = len(sample.payload) + len(sample.topic)
        if size > self.max_bytes or self.max_messages == 0:
            self._count_drop(size)
            return
        while self._held and (len(self._held) >= self.max_messages or self._bytes + size > self.max_bytes):
            self._drop_oldest()
        self._seq += 1
        self._held[self._seq] = (run_id, sample, size)
        self._by_run.setdefault(run_id, deque()).append(self._seq)
        self._bytes += size

    def take(self, run_id: str) -> list[Sample]:
        """Every message held for ``run_id``, in arrival order; they are no longer held."""
        out = []
        for seq in self._by_run.pop(run_id, ()):
            _, sample, size = self._held.pop(seq)
            self._bytes -= size
            out.append(sample)
        return out

    def _drop_oldest(self) -> None:
        _, (run_id, _, size) = self._held.popitem(last=False)
        seqs = self._by_run[run_id]
        seqs.popleft()  # a run's seqs are in arrival order: its oldest is the oldest held
        if not seqs:
            del self._by_run[run_id]
        self._bytes -= size
        self._count_drop(size)

    def _count_drop(self, size: int) -> None:
        self.dropped_messages += 1
        self.dropped_bytes += size

    def stats(self) -> EarlyStats:
        return EarlyStats(len(self._held), self._bytes, len(self._by_run), self.dropped_messages, self.dropped_bytes)
