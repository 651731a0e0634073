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

    __slots__ = ("_cutoff_hz", "_order", "_state")

    def __init__(self, cutoff_hz: float, order: int) -> None:
        if order < 1:
            raise ValueError(f"filter order must be at least 1, not {order}")
        self._cutoff_hz = float(cutoff_hz)
        self._order = int(order)
        self._state: list[list[float]] | None = None

    def step(self, x: float, dt_s: float) -> float:
        """Filter one sample ``x`` taken ``dt_s`` after the previous one (first: pass through)."""
        sections = low_pass_sections(round(1.0 / dt_s), self._cutoff_hz, self._order)
        state = self._state
        if state is None:  # start at rest on the first value (no start-up transient)
            self._state = [[x, x, x, x] for _ in sections]
            return x
        for (b0, b1, b2, a1, a2), s in zip(sections, state, strict=True):
            x1, x2, y1, y2 = s
            y = b0 * x + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2
            s[0], s[1], s[2], s[3] = x, x1, y, y1
            x = y
        return x


class _WingCycle:
    """Phase detection and accumulation for one wing.

    Running integrals (∫i dt by the trapezoid rule; ∫v dt, ∫v² dt with each voltage sample
    held over the interval ending at it, as the driver holds a command) are snapshotted at
    the interpolated zero crossings, so half-stroke and cycle means are exact over the
    crossing-to-crossing intervals, not over whole samples.
    """

    __slots__ = (
        "_amplitude_v",
        "_bias_v",
        "_cum",
        "_d_prev",
        "_down",
        "_half",
        "_hysteresis",
        "_i_prev",
        "_max_period_s",
        "_min_amplitude_v",
        "_min_period_s",
        "_peaks",
        "_run_max_v",
        "_run_min_v",
        "_start",
        "_t_prev",
        "_zero_down",
        "_zero_up",
    )

    def __init__(
        self,
        hysteresis_fraction: float,
        min_amplitude_v: float,
        min_period_s: float,
        max_period_s: float,
    ) -> None:
        self._hysteresis = hysteresis_fraction
        self._min_amplitude_v = min_amplitude_v
        self._min_period_s = min_period_s
        self._max_period_s = max_period_s
        self._bias_v: float | None = None
        self._amplitude_v = 0.0
        self._run_max_v = -math.inf
        self._run_min_v = math.inf
        self._half = 0  # +1 forward, -1 backward, 0 not yet known
        self._cum = (0.0, 0.0, 0.0)  # ∫i dt, ∫v dt, ∫v² dt up to the last sample
        self._t_prev = math.nan
        self._d_prev = math.nan
        self._i_prev = math.nan
        # Snapshots (t, ∫i dt, ∫v dt, ∫v² dt) at zero crossings and half-stroke starts.
        self._zero_up: tuple[float, float, float, float] | None = None
        self._zero_down: tuple[float, float, float, float] | None = None
        self._start: tuple[float, float, float, float] | None = None
        self._down: tuple[float, float, float, float] | None = None
        self._peaks = [-math.inf, -math.inf]  # forward, backward

    def _levels(self) -> tuple[float, float]:
        """(bias, hysteresis) in V for the crossing detector."""
        if self._bias_v is not None:
            bias, amplitude = self._bias_v, self._amplitude_v
        else:  # before the first full wingbeat: the midrange of what was seen
            bias = 0.5 * (self._run_max_v + self._run_min_v)
            amplitude = 0.5 * (self._run_max_v - self._run_min_v)
        return bias, max(self._hysteresis * amplitude, 1e-6)

    def step(self, t_s: float, dt_s: float, v: float, i_filtered: float) -> WingStats | None:
        if v > self._run_max_v:
            self._run_max_v = v
        if v < self._run_min_v:
            self._run_min_v = v
        ci, cv, cv2 = self._cum
        i0 = self._i_prev if self._i_prev == self._i_prev else i_filtered
        bias, hysteresis = self._levels()
        d = v - bias
        d_prev = self._d_prev
        if d_prev == d_prev and (d_prev <= 0.0) != (d <= 0.0):
            t0 = self._t_prev
            t_zero = t0 + (t_s - t0) * d_prev / (d_prev - d)
            h = t_zero - t0
            i_part = h * (i0 + 0.5 * (i_filtered - i0) * h / dt_s)
            snap = (t_zero, ci + i_part, cv + v * h, cv2 + v * v * h)
            if d > 0.0:
                self._zero_up = snap
            else:
                self._zero_down = snap
        self._cum = (ci + 0.5 * (i0 + i_filtered) * dt_s, cv + v * dt_s, cv2 + v * v * dt_s)
        self._t_prev, self._d_prev, self._i_prev = t_s, d, i_filtered
        done = None
        if self._half <= 0 and d > hysteresis:
            snap = self._zero_up or (t_s, *self._cum)
            if self._half < 0:
                done = self._close_cycle(snap)
            self._start = snap
            self._down = None
            self._half = 1
            self._peaks = [-math.inf, -math.inf]
        elif self._half >= 0 and d < -hysteresis:
            self._down = self._zero_down or (t_s, *self._cum)
            self._half = -1
        if self._half != 0:
            k = 0 if self._half > 0 else 1
            if i_filtered > self._peaks[k]:
                self._peaks[k] = i_filtered
        return done

    def _close_cycle(self, end: tuple[float, float, float, float]) -> WingStats | None:
        start, down = self._start, self._down
        if start is None or down is None:
            return None
        period = end[0] - start[0]
        t_fwd = down[0] - start[0]
        t_bwd = end[0] - down[0]
        if not (period > 0.0 and t_fwd > 0.0 and t_bwd > 0.0):
            return None
        mean_v = (end[2] - start[2]) / period
        var_v = max((end[3] - start[3]) / period - mean_v * mean_v, 0.0)
        amplitude = math.sqrt(2.0 * var_v)
        self._bias_v = mean_v
        self._amplitude_v = amplitude
        if not (self._min_period_s <= period <= self._max_period_s):
            return None
        if amplitude < self._min_amplitude_v:
            return None
        forward = HalfStrokeStats((down[1] - start[1]) / t_fwd, self._peaks[0], t_fwd)
        backward = HalfStrokeStats((end[1] - down[1]) / t_bwd, self._peaks[1], t_bwd)
        mean_i = (end[1] - start[1]) / period
        return WingStats(start[0], end[0], mean_i, forward, backward, amplitude, mean_v)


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
        self._filters = (LowPass(p.cutoff_hz, p.filter_order), LowPass(p.cutoff_hz, p.filter_order))
        args = (p.hysteresis_fraction, p.min_amplitude_v, p.min_period_s, p.max_period_s)
        self._wings = (_WingCycle(*args), _WingCycle(*args))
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
        fl, fr = self._filters
        step = dt if dt > 0.0 else 1.0
        il = fl.step(float(current_left_a), step)
        ir = fr.step(float(current_right_a), step)
        self.filtered_current_a = (il, ir)
        left = self._wings[0].step(t_s, dt, float(voltage_left_v), il)
        right = self._wings[1].step(t_s, dt, float(voltage_right_v), ir)
        if left is not None:
            self._pending[0].append(left)
        if right is not None:
            self._pending[1].append(right)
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
