"""Progress of a benchmark on stderr: a live line on a terminal, a plain line now and then otherwise."""

from __future__ import annotations

import sys
import time
from collections import Counter

from rearrange.bench.store import Status

__all__ = ["Display"]


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    if seconds >= 3600:
        return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"
    if seconds >= 60:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds}s"


class Display:
    """Counts finished runs and shows runs done/total, solved, crashes, kills and the ETA."""

    def __init__(self, stream=None, quiet: bool = False, interval: float = 15.0):
        self.stream = sys.stderr if stream is None else stream
        self.quiet = quiet
        self.live = not quiet and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.interval = interval
        self.total = self.stored = self.new = 0
        self.counts: Counter = Counter()
        self.t0 = time.monotonic()
        self._last = 0.0
        self._dirty = False

    def start(self, total: int, stored: int) -> None:
        """A benchmark of `total` runs of which `stored` are already in the database."""
        self.total, self.stored = total, stored
        self.t0 = self._last = time.monotonic()
        if not self.quiet and not self.live:
            print(
                f"bench: {total} runs, {stored} already stored, {total - stored} to run", file=self.stream, flush=True
            )

    def done(self, outcome: dict) -> None:
        """One run finished."""
        self.new += 1
        self.counts[Status(outcome["status"]).name] += 1
        if outcome.get("killed"):
            self.counts["killed"] += 1
        self._dirty = True
        self.tick()

    def line(self) -> str:
        finished = self.stored + self.new
        remaining = self.total - finished
        elapsed = time.monotonic() - self.t0
        eta = (
            f"ETA {_duration(elapsed / self.new * remaining)}"
            if self.new and remaining
            else ("done" if not remaining else "ETA ?")
        )
        c = self.counts
        failed = f" | failed verification {c['ABORT']}" if c["ABORT"] else ""
        return (
            f"{finished}/{self.total} runs | solved {c['EXACT_SOLUTION']} | unsolved {c['TIMEOUT'] - c['killed']}"
            f" | killed {c['killed']} | crashed {c['CRASH']}{failed} | {_duration(elapsed)} | {eta}"
        )

    def tick(self) -> None:
        """Refresh the display if it is due."""
        if self.quiet:
            return
        now = time.monotonic()
        if self.live:
            if now - self._last >= 0.5 or self._dirty:
                print(f"\r\033[K{self.line()}", end="", file=self.stream, flush=True)
                self._last, self._dirty = now, False
        elif self._dirty and now - self._last >= self.interval:
            print(f"bench: {self.line()}", file=self.stream, flush=True)
            self._last, self._dirty = now, False

    def finish(self) -> None:
        """End the display (the live line is left showing the final counts)."""
        if self.quiet:
            return
        if self.live:
            print(f"\r\033[K{self.line()}", file=self.stream, flush=True)
        elif self._dirty:
            print(f"bench: {self.line()}", file=self.stream, flush=True)
