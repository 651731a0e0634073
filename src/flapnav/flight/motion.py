"""The body's horizontal motion from motion capture, for the strike sensing (flight software).

:class:`MotionHistory` keeps the recent motion-capture samples (position and heading, as they
arrive) and gives the mean horizontal velocity over a window in the body's heading frame: a
wall met pushes the body back, away from it, within a few wingbeats. Without samples in a
window it answers None.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np


def yaw_of_quat(qw, qx, qy, qz):
    """The heading (rad, about world z) of body → world quaternions (numbers or arrays)."""
    return np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


class MotionHistory:
    """Motion-capture samples (time, x, y, heading) of the last ``history_s``."""

    def __init__(self, history_s: float = 4.0) -> None:
        self.history_s = history_s
        self._samples: deque[tuple[float, float, float, float]] = deque()

    def add(self, t_s: float, x_m: float, y_m: float, yaw_rad: float) -> None:
        samples = self._samples
        samples.append((t_s, x_m, y_m, yaw_rad))
        while samples[0][0] < t_s - self.history_s:
            samples.popleft()

    def velocity_m_s(self, t0_s: float, t1_s: float) -> np.ndarray | None:
        """The mean horizontal velocity over [t0_s, t1_s], m/s, in the heading frame at its
        start (x ahead, y left): the displacement between the first and last samples there
        over their time apart (None with fewer than two samples half the window apart)."""
        inside = [s for s in self._samples if t0_s <= s[0] <= t1_s]
        if len(inside) < 2 or inside[-1][0] - inside[0][0] < 0.5 * (t1_s - t0_s):
            return None
        (ta, xa, ya, yaw), (tb, xb, yb, _) = inside[0], inside[-1]
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = (xb - xa) / (tb - ta), (yb - ya) / (tb - ta)
        return np.array([c * dx + s * dy, -s * dx + c * dy])
