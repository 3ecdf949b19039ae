"""A notice on a terminal while numba compiles on a first run (its results are cached on disk afterwards)."""

from __future__ import annotations

import contextlib
import sys
import threading

__all__ = ["compiling_notice"]


@contextlib.contextmanager
def compiling_notice(what: str, after: float = 2.0):
    """Say on stderr, if it is a terminal, that `what` is being compiled when the block takes over `after` s."""

    def say() -> None:
        if sys.stderr.isatty():
            print(f"compiling {what} (first run only; cached afterwards)...", file=sys.stderr, flush=True)

    notice = threading.Timer(after, say)
    notice.daemon = True
    notice.start()
    try:
        yield
    finally:
        notice.cancel()
