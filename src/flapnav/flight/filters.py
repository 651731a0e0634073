"""Streaming (sample-by-sample, causal) filters designed with scipy.signal.

The robot's body rocks at the wingbeat frequency and its harmonics (the wings' drag acts
above the centre of mass), so its gyro and attitude carry a large periodic component that
the controller must not chase: a notch at the wingbeat frequency and a low-pass remove it.
"""

from __future__ import annotations

import numpy as np
from scipy import signal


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

    def step(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if not self._primed:
            self.reset(x)
        for k, (b0, b1, b2, _a0, a1, a2) in enumerate(self._sos):
            z = self._state[k]
            y = b0 * x + z[0]
            z[0] = b1 * x - a1 * y + z[1]
            z[1] = b2 * x - a2 * y
            x = y
        return x


def lowpass(cutoff_hz: float, rate_hz: float, width: int, order: int = 2) -> Biquads:
    """Butterworth low-pass."""
    return Biquads(signal.butter(order, cutoff_hz, fs=rate_hz, output="sos"), width)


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
