"""Streaming wingbeat statistics of the two motor currents (flight software).

Fed one sample at a time (about 2 kHz, uniform or not, at least ~1 kHz), as the robot's
microcontroller sees them or a recording holds them. Each current is low-passed at 200 Hz
(causal, redesigned for each sample interval). Each wing's wingbeat runs from an upward zero
crossing of its drive voltage minus its bias (the forward sweep's start) to the next, so
the boundaries follow the waveform actually driven, not a clock; the half-stroke and cycle
means are integrals between the interpolated crossings.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from functools import lru_cache

import numba
import numpy as np
from scipy import signal

from flapnav.flight.perception_params import WingbeatParams
from flapnav.frames import SensorFrame

# designs never use a rate below 2.5 × the cutoff: the cutoff stays clear of the design's Nyquist
MIN_DESIGN_RATE_FACTOR = 2.5


class Wing(enum.Enum):
    """Which wing (and motor)."""

    LEFT = "left"
    RIGHT = "right"


class HalfStroke(enum.Enum):
    """Half-strokes named by sweep direction: forward = toward the head."""

    FORWARD = "forward"
    BACKWARD = "backward"


PAIRS = tuple((wing, half) for wing in Wing for half in HalfStroke)  # per wing, per half-stroke


@dataclass(frozen=True, slots=True)
class HalfStrokeStats:
    """One half-stroke of one wing: filtered current mean and peak, A; its duration, s."""

    mean_current_a: float
    peak_current_a: float
    duration_s: float


@dataclass(frozen=True, slots=True)
class WingStats:
    """One wing over one wingbeat (from its forward-sweep start to the next)."""

    t_start_s: float
    t_end_s: float
    mean_current_a: float  # cycle mean of the filtered current
    forward: HalfStrokeStats
    backward: HalfStrokeStats
    amplitude_v: float  # drive amplitude, sqrt(2)·rms of (voltage − bias)
    bias_v: float  # mean drive voltage over the wingbeat

    def half(self, half: HalfStroke) -> HalfStrokeStats:
        return self.forward if half is HalfStroke.FORWARD else self.backward

    @property
    def period_s(self) -> float:
        return self.t_end_s - self.t_start_s


@dataclass(frozen=True, slots=True)
class WingbeatStats:
    """Both wings over one completed wingbeat; ``t_s`` is when it was complete."""

    index: int
    t_s: float
    left: WingStats
    right: WingStats

    def wing(self, wing: Wing) -> WingStats:
        return self.left if wing is Wing.LEFT else self.right

    @property
    def amplitude_v(self) -> float:
        """The wingbeat's mean drive amplitude over both wings (V_s), V."""
        return 0.5 * (self.left.amplitude_v + self.right.amplitude_v)

    @property
    def t_start_s(self) -> float:
        return min(self.left.t_start_s, self.right.t_start_s)

    @property
    def period_s(self) -> float:
        return 0.5 * (self.left.period_s + self.right.period_s)


@lru_cache(maxsize=4096)
def low_pass_sections(rate_hz: int, cutoff_hz: float, order: int) -> tuple[tuple[float, ...], ...]:
    """Butterworth low-pass second-order sections for a sample rate, as (b0, b1, b2, a1, a2)."""
    design_rate = max(float(rate_hz), MIN_DESIGN_RATE_FACTOR * cutoff_hz)
    sos = signal.butter(order, cutoff_hz, btype="low", fs=design_rate, output="sos")
    return tuple(tuple(float(c / s[3]) for c in (s[0], s[1], s[2], s[4], s[5])) for s in sos)


class LowPass:
    """Causal Butterworth low-pass, one sample at a time (direct form I per section: its
    state is past inputs and outputs, so it stays valid when the coefficients change)."""

    __slots__ = ("_cutoff_hz", "_order", "_rate_hz", "_sections", "_state")

    def __init__(self, cutoff_hz: float, order: int) -> None:
        if order < 1:
            raise ValueError(f"filter order must be at least 1, not {order}")
        self._cutoff_hz = float(cutoff_hz)
        self._order = int(order)
        self._rate_hz = 0
        self._sections = np.zeros((0, 5))
        self._state = low_pass_state(order)

    def sections(self, dt_s: float) -> np.ndarray:
        """The sections for samples ``dt_s`` apart, (b0, b1, b2, a1, a2) per row."""
        rate = round(1.0 / dt_s)
        if rate != self._rate_hz:
            self._rate_hz = rate
            self._sections = np.array(low_pass_sections(rate, self._cutoff_hz, self._order))
        return self._sections

    def step(self, x: float, dt_s: float) -> float:
        """Filter one sample ``x`` taken ``dt_s`` after the previous one (first: pass through)."""
        return _low_pass(float(x), self.sections(dt_s), self._state)


