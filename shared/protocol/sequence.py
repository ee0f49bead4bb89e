"""What a barrier may count of one tick's V2X messages: each sender's messages in sequence.

A vehicle numbers the messages it sends in a tick 0, 1, 2, ... (``V2X.seq``), and a frame says how
many its process sent. A receiver waiting for that many counts a message only once every earlier
one of the same sender and tick is in: all of them are, once everything has arrived, so honest
runs count exactly as before; but a message nobody reported (a forged one, with a sequence number
far beyond any real one) can never stand in for a real message still on its way.
"""

from __future__ import annotations


class InSequence:
    """The distinct (sender, seq) pairs of one tick, and how many of them are in sequence."""

    __slots__ = ("count", "_have", "_next")

    def __init__(self) -> None:
        self.count = 0  # messages whose sender's earlier sequence numbers are all in
        self._have: set[tuple[int, int]] = set()
        self._next: dict[int, int] = {}  # sender -> its first sequence number not yet in

    def __len__(self) -> int:
        return len(self._have)

    def __contains__(self, key: tuple[int, int]) -> bool:
        return key in self._have

    def add(self, sender: int, seq: int) -> bool:
        """Note a message; False if it was already in."""
        key = (sender, seq)
        if key in self._have:
            return False
        self._have.add(key)
        n = self._next.get(sender, 0)
        if seq == n:
            while (sender, n) in self._have:
                n += 1
            self.count += n - self._next.get(sender, 0)
            self._next[sender] = n
        return True
