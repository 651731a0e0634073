"""Wing drive waveforms: (V_s, δV, V_b, σ) → each motor's voltage (split-cycle cosine).

Per wingbeat of period T = 1/f, a wing with amplitude A, bias V_b and split fraction σ_w of
the period in its first half-cycle gets
    u(t) = A·cos(π·τ/(σ_w·T)) + V_b            for τ = t mod T < σ_w·T,
    u(t) = A·cos(π·(τ − T)/((1 − σ_w)·T)) + V_b otherwise,
which is continuous and peaks at τ = 0. The left wing takes A = V_s + δV and σ_w = 0.5 − σ,
the right A = V_s − δV and σ_w = 0.5 + σ: δV rolls, V_b pitches (shifts the stroke
mid-point), σ yaws (one wing sweeps faster one way than the other). Outputs are saturated at
the driver's limit. Positive voltage drives the stroke toward the head.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# Driver and command limits, V (the split σ: a fraction of the wingbeat): flappy's ranges.
AMPLITUDE_RANGE_V = (0.0, 18.0)
DIFFERENTIAL_RANGE_V = (-3.0, 3.0)
BIAS_RANGE_V = (-3.5, 3.5)
SPLIT_RANGE = (-0.15, 0.15)
DRIVER_LIMIT_V = 18.0


@dataclass(frozen=True, slots=True)
class WingKinematics:
    """The four wing-kinematics inputs of the flight controller."""

    amplitude_v: float  # V_s
    differential_v: float = 0.0  # δV (roll)
    bias_v: float = 0.0  # V_b (pitch)
    split: float = 0.0  # σ (yaw)

    def clipped(self) -> WingKinematics:
        """The inputs limited to what the driver accepts."""
        return WingKinematics(
            _clip(self.amplitude_v, AMPLITUDE_RANGE_V),
            _clip(self.differential_v, DIFFERENTIAL_RANGE_V),
            _clip(self.bias_v, BIAS_RANGE_V),
            _clip(self.split, SPLIT_RANGE),
        )


def _clip(value: float, bounds: tuple[float, float]) -> float:
    return min(max(value, bounds[0]), bounds[1])


def split_cosine(phase: float, amplitude_v: float, bias_v: float, first_fraction: float) -> float:
    """One wing's voltage at wingbeat ``phase`` in [0, 1) (see module docstring)."""
    if phase < first_fraction:
        value = amplitude_v * math.cos(math.pi * phase / first_fraction)
    else:
        value = amplitude_v * math.cos(math.pi * (phase - 1.0) / (1.0 - first_fraction))
    return min(max(value + bias_v, -DRIVER_LIMIT_V), DRIVER_LIMIT_V)


def wing_voltages(
    t_s: float, frequency_hz: float, kinematics: WingKinematics, clip: bool = True
) -> tuple[float, float]:
    """(left, right) drive voltages at time ``t_s``; inputs clipped to their ranges (pass
    ``clip=False`` for kinematics already clipped, as the controller's are)."""
    k = kinematics.clipped() if clip else kinematics
    phase = (t_s * frequency_hz) % 1.0
    left = split_cosine(phase, k.amplitude_v + k.differential_v, k.bias_v, 0.5 - k.split)
    right = split_cosine(phase, k.amplitude_v - k.differential_v, k.bias_v, 0.5 + k.split)
    return left, right