def low_pass_state(order: int) -> np.ndarray:
    """A fresh state for :func:`_low_pass`: the started flag and four values per section."""
    return np.zeros(1 + 4 * ((order + 1) // 2))


@numba.njit(cache=True)
def _low_pass(x: float, sections: np.ndarray, state: np.ndarray) -> float:
    """One sample through the sections; ``state``: a started flag, then per section the
    last two inputs and outputs (the first sample starts them at rest on its value)."""
    if state[0] == 0.0:
        state[0] = 1.0
        state[1:] = x
        return x
    for k in range(sections.shape[0]):
        b0, b1, b2, a1, a2 = sections[k]
        j = 1 + 4 * k
        x1, x2, y1, y2 = state[j], state[j + 1], state[j + 2], state[j + 3]
        y = b0 * x + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2
        state[j], state[j + 1], state[j + 2], state[j + 3] = x, x1, y, y1
        x = y
    return x


# one wing's phase detection and accumulation state (_wing_sample): running extremes of the
# drive, the levels of the last wingbeat, the running integrals ∫i dt (trapezoid rule), ∫v dt
# and ∫v² dt (each voltage sample held over the interval ending at it, as the driver holds a
# command), the previous sample, and snapshots (t, ∫i dt, ∫v dt, ∫v² dt) at the last zero
# crossing each way and at the half-strokes' starts (t NaN: none yet), then the peaks
_RUN_MAX, _RUN_MIN, _BIAS, _AMPLITUDE, _HALF = 0, 1, 2, 3, 4
_CUM, _T_PREV, _D_PREV, _I_PREV = 5, 8, 9, 10
_ZERO_UP, _ZERO_DOWN, _START, _DOWN = 11, 15, 19, 23
_PEAKS = 27  # forward, backward
_HYSTERESIS, _MIN_AMPLITUDE, _MIN_PERIOD, _MAX_PERIOD = 29, 30, 31, 32
_WING_STATE = 33
# a closed cycle's statistics (_wing_sample's ``out``), WingStats' fields in order
_STATS = 11


def _wing_stats(out: np.ndarray) -> WingStats:
    t0, t1, mean_i, f_mean, f_peak, f_s, b_mean, b_peak, b_s, amplitude, bias = out.tolist()
    forward, backward = HalfStrokeStats(f_mean, f_peak, f_s), HalfStrokeStats(b_mean, b_peak, b_s)
    return WingStats(t0, t1, mean_i, forward, backward, amplitude, bias)


def _wing_state(params: WingbeatParams) -> np.ndarray:
    state = np.full(_WING_STATE, math.nan)
    state[_RUN_MAX], state[_RUN_MIN], state[_AMPLITUDE], state[_HALF] = -math.inf, math.inf, 0, 0
    state[_CUM : _CUM + 3] = 0.0
    state[_PEAKS : _PEAKS + 2] = -math.inf
    state[_HYSTERESIS], state[_MIN_AMPLITUDE] = params.hysteresis_fraction, params.min_amplitude_v
    state[_MIN_PERIOD], state[_MAX_PERIOD] = params.min_period_s, params.max_period_s
    return state


@numba.njit(cache=True)
def _wing_sample(
    s: np.ndarray, t_s: float, dt_s: float, v: float, i_filtered: float, out: np.ndarray
) -> bool:
    """One sample of one wing's drive ``v`` and filtered current; True when it closed a
    wingbeat whose statistics (``_STATS`` of them) are now in ``out``."""
    if v > s[_RUN_MAX]:
        s[_RUN_MAX] = v
    if v < s[_RUN_MIN]:
        s[_RUN_MIN] = v
    ci, cv, cv2 = s[_CUM], s[_CUM + 1], s[_CUM + 2]
    i0 = s[_I_PREV] if s[_I_PREV] == s[_I_PREV] else i_filtered
    if s[_BIAS] == s[_BIAS]:
        bias, amplitude = s[_BIAS], s[_AMPLITUDE]
    else:  # before the first full wingbeat: the midrange of what was seen
        bias = 0.5 * (s[_RUN_MAX] + s[_RUN_MIN])
        amplitude = 0.5 * (s[_RUN_MAX] - s[_RUN_MIN])
    hysteresis = max(s[_HYSTERESIS] * amplitude, 1e-6)
    d = v - bias
    d_prev = s[_D_PREV]
    if d_prev == d_prev and (d_prev <= 0.0) != (d <= 0.0):
        t0 = s[_T_PREV]
        t_zero = t0 + (t_s - t0) * d_prev / (d_prev - d)
        h = t_zero - t0
        i_part = h * (i0 + 0.5 * (i_filtered - i0) * h / dt_s)
        k = _ZERO_UP if d > 0.0 else _ZERO_DOWN
        s[k], s[k + 1], s[k + 2], s[k + 3] = t_zero, ci + i_part, cv + v * h, cv2 + v * v * h
    s[_CUM] = ci + 0.5 * (i0 + i_filtered) * dt_s
    s[_CUM + 1] = cv + v * dt_s
    s[_CUM + 2] = cv2 + v * v * dt_s
    s[_T_PREV], s[_D_PREV], s[_I_PREV] = t_s, d, i_filtered
    done = False
    half = s[_HALF]
    if half <= 0.0 and d > hysteresis:
        end = _snapshot(s, _ZERO_UP, t_s)
        if half < 0.0:
            done = _close_cycle(s, end, out)
        s[_START : _START + 4] = end
        s[_DOWN] = math.nan
        s[_HALF] = 1.0
        s[_PEAKS], s[_PEAKS + 1] = -math.inf, -math.inf
    elif half >= 0.0 and d < -hysteresis:
        s[_DOWN : _DOWN + 4] = _snapshot(s, _ZERO_DOWN, t_s)
        s[_HALF] = -1.0
    if s[_HALF] != 0.0:
        k = _PEAKS if s[_HALF] > 0.0 else _PEAKS + 1
        if i_filtered > s[k]:
            s[k] = i_filtered
    return done


@numba.njit(cache=True)
def _snapshot(s: np.ndarray, crossing: int, t_s: float) -> np.ndarray:
    """A half-stroke's start: the zero crossing's snapshot at ``crossing``, or without one
    (t NaN) the running integrals now."""
    if s[crossing] == s[crossing]:
        return s[crossing : crossing + 4].copy()
    snap = np.empty(4)
    snap[0] = t_s
    snap[1:] = s[_CUM : _CUM + 3]
    return snap


@numba.njit(cache=True)
def _close_cycle(s: np.ndarray, end: np.ndarray, out: np.ndarray) -> bool:
    """Close the wingbeat at the snapshot ``end`` (t, ∫i, ∫v, ∫v²): its statistics into
    ``out`` (False: no complete wingbeat, or one outside the period and amplitude bounds).
    The drive's levels are updated either way."""
    e_t, e_i, e_v, e_v2 = end[0], end[1], end[2], end[3]
    t0, t_down = s[_START], s[_DOWN]
    if t0 != t0 or t_down != t_down:
        return False
    period = e_t - t0
    t_fwd = t_down - t0
    t_bwd = e_t - t_down
    if not (period > 0.0 and t_fwd > 0.0 and t_bwd > 0.0):
        return False
    mean_v = (e_v - s[_START + 2]) / period
    var_v = max((e_v2 - s[_START + 3]) / period - mean_v * mean_v, 0.0)
    amplitude = math.sqrt(2.0 * var_v)
    s[_BIAS], s[_AMPLITUDE] = mean_v, amplitude
    if not (s[_MIN_PERIOD] <= period <= s[_MAX_PERIOD]) or amplitude < s[_MIN_AMPLITUDE]:
        return False
    out[0], out[1], out[2] = t0, e_t, (e_i - s[_START + 1]) / period
    out[3], out[4], out[5] = (s[_DOWN + 1] - s[_START + 1]) / t_fwd, s[_PEAKS], t_fwd
    out[6], out[7], out[8] = (e_i - s[_DOWN + 1]) / t_bwd, s[_PEAKS + 1], t_bwd
    out[9], out[10] = amplitude, mean_v
    return True


@numba.njit(cache=True)
def _track_sample(
    t_s: float,
    dt_s: float,
    samples: np.ndarray,
    sections: np.ndarray,
    filters: np.ndarray,
    wings: np.ndarray,
    out: np.ndarray,
) -> int:
    """One sample (``samples``: left and right drive, left and right current) through both
    wings' filters and cycles; bit 0 (left) and bit 1 (right) set where a wingbeat closed
    (its statistics in ``out``'s row); the filtered currents are left in ``samples[2:4]``."""
    closed = 0
    for side in range(2):
        i_filtered = _low_pass(samples[2 + side], sections, filters[side])
        samples[2 + side] = i_filtered
        if _wing_sample(wings[side], t_s, dt_s, samples[side], i_filtered, out[side]):
            closed |= 1 << side
    return closed


class WingbeatTracker:
    """Per-wingbeat current statistics from a stream of samples.

    Use :meth:`update` (or :meth:`update_frame`) once per sample; it returns a
    :class:`WingbeatStats` on the sample that completes a wingbeat (both wings closed a
    cycle), else ``None``. Crossings need a hysteresis of ``params.hysteresis_fraction`` of
    the amplitude; cycles outside [``min_period_s``, ``max_period_s``] (a stopped motor, a
    glitch) are dropped (:class:`~flapnav.flight.perception_params.WingbeatParams`).
    :attr:`filtered_current_a` holds the latest low-passed currents.
    """

    def __init__(self, params: WingbeatParams | None = None) -> None:
        p = params or WingbeatParams()
        self._filter = LowPass(p.cutoff_hz, p.filter_order)  # the design, per sample rate
        self._filters = np.stack([low_pass_state(p.filter_order)] * 2)
        self._wings = np.stack([_wing_state(p), _wing_state(p)])
        self._samples = np.zeros(4)
        self._out = np.zeros((2, _STATS))
        self._pending: tuple[list[WingStats], list[WingStats]] = ([], [])
        self._t_prev_s: float | None = None
        self._count = 0
        self.filtered_current_a = (math.nan, math.nan)

    @property
    def wingbeats(self) -> int:
        """Wingbeats completed so far."""
        return self._count

    def update(
        self,
        t_s: float,
        voltage_left_v: float,
        voltage_right_v: float,
        current_left_a: float,
        current_right_a: float,
    ) -> WingbeatStats | None:
        """Take one sample; the wingbeat it completes, if any."""
        t_s = float(t_s)
        if self._t_prev_s is None:
            dt = 0.0
        else:
            dt = t_s - self._t_prev_s
            if not dt > 0.0:
                raise ValueError(f"sample times must increase: {t_s} after {self._t_prev_s}")
        self._t_prev_s = t_s
        samples = self._samples
        samples[0], samples[1] = voltage_left_v, voltage_right_v
        samples[2], samples[3] = current_left_a, current_right_a
        sections = self._filter.sections(dt if dt > 0.0 else 1.0)
        closed = _track_sample(t_s, dt, samples, sections, self._filters, self._wings, self._out)
        self.filtered_current_a = (float(samples[2]), float(samples[3]))
        lefts, rights = self._pending
        if closed:
            for side in range(2):
                if closed >> side & 1:
                    self._pending[side].append(_wing_stats(self._out[side]))
        elif not (lefts and rights):
            return None  # nothing new to pair (the queues were trimmed when they last were)
        return self._pair(t_s)

    def update_frame(self, frame: SensorFrame) -> WingbeatStats | None:
        return self.update(
            frame.t_s,
            frame.voltage_left_v,
            frame.voltage_right_v,
            frame.current_left_a,
            frame.current_right_a,
        )

    def _pair(self, t_s: float) -> WingbeatStats | None:
        lefts, rights = self._pending
        if not (lefts and rights):
            for queue in self._pending:  # one wing stopped: forget its partner's old cycles
                while len(queue) > 2:
                    queue.pop(0)
            return None
        left, right = lefts[0], rights[0]
        gap = left.t_start_s - right.t_start_s
        half_period = 0.5 * min(left.period_s, right.period_s)
        if gap > half_period:  # right's cycle has no left partner
            rights.pop(0)
            return self._pair(t_s)
        if gap < -half_period:
            lefts.pop(0)
            return self._pair(t_s)
        lefts.pop(0)
        rights.pop(0)
        stats = WingbeatStats(self._count, t_s, left, right)
        self._count += 1
        return stats
