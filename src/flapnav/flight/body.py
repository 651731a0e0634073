"""The body's rotation from the gyro, for the strike sensing (flight software).

A flying robot that touches a wall rotates: the touch itself, the wing's rebound and the
controller's answer all turn the body, and each turn changes the air the wings meet and so
the motor currents. :class:`BodyRates` keeps the recent gyro samples and gives, per wingbeat,
the mean body rates over that wingbeat and the one before (:meth:`BodyRates.wingbeat_rates`,
the input of the in-flight current model, :mod:`flapnav.flight.inflight`), and, around a
strike, the body's recoil (:meth:`BodyRates.recoil`): the largest departure of the roll and
the yaw rate from their level just before, over onsets sliding through a window.

Flown into walls from six directions (``flapnav strikes``, 237 first strikes of 240
flights), a touch of one wing alone rolls the body by a median 3.1 rad/s (95 % of them by
1.4 or more) and turns it in yaw by a median 8.4 rad/s (95 % by 3.4 or more), where a touch
of both wings gives a median 0.55 rad/s of roll (90 % under 1.5); but which way is a
weaker cue, as the first swing and the wing's rebound go opposite ways
(:func:`~flapnav.flight.navigation.resolve_direction` takes a vote).

Without gyro samples (a recording without IMU columns) every method answers None.
"""

from __future__ import annotations

from collections import deque

import numpy as np

Rates = tuple[float, float, float]  # roll, pitch, yaw rate (body x, y, z), rad/s


class BodyRates:
    """Recent gyro samples (see the module docstring)."""

    def __init__(
        self,
        history: int = 2000,
        departure_s: float = 0.03,
        baseline_s: float = 0.06,
        step_s: float = 0.002,
    ) -> None:
        self._samples: deque[tuple[float, float, float, float]] = deque(maxlen=history)
        self.departure_s = departure_s
        self.baseline_s = baseline_s
        self.step_s = step_s

    def add(self, t_s: float, roll_rad_s: float, pitch_rad_s: float, yaw_rad_s: float) -> None:
        self._samples.append((t_s, roll_rad_s, pitch_rad_s, yaw_rad_s))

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

    def recoil(self, t_lo_s: float, t_hi_s: float) -> tuple[float, float] | None:
        """(roll, yaw): each rate's largest departure, sign kept, over ``departure_s`` after
        an onset τ from its mean over ``baseline_s`` before τ, for τ from ``t_lo_s`` to
        ``t_hi_s`` in steps of ``step_s`` (the departures of the latest onsets as far as the
        samples reach). None unless the samples cover the baseline and reach ``t_hi_s``."""
        if not self._samples:
            return None
        if self._samples[0][0] > t_lo_s - self.baseline_s:
            return None
        if self._samples[-1][0] < t_hi_s:
            return None
        data = np.array(
            [
                s
                for s in self._samples
                if t_lo_s - self.baseline_s <= s[0] < t_hi_s + self.departure_s
            ]
        )
        t = data[:, 0]
        best = [0.0, 0.0]
        for tau in np.arange(t_lo_s, t_hi_s + 0.5 * self.step_s, self.step_s):
            base = (t >= tau - self.baseline_s) & (t < tau)
            after = (t >= tau) & (t < tau + self.departure_s)
            if not base.any() or not after.any():
                continue
            for k, column in enumerate((1, 3)):
                departure = data[after, column] - data[base, column].mean()
                peak = float(departure[np.argmax(np.abs(departure))])
                if abs(peak) > abs(best[k]):
                    best[k] = peak
        return best[0], best[1]
