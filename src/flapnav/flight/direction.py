"""The fitted strike-direction classifier: where the wall that began a collision event was.

Once the detector has confirmed a collision (:mod:`flapnav.flight.collision`) and the body's
response to it has been measured, ``direction_features`` describes the touch around its
first counted wingbeat (impact): each half-stroke's rise ρ then and at most over the three
wingbeats after, the body rates' departure (gyro) and the horizontal specific force's
(accelerometer: the push of the touch itself, which a yielding spar keeps small) over that
wingbeat and the four after from their mean over the three before and per half-wingbeat
around it from the same half of the wingbeats before, and the horizontal velocity (motion
capture, heading frame) before the impact and its change after. A fitted classifier
(:class:`DirectionModel`: one hidden layer of rectified units and a multinomial logistic
output, fitted by ``flapnav calibrate direction`` on flights labelled from their truth, or
on a real robot's logs with a label file) gives the six directions and ``none`` (no wall: a
false event) their probabilities. The windows are
:class:`~flapnav.flight.perception_params.DirectionParams`, except the counts of IMU
windows: those name the features, and so the model file's inputs. The
package's model is ``flapnav/data/direction_model.json``; the reasons are in docs/model.md
(Perception).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import ClassVar

import numpy as np

from flapnav.flight.body import AxesHistory, BodyRates
from flapnav.flight.events import Direction
from flapnav.flight.motion import MotionHistory
from flapnav.flight.perception_params import DirectionParams
from flapnav.flight.strike_model import LogisticModel
from flapnav.flight.wingbeat import PAIRS, HalfStroke, Wing

# the IMU's windows, counted in the feature names (so in the model file): the impact's
# wingbeat and the four after it, the body's response to the touch
GYRO_WINDOWS = 5
# half-wingbeats from the wingbeat before the impact's to the one after: the touch itself,
# in the half-stroke it happened in (the wingbeat's own ripple cancels against the same
# half-stroke before the touch)
HALF_WINDOWS = 6
NONE = "none"
AXES = ("roll", "pitch", "yaw")
FORCE_AXES = ("x", "y")  # the accelerometer's horizontal axes (z carries the thrust)
FEATURES = (
    *(f"rise_{w.value}_{h.value}" for w, h in PAIRS),
    *(f"rise_max_{w.value}_{h.value}" for w, h in PAIRS),
    *(f"{axis}_rate_{k}" for k in range(GYRO_WINDOWS) for axis in AXES),
    *(f"{axis}_rate_half_{k}" for k in range(HALF_WINDOWS) for axis in AXES),
    *(f"accel_{axis}_{k}" for k in range(GYRO_WINDOWS) for axis in FORCE_AXES),
    *(f"accel_{axis}_half_{k}" for k in range(HALF_WINDOWS) for axis in FORCE_AXES),
    "velocity_x_m_s",
    "velocity_y_m_s",
    "velocity_change_x_m_s",
    "velocity_change_y_m_s",
    "sweep_sign",
)
CLASSES = (NONE, *(d.value for d in Direction))

Rises = Mapping[tuple[Wing, HalfStroke], float]


class DirectionModel(LogisticModel):
    """The direction classifier's standardisation and weights (:class:`LogisticModel`)."""

    FORMAT: ClassVar[str] = "flapnav.direction_model/1"
    FEATURES: ClassVar[tuple[str, ...]] = FEATURES
    CLASSES: ClassVar[tuple[str, ...]] = CLASSES
    DATA_FILE: ClassVar[str] = "direction_model.json"

    def direction(self, features: np.ndarray) -> tuple[Direction | None, float]:
        """The most probable direction (None: no wall) and its probability."""
        label, p = self.classify(features)
        return (None if label == NONE else Direction(label)), p


def span_wingbeats(params: DirectionParams) -> int:
    """The latest any feature reaches after the impact, in wingbeats: a collision waits this
    long for the body's response."""
    return max(GYRO_WINDOWS - 1, params.velocity_after_end_wingbeats, params.after_wingbeats)


def direction_features(
    impact_t_s: float,
    period_s: float,
    sweep: HalfStroke,
    rises: Sequence[tuple[float, Rises]],
    body: BodyRates,
    force: AxesHistory,
    motion: MotionHistory,
    params: DirectionParams,
) -> np.ndarray:
    """``FEATURES`` of the touch whose first counted wingbeat ended at ``impact_t_s`` (its
    period ``period_s``; ``sweep``: the half-stroke the detector found loaded); ``rises``:
    (end time, ρ per pair) of the recent judged wingbeats; ``force``: the accelerometer's
    samples; ``params``: the windows. NaN where a sensor gave nothing."""
    p = period_s
    after, baseline = params.after_wingbeats, params.baseline_wingbeats
    at = min(rises, key=lambda r: abs(r[0] - impact_t_s), default=None)
    first = [math.nan] * len(PAIRS)
    if at is not None and abs(at[0] - impact_t_s) < 0.5 * p:
        first = [at[1][pair] for pair in PAIRS]
    later = [r for t, r in rises if impact_t_s - 0.5 * p < t <= impact_t_s + (after + 0.5) * p]
    top = [max((r[pair] for r in later), default=math.nan) for pair in PAIRS]
    start = impact_t_s - p
    gyro = _departures(body, start, p, baseline, len(AXES))
    accel = _departures(force, start, p, baseline, len(FORCE_AXES))
    before = motion.velocity_m_s(start - baseline * p, start)
    velocity_after = motion.velocity_m_s(
        impact_t_s + params.velocity_after_start_wingbeats * p,
        impact_t_s + params.velocity_after_end_wingbeats * p,
    )
    velocity = [math.nan] * 2 if before is None else list(before)
    missing = before is None or velocity_after is None
    change = [math.nan] * 2 if missing else list(velocity_after - before)
    sign = 1.0 if sweep is HalfStroke.FORWARD else -1.0
    return np.array([*first, *top, *gyro, *accel, *velocity, *change, sign])


def _departures(
    history: AxesHistory, start_s: float, period_s: float, baseline: int, axes: int
) -> list[float]:
    """The first ``axes`` axes' departures: over the wingbeat from ``start_s`` and each of the
    ``GYRO_WINDOWS`` - 1 after, from their mean over the ``baseline`` wingbeats before; then
    per half-wingbeat from the wingbeat before ``start_s`` (``HALF_WINDOWS`` of them), from
    the same half of the ``baseline`` wingbeats before it (NaN where there were no samples)."""
    p = period_s
    base = history.mean(start_s - baseline * p, start_s)
    values: list[float] = []
    for k in range(GYRO_WINDOWS):
        now = history.mean(start_s + k * p, start_s + (k + 1) * p)
        missing = now is None or base is None
        values += [math.nan] * axes if missing else list(np.subtract(now, base)[:axes])
    for k in range(HALF_WINDOWS):
        t0 = start_s - p + 0.5 * k * p
        now = history.mean(t0, t0 + 0.5 * p)
        same = [history.mean(t0 - j * p, t0 - (j - 0.5) * p) for j in range(2, baseline + 2)]
        same = [r for r in same if r is not None]
        if now is None or not same:
            values += [math.nan] * axes
        else:
            values += list(np.subtract(now, np.mean(same, axis=0))[:axes])
    return values
