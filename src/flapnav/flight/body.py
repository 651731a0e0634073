"""The body's rotation and the force on it from the IMU, for the strike sensing (flight
software).

:class:`AxesHistory` keeps the recent samples of a three-axis sensor and gives their mean
over a window (the accelerometer's: the direction classifier's input). :class:`BodyRates`
is the gyro's: the mean body rates over a window (:meth:`BodyRates.mean_rad_s`, the
direction classifier's input) and over a wingbeat and the one before
(:meth:`BodyRates.wingbeat_rates`, the in-flight current model's input). Without samples
there, they answer None.
"""

from __future__ import annotations

from collections import deque

Axes = tuple[float, float, float]  # body x, y, z
Rates = Axes  # roll, pitch, yaw rate, rad/s


class AxesHistory:
    """The three-axis samples (body x, y, z) of the last ``history_s``."""

    def __init__(self, history_s: float = 4.0) -> None:
        self._samples: deque[tuple[float, float, float, float]] = deque()
        self.history_s = history_s

    def add(self, t_s: float, x: float, y: float, z: float) -> None:
        samples = self._samples
        samples.append((t_s, x, y, z))
        while samples[0][0] < t_s - self.history_s:
            samples.popleft()

    def mean(self, t0_s: float, t1_s: float) -> Axes | None:
        """Mean sample over [t0_s, t1_s) (None without samples there)."""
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


class BodyRates(AxesHistory):
    """The gyro samples (roll, pitch, yaw rate, rad/s) of the last ``history_s``."""

    def mean_rad_s(self, t0_s: float, t1_s: float) -> Rates | None:
        """Mean body rates over [t0_s, t1_s) (None without samples there)."""
        return self.mean(t0_s, t1_s)

    def wingbeat_rates(self, t_start_s: float, t_end_s: float) -> tuple[Rates, Rates] | None:
        """Mean rates over the wingbeat [t_start_s, t_end_s) and over the period before."""
        now = self.mean_rad_s(t_start_s, t_end_s)
        before = self.mean_rad_s(2.0 * t_start_s - t_end_s, t_start_s)
        if now is None or before is None:
            return None
        return now, before
