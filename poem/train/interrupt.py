"""Ctrl-C during training: stop after the current step, so that the last checkpoint is whole."""

from __future__ import annotations

import signal
import threading
from typing import Any


class StopOnInterrupt:
    """While a run trains, the first Ctrl-C (SIGINT) asks the loop to stop after the current
    step (so that the final checkpoint is of a whole step); a second one interrupts at once.
    Installed only in the main thread (elsewhere Ctrl-C keeps its default behaviour)."""

    def __init__(self) -> None:
        self.requested = False
        self._previous: Any = None
        self._installed = False
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
            self._installed = True

    def _handle(self, signum: int, frame: Any) -> None:
        # (nothing is printed here: a write to stderr from a signal handler can interrupt
        # another one and raise; the loop reports the stop)
        if self.requested:
            self.restore()
            raise KeyboardInterrupt
        self.requested = True

    def restore(self) -> None:
        """Put the previous SIGINT handler back."""
        if self._installed:
            # (a handler installed from C reads back as None: put Python's default back)
            previous = signal.default_int_handler if self._previous is None else self._previous
            signal.signal(signal.SIGINT, previous)
            self._installed = False
