"""The body's rotation from the gyro, for the strike sensing (flight software).

:class:`BodyRates` keeps the recent gyro samples and gives the mean body rates over a
wingbeat and the one before (:meth:`BodyRates.wingbeat_rates`, the in-flight current
model's input) and the touch that began a strike (:meth:`BodyRates.touch`): the first
yaw-rate step after the body was last calm, toward the struck wing's side (forward sweep,
left wing: +z), and the roll and pitch after it. Without gyro samples every method answers
None. The reasons are in docs/model.md (Perception).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

Rates = tuple[float, float, float]  # roll, pitch, yaw rate (body x, y, z), rad/s
TIME_TOLERANCE_S = 1e-6  # sample times closer than this are one (clock rounding)
# the wingbeats after a touch whose roll a Touch gives: the longest span it is read over (a
# backward sweep's, flapnav.flight.navigation.ROLL_SPAN_WINGBEATS)
TURN_WINGBEATS = 6


@dataclass(frozen=True, slots=True)
class Touch:
    """The start of a touch as the gyro saw it (:meth:`BodyRates.touch`): ``t_s`` the first
    yaw-rate step (None: no step in the window), ``yaw_step_rad_s`` its size, sign kept
    (0 without a step), ``roll_turns_rad_s`` the roll that followed: its departures
    over the two-wingbeat windows that start at the step and one, two, ... wingbeats after
    it (:meth:`BodyRates._turns`; empty without a step), and ``pitch_turns_rad_s`` the
    pitch's over the same windows."""

    t_s: float | None
    yaw_step_rad_s: float
    roll_turns_rad_s: tuple[float, ...]
    pitch_turns_rad_s: tuple[float, ...] = ()


