"""One signal policy for every command, from start to exit.

``rnc`` installs it first (:func:`handled`) and runs the whole command :func:`deferred`:
SIGINT and SIGTERM are then only recorded (:data:`pending`), and the long loops poll for
them (:func:`poll`: the simulation and batch loops, the sweep's wait for workers, the
replay's frames), which raise KeyboardInterrupt, or :class:`Terminated` for SIGTERM, and
so stop where a partial result can still be written. Anything else (identification,
summaries, saving results, figures) finishes first: a signal there is raised when the
command's work is written, so nothing finished or half-written is lost, and a library that
swallows exceptions (trimesh catches BaseException in an optional import) cannot swallow
the signal. Outside :func:`deferred` a signal raises at once, as Python's default does.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator
from types import FrameType


class Terminated(KeyboardInterrupt):
    """Raised in the main thread when the process receives SIGTERM."""


#: The signal received and not yet acted on (None: none).
pending: int | None = None
_depth = 0


def _raise(signum: int) -> None:
    global pending
    pending = None
    if signum == signal.SIGTERM:
        raise Terminated("SIGTERM")
    raise KeyboardInterrupt("Ctrl-C")


def _handler(signum: int, frame: FrameType | None) -> None:
    global pending
    pending = signum
    if _depth == 0:
        _raise(signum)


@contextlib.contextmanager
def handled() -> Iterator[None]:
    """SIGINT and SIGTERM raise (or are held in :func:`deferred`) within the block."""
    try:
        previous = {s: signal.signal(s, _handler) for s in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM until the block ends, then raise the one received."""
    global _depth
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
    if _depth == 0:
        check()


def check() -> None:
    """Raise a held signal, unless inside :func:`deferred`."""
    if pending is not None and _depth == 0:
        _raise(pending)


def poll() -> None:
    """Raise a held signal now, even inside :func:`deferred`: a loop's stopping point."""
    if pending is not None:
        _raise(pending)


def exit_status(error: BaseException | str | None) -> int:
    """The shell's convention: 128 + the signal number (143 SIGTERM, 130 SIGINT)."""
    terminated = isinstance(error, Terminated) or (
        isinstance(error, str) and "SIGTERM" in error)
    return 128 + (signal.SIGTERM if terminated else signal.SIGINT)
