"""Streaming (sample-by-sample, causal) filters designed with scipy.signal.

The robot's body rocks at the wingbeat frequency and its harmonics (the wings' drag acts
above the centre of mass), so its gyro and attitude carry a large periodic component that
the controller must not chase: a notch at the wingbeat frequency and a low-pass remove it.
"""

from __future__ import annotations

import numba
import numpy as np
from scipy import signal


@numba.njit(cache=True)
def _cascade_step(sos: np.ndarray, state: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """One sample through the sections (direct form II transposed), all channels."""
    for c in range(x.shape[0]):
        value = x[c]
        for k in range(sos.shape[0]):
            y = sos[k, 0] * value + state[k, 0, c]
            state[k, 0, c] = sos[k, 1] * value - sos[k, 4] * y + state[k, 1, c]
            state[k, 1, c] = sos[k, 2] * value - sos[k, 5] * y
            value = y
        out[c] = value


class Biquads:
    """A cascade of second-order sections over ``width`` parallel channels (direct form II
    transposed), stepped one sample at a time with its own state."""

    def __init__(self, sos: np.ndarray, width: int) -> None:
        self._sos = np.asarray(sos, dtype=float)
        self._state = np.zeros((len(self._sos), 2, width))
        self._primed = False

    def reset(self, value: np.ndarray) -> None:
        """Start in steady state at ``value`` (no start-up transient)."""
        x = np.asarray(value, dtype=float)
        for k, (b0, b1, b2, _a0, a1, a2) in enumerate(self._sos):
            gain = (b0 + b1 + b2) / (1.0 + a1 + a2)
            y = gain * x
            self._state[k, 1] = b2 * x - a2 * y
            self._state[k, 0] = b1 * x - a1 * y + self._state[k, 1]
            x = y
        self._primed = True

    @property
    def sos(self) -> np.ndarray:
        return self._sos

    @property
    def state(self) -> np.ndarray:
        """The live filter state (sections × 2 × channels), for compiled callers."""
        return self._state

    def prime(self, value: np.ndarray) -> None:
        """Reset to steady state at ``value`` unless already running."""
        if not self._primed:
            self.reset(value)

    def step(self, x: np.ndarray) -> np.ndarray:
        """Filter one sample of every channel; returns a new array."""
        x = np.asarray(x, dtype=float)
        if not self._primed:
            self.reset(x)
        out = np.empty(x.shape[0])
        _cascade_step(self._sos, self._state, x, out)
        return out


def wingbeat_rejection(
    flap_hz: float, rate_hz: float, width: int, lowpass_hz: float, quality: float = 1.5
) -> Biquads:
    """Notches at the wingbeat frequency and its second harmonic, then a low-pass."""
    sections = []
    for harmonic in (1, 2):
        b, a = signal.iirnotch(harmonic * flap_hz, quality, fs=rate_hz)
        sections.append(signal.tf2sos(b, a))
    sections.append(signal.butter(2, lowpass_hz, fs=rate_hz, output="sos"))
    return Biquads(np.vstack(sections), width)
