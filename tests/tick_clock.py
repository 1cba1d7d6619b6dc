"""A clock for deadline tests: every reading is one "second" later, so a deadline passes at an
exact, countable check instead of after some wall time."""

from __future__ import annotations

import threading
import time


class TickClock:
    """``time.monotonic`` that advances by 1 at each reading of the thread that made it.

    Other threads (the session client's event loop, say) keep reading the real clock.
    """

    def __init__(self) -> None:
        self.now = 0.0
        self._thread = threading.get_ident()
        self._real = time.monotonic

    def __call__(self) -> float:
        if threading.get_ident() != self._thread:
            return self._real()
        self.now += 1.0
        return self.now