class BodyRates:
    """The gyro samples of the last ``history_s``. A step is a yaw rate more than
    ``step_rad_s`` from its mean over ``baseline_s``, which ends ``gap_s`` before it, and
    that stays beyond it, on the same side, for ``sustain_s`` (a touch pushes the wing back
    for milliseconds; a noise spike lasts one sample); steps with no more than ``calm_s``
    between them are one disturbance; ``turn_wingbeats`` (about 175 ms) is the span of the
    roll that follows a touch."""

    def __init__(
        self,
        history_s: float = 4.0,
        step_rad_s: float = 1.2,
        baseline_s: float = 0.04,
        gap_s: float = 0.0015,
        sustain_s: float = 0.002,
        calm_s: float = 0.5,
        turn_wingbeats: int = TURN_WINGBEATS,
    ) -> None:
        self._samples: deque[tuple[float, float, float, float]] = deque()
        self.history_s = history_s
        self.step_rad_s = step_rad_s
        self.baseline_s = baseline_s
        self.gap_s = gap_s
        self.sustain_s = sustain_s
        self.calm_s = calm_s
        self.turn_wingbeats = turn_wingbeats

    def add(self, t_s: float, roll_rad_s: float, pitch_rad_s: float, yaw_rad_s: float) -> None:
        samples = self._samples
        samples.append((t_s, roll_rad_s, pitch_rad_s, yaw_rad_s))
        while samples[0][0] < t_s - self.history_s:
            samples.popleft()

    def mean_rad_s(self, t0_s: float, t1_s: float) -> Rates | None:
        """Mean body rates over [t0_s, t1_s) (None without samples there)."""
        total = [0.0, 0.0, 0.0]
        n = 0
        for t, x, y, z in reversed(self._samples):
            if t >= t1_s:
                continue
            if t < t0_s:
                break
            total[0] += x
            total[1] += y
            total[2] += z
            n += 1
        if n == 0:
            return None
        return (total[0] / n, total[1] / n, total[2] / n)

    def wingbeat_rates(self, t_start_s: float, t_end_s: float) -> tuple[Rates, Rates] | None:
        """Mean rates over the wingbeat [t_start_s, t_end_s) and over the period before."""
        now = self.mean_rad_s(t_start_s, t_end_s)
        before = self.mean_rad_s(2.0 * t_start_s - t_end_s, t_start_s)
        if now is None or before is None:
            return None
        return now, before

    def touch(self, t_lo_s: float, t_hi_s: float, wingbeat_s: float) -> Touch | None:
        """The touch that began the disturbance going on at ``t_hi_s``: the first yaw-rate
        step with onset in [t_lo_s, t_hi_s) (from the first sample with a full baseline
        behind it, where the samples begin later) after the last calm of ``calm_s`` or more
        in that window, its size and the roll and pitch that followed it (:meth:`_turns`, over
        what the samples cover of :meth:`turn_s`; ``wingbeat_s``: the wingbeat period).
        None without samples in the window."""
        lead = self.gap_s + max(self.baseline_s, wingbeat_s)
        t_end_s = t_hi_s + self.turn_s(wingbeat_s)
        rows = [s for s in self._samples if t_lo_s - lead <= s[0] < t_end_s]
        if not rows:
            return None
        data = np.array(rows)
        t, roll, pitch, yaw = data[:, 0], data[:, 1], data[:, 2], data[:, 3]
        begin = np.searchsorted(t, t - self.gap_s - self.baseline_s)
        end = np.searchsorted(t, t - self.gap_s)
        count = end - begin
        sums = np.concatenate(([0.0], np.cumsum(yaw)))
        baseline = (sums[end] - sums[begin]) / np.maximum(count, 1)
        candidate = (t >= t_lo_s) & (t < t_hi_s) & (t - lead >= t[0]) & (count > 0)
        steps = np.flatnonzero(candidate & self._sustained(t, yaw, baseline))
        calm = np.flatnonzero(np.diff(t[steps]) >= self.calm_s)
        if calm.size:  # the body was calm in between: the last disturbance's first step
            steps = steps[calm[-1] + 1 :]
        if steps.size == 0:
            return Touch(None, 0.0, ()) if candidate.any() else None
        k = int(steps[0])
        step = float(yaw[k] - baseline[k])
        onset = float(t[k])
        return Touch(
            onset,
            step,
            self._turns(t, roll, onset, wingbeat_s),
            self._turns(t, pitch, onset, wingbeat_s),
        )

    def _turns(
        self, t: np.ndarray, rate: np.ndarray, onset_s: float, wingbeat_s: float
    ) -> tuple[float, ...]:
        """The turn about one axis after a touch at ``onset_s``: per two-wingbeat window
        within :meth:`turn_s`, slid by a wingbeat, the ``rate``'s mean less its mean over
        the wingbeat before the step's gap (whole wingbeats: the wingbeat's ripple cancels).
        A touch rolls the body at once or some wingbeats later, and the roll often turns
        back after, so that its mean over all of :meth:`turn_s` fades. Only the windows the
        samples reach."""
        before = rate[(t >= onset_s - self.gap_s - wingbeat_s) & (t < onset_s - self.gap_s)]
        turns = []
        for i in range(self.turn_wingbeats - 1 if before.size else 0):
            start = onset_s + i * wingbeat_s
            inside = rate[(t >= start) & (t < start + 2.0 * wingbeat_s)]
            if not inside.size:
                break
            turns.append(float(inside.mean() - before.mean()))
        return tuple(turns)

    def turn_s(self, wingbeat_s: float) -> float:
        """The span of the roll that follows a touch, for a wingbeat period ``wingbeat_s``."""
        return self.turn_wingbeats * wingbeat_s

    def _sustained(self, t: np.ndarray, yaw: np.ndarray, baseline: np.ndarray) -> np.ndarray:
        """Per sample: its yaw rate and every later one within ``sustain_s`` lie more than
        ``step_rad_s`` from its baseline, on the same side (False where the samples end
        before ``sustain_s`` has passed)."""
        departure = yaw - baseline
        side = np.sign(departure)
        index = np.arange(t.size)
        last = np.searchsorted(t, t + self.sustain_s + TIME_TOLERANCE_S, side="right") - 1
        covered = t[last] >= t + self.sustain_s - TIME_TOLERANCE_S
        sustained = covered & (np.abs(departure) > self.step_rad_s)
        for offset in range(1, int(np.max(last - index, initial=0)) + 1):
            later = np.minimum(index + offset, t.size - 1)
            beyond = side * (yaw[later] - baseline) > self.step_rad_s
            sustained &= (index + offset > last) | beyond
        return sustained
