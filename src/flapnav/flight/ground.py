"""Ground sensing from the cycle-averaged motor currents (flight software).

``GroundDetector(calibration).update(stats)`` judges one completed wingbeat. The smoothed
cycle-mean current over the calibrated 3.3 c̄ current at each wing's amplitude gives the
:class:`~flapnav.flight.events.ClearanceState` (above, in or below the band, confirmed over
a few wingbeats, each change a :class:`GroundEvent`); the inverted current-against-clearance
curve (:func:`invert_curve`) gives the continuous :attr:`GroundDetector.estimate`. The
reasons are in docs/model.md (Perception).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from flapnav.flight.calibration import GroundCalibration
from flapnav.flight.events import ClearanceEstimate, ClearanceState, GroundEvent
from flapnav.flight.perception_params import GroundParams
from flapnav.flight.wingbeat import Wing, WingbeatStats


@dataclass(frozen=True, slots=True)
class CurveReading:
    """What one current says on one calibrated current-vs-clearance curve (chords)."""

    clearance_chords: float | None  # on the branch above the minimum; None above the ceiling
    alternative_chords: float | None  # below the minimum, when the current matches there too
    minimum_chords: float
    ceiling_chords: float
    slope_a_per_chord: float  # of the branch at the reading (0 when none)


def invert_curve(
    clearances_chords: np.ndarray,
    currents_a: np.ndarray,
    current_a: float,
    ceiling_fraction: float,
) -> CurveReading:
    """Read ``current_a`` off a current-vs-clearance curve (clearances ascending).

    The branch above the minimum runs from the curve's lowest point (the drag minimum) up to
    the largest clearance; made non-decreasing (the measured far field scatters by a few
    tenths of a percent), it is inverted by linear interpolation. Below that minimum, the
    nearest clearance where the curve comes back up to ``current_a`` is the alternative. Above
    the ceiling, within ``ceiling_fraction`` of the minimum's drop below the far current, the
    curve is too flat to read.
    """
    h = np.asarray(clearances_chords, dtype=float)
    c = np.asarray(currents_a, dtype=float)
    c_far = float(c[-1])
    k = int(np.argmin(c))
    h_min, c_min = float(h[k]), float(c[k])
    up_h, up_c = h[k:], np.maximum.accumulate(c[k:])
    ceiling_a = c_far - ceiling_fraction * (c_far - c_min)
    keep = np.concatenate(([True], np.diff(up_c) > 0.0))
    up_h, up_c = up_h[keep], up_c[keep]
    if len(up_c) < 2:
        return CurveReading(None, None, h_min, h_min, 0.0)
    ceiling_chords = float(np.interp(ceiling_a, up_c, up_h))
    if current_a >= ceiling_a:
        return CurveReading(None, None, h_min, ceiling_chords, 0.0)
    if current_a <= c_min:
        return CurveReading(h_min, None, h_min, ceiling_chords, 0.0)
    upper = float(np.interp(current_a, up_c, up_h))
    j = int(np.clip(np.searchsorted(up_c, current_a), 1, len(up_c) - 1))
    slope = float((up_c[j] - up_c[j - 1]) / (up_h[j] - up_h[j - 1]))
    alternative = None
    for j in range(k - 1, -1, -1):
        if c[j] >= current_a:
            w = (current_a - c[j + 1]) / (c[j] - c[j + 1])
            alternative = float(h[j + 1] + w * (h[j] - h[j + 1]))
            break
    return CurveReading(upper, alternative, h_min, ceiling_chords, slope)


class GroundDetector:
    """Clearance state and estimate from the cycle-mean currents.

    Args:
        calibration: the ground calibration (default: the package's); its ``band_chords``
            (default 2.8-3.8 c̄) are the band's edges.
        params: the readings' smoothing, their confirmation, the current's scatter and the
            curve's ceiling (:class:`~flapnav.flight.perception_params.GroundParams`).
    """

    def __init__(
        self, calibration: GroundCalibration | None = None, *, params: GroundParams | None = None
    ) -> None:
        p = params or GroundParams()
        self.params = p
        self.calibration = calibration or GroundCalibration.default()
        self._window = (deque(maxlen=p.smoothing_wingbeats), deque(maxlen=p.smoothing_wingbeats))
        self._scatter = p.relative_scatter / math.sqrt(p.smoothing_wingbeats)
        self._candidate: ClearanceState | None = None
        self._candidate_count = 0
        self.state: ClearanceState | None = None
        self.estimate: ClearanceEstimate | None = None

    def band_edges(self, wing: Wing, voltage_v: float) -> tuple[float, float]:
        """(low, high) edges of the band for ``wing`` at ``voltage_v``, as currents over the
        3.3 c̄ threshold."""
        cal = self.calibration
        threshold = cal.threshold_a(wing, voltage_v)
        low, high = (cal.current_at_a(wing, voltage_v, b) for b in cal.band_chords)
        return low / threshold, high / threshold

    def update(self, stats: WingbeatStats, *, disturbed: bool = False) -> list[GroundEvent]:
        """Take one wingbeat; ``disturbed`` (a strike-like rise seen by the strike detector)
        keeps it out of the average."""
        if disturbed:
            return []
        for wing, window in zip(Wing, self._window, strict=True):
            w = stats.wing(wing)
            window.append((w.mean_current_a, w.amplitude_v))
        if len(self._window[0]) < self._window[0].maxlen:
            return []
        estimate = self._estimate(stats.t_s)
        self.estimate = estimate
        if estimate.state is self._candidate:
            self._candidate_count += 1
        else:
            self._candidate, self._candidate_count = estimate.state, 1
        confirmed = self._candidate_count >= self.params.confirm_wingbeats
        if confirmed and self._candidate is not self.state:
            previous, self.state = self.state, self._candidate
            return [GroundEvent(stats.t_s, self.state, previous, estimate, stats.index)]
        return []

    def _estimate(self, t_s: float) -> ClearanceEstimate:
        cal = self.calibration
        h = np.asarray(cal.clearances_chords)
        relative, lows, highs, readings, sigmas = [], [], [], [], []
        for wing, window in zip(Wing, self._window, strict=True):
            current = sum(i for i, _ in window) / len(window)
            voltage = sum(v for _, v in window) / len(window)
            relative.append(current / cal.threshold_a(wing, voltage))
            low, high = self.band_edges(wing, voltage)
            lows.append(low)
            highs.append(high)
            curve = cal.curve_a(wing, voltage)
            reading = invert_curve(h, curve, current, self.params.ceiling_fraction)
            readings.append(reading)
            slope = reading.slope_a_per_chord
            sigmas.append(self._scatter * current / slope if slope > 0.0 else math.inf)
        r = 0.5 * (relative[0] + relative[1])
        if r > 0.5 * (highs[0] + highs[1]):
            state = ClearanceState.TOO_HIGH
        elif r < 0.5 * (lows[0] + lows[1]):
            state = ClearanceState.TOO_LOW
        else:
            state = ClearanceState.IN_BAND
        left, right = (x.clearance_chords for x in readings)
        both = None if left is None or right is None else 0.5 * (left + right)
        alternatives = [x.alternative_chords for x in readings]
        alternative = None if None in alternatives else 0.5 * (alternatives[0] + alternatives[1])
        uncertainty = 0.5 * math.hypot(*sigmas) if both is not None else math.inf
        return ClearanceEstimate(
            t_s=t_s,
            state=state,
            clearance_chords=both,
            clearance_m=None if both is None else both * cal.chord_m,
            alternative_chords=alternative,
            uncertainty_chords=uncertainty,
            minimum_chords=0.5 * (readings[0].minimum_chords + readings[1].minimum_chords),
            ceiling_chords=0.5 * (readings[0].ceiling_chords + readings[1].ceiling_chords),
            relative_current=r,
            left_chords=left,
            right_chords=right,
        )
