"""In-flight referencing of the stand's calibrations.

The calibrations are measured on the test stand, where the torso is fixed. In free flight
the body rocks with every stroke, which changes the wing loading — little in the cycle mean
(≈ 1 %) but a lot in how it splits between the half-strokes: the backward half-stroke draws
noticeably more than on the stand, as much as a strike would. So before it senses anything,
the robot hovers once out of ground effect and away from walls (the mission's REFERENCE
hold) and measures, per wing, its cycle-mean current against the stand's far-field value at
the same drive amplitude, and each half-stroke's mean against the stand's free half-stroke
current scaled to far field — both on bias-corrected statistics, as the detectors see them.
From then on every wingbeat's statistics are rescaled by these ratios before the detectors
see them: the stand's thresholds then apply to the flying robot.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from flapnav.flight.calibration import GroundCalibration, WallBounds
from flapnav.flight.wingbeat import HalfStroke, Wing, WingbeatStats

FIT_CLEARANCE_CHORDS = 3.3  # where the wall calibration's free currents were measured


class FlightReference:
    """Accumulates the reference hold's wingbeats; then corrects wingbeat statistics."""

    def __init__(self, ground: GroundCalibration, bounds: WallBounds) -> None:
        self.ground = ground
        self.bounds = bounds
        self._far = max(ground.clearances_chords)
        # per wing: Σ flight cycle mean, Σ stand far-field; per wing and half: Σ flight half
        # mean, Σ stand half mean (stand share × stand far-field)
        self._sums = np.zeros((2, 2))
        self._half_sums = np.zeros((2, 2, 2))
        self.wingbeats = 0
        self.cycle_scale = np.ones(2)
        self.half_scale = np.ones((2, 2))

    def add(self, stats: WingbeatStats) -> None:
        """One wingbeat of the reference hold."""
        for w, wing in enumerate(Wing):
            s = stats.wing(wing)
            far = self.ground.current_at_a(wing, s.amplitude_v, self._far)
            self._sums[w] += (s.mean_current_a, far)
            # the wall calibration's free half-stroke currents were measured at 3.3 c̄:
            # scaled to far field like the cycle mean
            at_fit = self.ground.current_at_a(wing, s.amplitude_v, FIT_CLEARANCE_CHORDS)
            for h, half in enumerate(HalfStroke):
                free = self.bounds.half(wing, half).free_at_a(s.amplitude_v)
                self._half_sums[w, h] += (s.half(half).mean_current_a, free * far / at_fit)
        self.wingbeats += 1
        self.cycle_scale = self._sums[:, 0] / self._sums[:, 1]
        self.half_scale = self._half_sums[:, :, 0] / self._half_sums[:, :, 1]

    def correct(self, stats: WingbeatStats) -> WingbeatStats:
        """The wingbeat as the stand would have measured it."""
        wings = []
        for w, wing in enumerate(Wing):
            s = stats.wing(wing)
            halves = {}
            for h, half in enumerate(HalfStroke):
                part = s.half(half)
                k = self.half_scale[w, h]
                halves[half] = replace(
                    part,
                    mean_current_a=part.mean_current_a / k,
                    peak_current_a=part.peak_current_a / k,
                )
            wings.append(
                replace(
                    s,
                    mean_current_a=s.mean_current_a / self.cycle_scale[w],
                    forward=halves[HalfStroke.FORWARD],
                    backward=halves[HalfStroke.BACKWARD],
                )
            )
        return replace(stats, left=wings[0], right=wings[1])
