"""Stopping a command on a signal: SIGINT, SIGTERM and SIGHUP all end it the same way.

While :class:`StopSignals` is active, the first of these signals raises :class:`Stop` (a
``KeyboardInterrupt``, so every ``except KeyboardInterrupt`` that completes a run folder
handles it); later signals are only recorded, so the unfinished piece is still written out
completely. The command then exits with ``128 + signal number`` (130, 143, 129).
"""

from __future__ import annotations

import signal
import threading
from types import FrameType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Stop(KeyboardInterrupt):
    """A stop signal arrived; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def exit_code(signum: int) -> int:
    """The shell's exit status of a command ended by signal ``signum``."""
    return 128 + int(signum)


class StopSignals:
    """Context manager: turn stop signals into one :class:`Stop` (see the module docstring).

    Outside the main thread it does nothing (Python delivers signals to the main thread only).
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, object] = {}

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is None:
            self.signum = signum
            raise Stop(signum)

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for sig in STOP_SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()

    @property
    def exit_code(self) -> int | None:
        """128 + the signal that stopped the command, or None if none did."""
        return None if self.signum is None else exit_code(self.signum)
