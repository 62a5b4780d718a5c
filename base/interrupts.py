"""Interrupts (Ctrl+C, SIGTERM) as the CLI's signal handlers record them.

A signal handler raises ``KeyboardInterrupt`` in whatever Python code is running; inside a destructor, a weakref
callback or a C library's callback that exception is printed as "Exception ignored" and lost, and the
interrupted work carried on (``teach add`` then committed and exited 0). So the handler also counts the signal
here, and code about to make a change permanent (a teaching set's commit) checks :func:`since` and backs out.
"""

from __future__ import annotations

import signal

_count = 0
_last_signal = signal.SIGINT


def note(signum: int = signal.SIGINT) -> None:
    """Record an interrupt (called by the CLI's handlers before they raise ``KeyboardInterrupt``)."""
    global _count, _last_signal
    _count += 1
    _last_signal = signum


def count() -> int:
    """Interrupts seen so far in this process; compare with :func:`since` later."""
    return _count


def since(mark: int) -> bool:
    """Whether an interrupt arrived after ``count()`` returned ``mark``."""
    return _count != mark


def last_signal() -> int:
    """The number of the latest interrupting signal (SIGINT unless a SIGTERM came)."""
    return _last_signal
