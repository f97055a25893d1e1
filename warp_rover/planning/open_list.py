"""The search's open list: a binary heap of node expansions and, with lazy evaluation,
candidate edges waiting for their rollout."""

from __future__ import annotations

import heapq
from typing import NamedTuple

__all__ = ["CANDIDATE", "NODE", "OpenEntry", "OpenList"]

NODE = 0
"""An entry that expands node ``ref`` in ``direction``."""
CANDIDATE = 1
"""An entry that simulates candidate ``ref`` (lazy evaluation)."""


class OpenEntry(NamedTuple):
    """An open entry; the heap orders by (f, tie), and tie is unique.

    Attributes:
        f: priority [s].
        tie: push order, for equal priorities.
        kind: ``NODE`` or ``CANDIDATE``.
        ref: the node id or the candidate's index in the search's list.
        direction: successors to expand: 1 forward, -1 reverse (``NODE``).
    """

    f: float
    tie: int
    kind: int
    ref: int
    direction: int


class OpenList:
    """A binary heap of open entries. Each new entry takes the next tie number, so equal
    priorities pop in the order pushed; a re-prioritised entry keeps its number."""

    def __init__(self) -> None:
        self._heap: list[OpenEntry] = []
        self._tie = 0

    def __len__(self) -> int:
        return len(self._heap)

    def push(self, f: float, kind: int, ref: int, direction: int = 1) -> None:
        heapq.heappush(self._heap, OpenEntry(f, self._tie, kind, ref, direction))
        self._tie += 1

    def repush(self, entry: OpenEntry, f: float) -> None:
        heapq.heappush(self._heap, entry._replace(f=f))

    def pop(self) -> OpenEntry:
        return heapq.heappop(self._heap)

    def best_f(self) -> float:
        """The smallest priority on the list [s]; NaN when it is empty."""
        return self._heap[0].f if self._heap else float("nan")
