"""Progress lines of a batch on a text stream: done, failed, the query that ended, ETA."""

from __future__ import annotations

import time
from typing import TextIO

__all__ = ["Progress"]


def _fmt_s(s: float) -> str:
    s = round(s)
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


class Progress:
    """Counts the queries of a batch as they end and prints a line for each.

    Args:
        stream: where the lines go; None: nowhere (the counts are still kept).
        total: queries in the batch.
        to_run: queries to plan (the others were resumed).
        resumed: queries resumed, counted as done from the start.
    """

    def __init__(self, stream: TextIO | None, total: int, to_run: int, resumed: int):
        self.stream, self.total, self.to_run = stream, total, to_run
        self.done = resumed
        self.new = 0
        self.failed = 0
        self.t0 = time.monotonic()

    def say(self, text: str) -> None:
        """Print one line, flushed."""
        if self.stream is not None:
            print(text, file=self.stream, flush=True)

    def record(self, row: dict) -> None:
        """Count a query that ended with summary row ``row`` and print its line; the ETA
        [h:mm:ss] assumes the queries left take as long as those planned so far."""
        self.done += 1
        self.new += 1
        self.failed += row["exit_code"] != 0
        if self.stream is None:
            return
        left = self.to_run - self.new
        eta = (time.monotonic() - self.t0) / self.new * left
        what = row["status"] if row["exit_code"] not in ("crashed", "timeout") else row["exit_code"]
        wall = f", {row['wall_s']:.1f} s" if row["wall_s"] is not None else ""
        self.say(
            f"batch: {self.done}/{self.total} done, {self.failed} failed | "
            f"{row['scene']}/{row['query']}: {what}{wall} | ETA {_fmt_s(eta)}"
        )
