"""The fitted strike-direction classifier: where the wall that began a collision event was.

Once the detector has confirmed a collision (:mod:`flapnav.flight.collision`) and the body's
response to it has been measured, ``direction_features`` describes the touch around its
first counted wingbeat (impact): each half-stroke's rise ρ then and at most over the three
wingbeats after, the body rates' departure (gyro) over that wingbeat and the four after from
their mean over the three before, and the horizontal velocity (motion capture, heading
frame) before the impact and its change after. A multinomial logistic model
(:class:`DirectionModel`, fitted by ``flapnav calibrate perception`` on flights labelled
from their truth, or on a real robot's logs with a label file) gives the six directions and
``none`` (no wall: a false event) their probabilities. The package's model is
``flapnav/data/direction_model.json``; the reasons are in docs/model.md (Perception).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import ClassVar

import numpy as np

from flapnav.flight.body import BodyRates
from flapnav.flight.events import Direction
from flapnav.flight.motion import MotionHistory
from flapnav.flight.strike_model import LogisticModel
from flapnav.flight.wingbeat import HalfStroke, Wing

PAIRS = tuple((wing, half) for wing in Wing for half in HalfStroke)
AFTER_WINGBEATS = 3  # the wingbeats after the impact whose rises count (the recoil's)
GYRO_WINDOWS = 5  # the impact's wingbeat and the four after it
# half-wingbeats from the wingbeat before the impact's to the one after: the touch itself,
# in the half-stroke it happened in (the wingbeat's own ripple cancels against the same
# half-stroke before the touch)
HALF_WINDOWS = 6
BASELINE_WINGBEATS = 3  # before the impact's wingbeat: the body's motion before the touch
# the velocity after the impact: from one wingbeat after it (motion capture arrives ~30 ms,
# about a wingbeat, late) for three wingbeats
AFTER_START_WINGBEATS, AFTER_END_WINGBEATS = 1, 4
NONE = "none"
AXES = ("roll", "pitch", "yaw")
FEATURES = (
    *(f"rise_{w.value}_{h.value}" for w, h in PAIRS),
    *(f"rise_max_{w.value}_{h.value}" for w, h in PAIRS),
    *(f"{axis}_rate_{k}" for k in range(GYRO_WINDOWS) for axis in AXES),
    *(f"{axis}_rate_half_{k}" for k in range(HALF_WINDOWS) for axis in AXES),
    "velocity_x_m_s",
    "velocity_y_m_s",
    "velocity_change_x_m_s",
    "velocity_change_y_m_s",
    "sweep_sign",
)
CLASSES = (NONE, *(d.value for d in Direction))
# the latest any feature reaches after the impact, in wingbeats: a collision waits this long
SPAN_WINGBEATS = max(GYRO_WINDOWS - 1, AFTER_END_WINGBEATS, AFTER_WINGBEATS)

Rises = Mapping[tuple[Wing, HalfStroke], float]


class DirectionModel(LogisticModel):
    """The direction classifier's standardisation and logistic weights (:class:`LogisticModel`)."""

    FORMAT: ClassVar[str] = "flapnav.direction_model/1"
    FEATURES: ClassVar[tuple[str, ...]] = FEATURES
    CLASSES: ClassVar[tuple[str, ...]] = CLASSES
    DATA_FILE: ClassVar[str] = "direction_model.json"

    def direction(self, features: np.ndarray) -> tuple[Direction | None, float]:
        """The most probable direction (None: no wall) and its probability."""
        label, p = self.classify(features)
        return (None if label == NONE else Direction(label)), p


def direction_features(
    impact_t_s: float,
    period_s: float,
    sweep: HalfStroke,
    rises: Sequence[tuple[float, Rises]],
    body: BodyRates,
    motion: MotionHistory,
) -> np.ndarray:
    """``FEATURES`` of the touch whose first counted wingbeat ended at ``impact_t_s`` (its
    period ``period_s``; ``sweep``: the half-stroke the detector found loaded); ``rises``:
    (end time, ρ per pair) of the recent judged wingbeats. NaN where a sensor gave nothing."""
    p = period_s
    at = min(rises, key=lambda r: abs(r[0] - impact_t_s), default=None)
    first = [math.nan] * len(PAIRS)
    if at is not None and abs(at[0] - impact_t_s) < 0.5 * p:
        first = [at[1][pair] for pair in PAIRS]
    later = [
        r for t, r in rises if impact_t_s - 0.5 * p < t <= impact_t_s + (AFTER_WINGBEATS + 0.5) * p
    ]
    top = [max((r[pair] for r in later), default=math.nan) for pair in PAIRS]
    start = impact_t_s - p
    base = body.mean_rad_s(start - BASELINE_WINGBEATS * p, start)
    gyro = []
    for k in range(GYRO_WINDOWS):
        now = body.mean_rad_s(start + k * p, start + (k + 1) * p)
        gyro += [math.nan] * 3 if now is None or base is None else list(np.subtract(now, base))
    for k in range(HALF_WINDOWS):
        t0 = start - p + 0.5 * k * p
        now = body.mean_rad_s(t0, t0 + 0.5 * p)
        same_half = [
            body.mean_rad_s(t0 - j * p, t0 - (j - 0.5) * p)
            for j in range(2, BASELINE_WINGBEATS + 2)
        ]
        same_half = [r for r in same_half if r is not None]
        if now is None or not same_half:
            gyro += [math.nan] * 3
        else:
            gyro += list(np.subtract(now, np.mean(same_half, axis=0)))
    before = motion.velocity_m_s(start - BASELINE_WINGBEATS * p, start)
    after = motion.velocity_m_s(
        impact_t_s + AFTER_START_WINGBEATS * p, impact_t_s + AFTER_END_WINGBEATS * p
    )
    velocity = [math.nan] * 2 if before is None else list(before)
    change = [math.nan] * 2 if before is None or after is None else list(after - before)
    sign = 1.0 if sweep is HalfStroke.FORWARD else -1.0
    return np.array([*first, *top, *gyro, *velocity, *change, sign])
