"""The perception pipeline: wingbeat statistics feeding the three detectors, sample by sample.

``Perception.update(...)`` (or ``update_frame``) takes one sample and returns the events it
confirmed; the same object runs in flight and on a recording (``flapnav sense``). Each
wingbeat is first corrected by the in-flight reference and for the drive bias, so that the
stand's calibrations apply; wingbeats outside what they cover reach no detector, and
strike-like ones are kept from the ground detector. The reasons are in docs/model.md
(Perception); docs/extending.md (Inside ``Perception``) shows how to replace a detector.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from flapnav.flight.body import AxesHistory, BodyRates
from flapnav.flight.calibration import GroundCalibration, WallBounds
from flapnav.flight.collision import StrikeDetector, strike_like
from flapnav.flight.direction import DirectionModel, direction_features, span_wingbeats
from flapnav.flight.events import ClearanceEstimate, CollisionEvent, Event
from flapnav.flight.ground import GroundDetector
from flapnav.flight.gust import GustDetector
from flapnav.flight.inflight import FlightModel
from flapnav.flight.motion import MotionHistory, yaw_of_quat
from flapnav.flight.perception_params import PerceptionParams
from flapnav.flight.reference import FlightReference
from flapnav.flight.strike_model import StrikeModel
from flapnav.flight.wingbeat import HalfStroke, Wing, WingbeatStats, WingbeatTracker, WingStats
from flapnav.frames import SensorFrame


def split_of(wing: WingStats) -> float:
    """The wingbeat's split-cycle fraction σ from its half-stroke durations (0: equal)."""
    forward, backward = wing.forward.duration_s, wing.backward.duration_s
    return (backward - forward) / (2.0 * (forward + backward))


@dataclass(frozen=True, slots=True)
class WingbeatRecord:
    """One wingbeat as perception saw it."""

    stats: WingbeatStats
    estimate: ClearanceEstimate | None
    rises: dict[tuple[Wing, HalfStroke], float]
    features: tuple[float, ...] | None = None  # the in-flight model's (inflight.FEATURES)
    strike_features: np.ndarray | None = None  # the strike classifier's (strike_model.FEATURES)


class Perception:
    """Wingbeat tracker + ground, strike and gust detectors.

    Every hand-set number comes from ``params`` (:mod:`flapnav.flight.perception_params`),
    each detector given its table. Wingbeats with an amplitude or bias more than
    ``pipeline.range_margin_v`` beyond the calibrations' ranges, a split beyond ``max_split``
    or among the first ``settle_wingbeats`` are skipped (:attr:`skipped_wingbeats`); those
    rising beyond ``strike_like_rise`` in a strike's shape are kept from the ground
    detector. ``record=True`` keeps every wingbeat in :attr:`history`. ``mounted``: the body
    is held (a test stand), and strikes are judged by the package's fitted strike
    classifier, which was fitted there (in flight: by the hand-set rules). A
    ``direction_model`` (:mod:`flapnav.flight.direction`) gives each collision event its
    direction once the body's response is in, and drops the events it finds no wall in. A
    ``reference`` (built with ``params.reference``) is fed and used as :meth:`update` says."""

    def __init__(
        self,
        ground: GroundCalibration | None = None,
        bounds: WallBounds | None = None,
        *,
        tracker: WingbeatTracker | None = None,
        reference: FlightReference | None = None,
        flight_model: FlightModel | None = None,
        record: bool = False,
        mounted: bool = False,
        direction_model: DirectionModel | None = None,
        params: PerceptionParams | None = None,
    ) -> None:
        self.params = params = params or PerceptionParams()
        gate = params.pipeline
        self._pending: list[tuple[CollisionEvent, float]] = []
        ground = ground or GroundCalibration.default()
        bounds = bounds or WallBounds.default()
        self.tracker = tracker or WingbeatTracker(params.wingbeats)
        self.reference = reference
        self.sensed = False
        self.bias_response = ground.bias_response
        self.ground = GroundDetector(ground, params=params.ground)
        self.strikes = StrikeDetector(
            bounds,
            model=flight_model or FlightModel.default(),
            strike_model=StrikeModel.default() if mounted else None,
            params=params.strikes,
            shape=params.strike_shape,
        )
        history_s = gate.lookback_s + gate.confirm_after_impact_s
        self.body = BodyRates(history_s=history_s)
        self.force = AxesHistory(history_s=history_s)  # the accelerometer's, m/s²
        self.motion = MotionHistory(history_s=history_s)
        self.direction_model = direction_model
        self._span_wingbeats = span_wingbeats(params.direction)
        self._rise_history: deque[tuple[float, dict]] = deque(maxlen=gate.rise_history_wingbeats)
        self.dropped_events: list[CollisionEvent] = []
        self.gusts = GustDetector(bounds, params=params.gusts, shape=params.strike_shape)
        margin = gate.range_margin_v
        self.voltage_range_v = (
            max(min(ground.voltages_v), min(bounds.voltages_v)) - margin,
            min(max(ground.voltages_v), max(bounds.voltages_v)) + margin,
        )
        if self.bias_response is None:
            self.bias_range_v = (-margin, margin)
        else:
            b = self.bias_response.biases_v
            self.bias_range_v = (min(b) - margin, max(b) + margin)
        self.skipped_wingbeats = 0
        self.events: list[Event] = []
        self.history: list[WingbeatRecord] | None = [] if record else None

    def update(
        self,
        t_s: float,
        voltage_left_v: float,
        voltage_right_v: float,
        current_left_a: float,
        current_right_a: float,
        reference_clearance_chords: float = math.nan,
        gyro_x_rad_s: float = math.nan,
        gyro_y_rad_s: float = math.nan,
        gyro_z_rad_s: float = math.nan,
        accel_x_m_s2: float = math.nan,
        accel_y_m_s2: float = math.nan,
        accel_z_m_s2: float = math.nan,
        mocap_x_m: float = math.nan,
        mocap_y_m: float = math.nan,
        mocap_yaw_rad: float = math.nan,
    ) -> list[Event]:
        """Take one sample; the events it confirmed. With a ``reference``, a positive
        ``reference_clearance_chords`` (c̄) feeds the wingbeat to it and to no detector, 0
        to neither; nothing is sensed before it has a wingbeat, every later wingbeat is
        corrected by it. Without gyro rates (NaN), strikes are judged by the drive alone; a
        motion-capture sample (position and heading, NaN: none arrived) is the body's motion.
        :attr:`sensed` says whether this call fed a wingbeat to the detectors."""
        self.sensed = False
        released: list[Event] = []
        if not math.isnan(gyro_x_rad_s):
            self.body.add(t_s, gyro_x_rad_s, gyro_y_rad_s, gyro_z_rad_s)
        if not math.isnan(accel_x_m_s2):
            self.force.add(t_s, accel_x_m_s2, accel_y_m_s2, accel_z_m_s2)
        if not math.isnan(mocap_x_m):
            self.motion.add(t_s, mocap_x_m, mocap_y_m, mocap_yaw_rad)
        if self._pending:
            released = self._release(t_s)
        stats = self.tracker.update(
            t_s, voltage_left_v, voltage_right_v, current_left_a, current_right_a
        )
        if stats is None:
            return released
        reference = self.reference
        if reference is not None:
            if reference_clearance_chords > 0.0:
                bias = self.bias_response  # referenced as the detectors see it: bias-corrected
                reference.add(
                    stats if bias is None else bias.correct(stats), reference_clearance_chords
                )
                return released
            if reference_clearance_chords == 0.0 or reference.wingbeats == 0:
                return released  # the rest of the manoeuvre, or nothing referenced yet
            stats = reference.correct(stats)
        self.sensed = True
        return released + self.update_wingbeat(stats)

    def update_frame(
        self, frame: SensorFrame, reference_clearance_chords: float = math.nan
    ) -> list[Event]:
        gyro, accel, position = frame.gyro_rad_s, frame.accel_m_s2, frame.mocap_position_m
        nan = math.nan
        gx, gy, gz = (nan, nan, nan) if gyro is None else gyro.tolist()
        ax, ay, az = (nan, nan, nan) if accel is None else accel.tolist()
        mx = my = yaw = nan
        if position is not None:
            mx, my = position[0].item(), position[1].item()
            yaw = float(yaw_of_quat(*frame.mocap_quat_wxyz))
        return self.update(
            frame.t_s,
            frame.voltage_left_v,
            frame.voltage_right_v,
            frame.current_left_a,
            frame.current_right_a,
            reference_clearance_chords,
            gx,
            gy,
            gz,
            ax,
            ay,
            az,
            mx,
            my,
            yaw,
        )

    def calibrated(self, stats: WingbeatStats) -> bool:
        """Whether both wings' amplitude, bias and split lie inside what the calibrations
        cover (they were all made with equal half-strokes)."""
        (v_lo, v_hi), (b_lo, b_hi) = self.voltage_range_v, self.bias_range_v
        max_split = self.params.pipeline.max_split
        return all(
            v_lo <= w.amplitude_v <= v_hi
            and b_lo <= w.bias_v <= b_hi
            and abs(split_of(w)) <= max_split
            for w in (stats.left, stats.right)
        )

    def ground_ratio(self, stats: WingbeatStats) -> dict[Wing, float]:
        """Per wing, the cycle-mean current expected at the sensed clearance over that at
        the wall calibration's 3.3 c̄ (its free currents are at 3.3 c̄): 1 until the ground
        detector has an estimate and at or below 3.3 c̄ (nearer the ground the current only
        falls), the far field's ratio above the curve's ceiling. With the flight reference's
        ground-effect depth k when there is one."""
        estimate, cal = self.ground.estimate, self.ground.calibration
        if estimate is None:
            return dict.fromkeys(Wing, 1.0)
        far = max(cal.clearances_chords)
        fit = cal.fit_clearance_chords
        sensed = far if estimate.clearance_chords is None else estimate.clearance_chords
        clearance = max(sensed, fit)
        ratios = {}
        for w, wing in enumerate(Wing):
            volts = stats.wing(wing).amplitude_v
            far_a = cal.current_at_a(wing, volts, far)
            depth = 1.0 if self.reference is None else float(self.reference.depth_gain[w])
            here = far_a - depth * (far_a - cal.current_at_a(wing, volts, clearance))
            at_fit = far_a - depth * (far_a - cal.threshold_a(wing, volts))
            ratios[wing] = here / at_fit
        return ratios

    def update_wingbeat(self, stats: WingbeatStats) -> list[Event]:
        """Feed one completed wingbeat to the detectors (bias-corrected first)."""
        gate = self.params.pipeline
        if stats.index < gate.settle_wingbeats or not self.calibrated(stats):
            self.skipped_wingbeats += 1
            if self.history is not None:
                self.history.append(WingbeatRecord(stats, None, {}))
            return []
        if self.bias_response is not None:
            stats = self.bias_response.correct(stats)
        ratio = self.ground_ratio(stats)
        self.strikes.reference.ground_ratio = ratio
        self.gusts.reference.ground_ratio = ratio
        t_end = stats.t_s
        rates = self.body.wingbeat_rates(t_end - stats.period_s, t_end)
        confirmed = self.strikes.update(stats, rates)
        self._rise_history.append((t_end, dict(self.strikes.last_rises)))
        self._pending += [(e, stats.period_s) for e in confirmed]
        released = self._release(t_end) if self._pending else []
        events: list[Event] = list(self.gusts.update(stats))
        rises = self.strikes.last_rises
        disturbed = strike_like(rises, gate.strike_like_rise, self.params.strike_shape)
        events += self.ground.update(stats, disturbed=disturbed)
        if self.history is not None:
            self.history.append(
                WingbeatRecord(
                    stats,
                    self.ground.estimate,
                    dict(self.strikes.last_rises),
                    self.strikes.last_features,
                    self.strikes.last_strike_features(),
                )
            )
        self.events += events
        return released + events

    def flush(self) -> list[Event]:
        """At the end of a recording: the collision events still held for the body's
        response, judged on what the sensors covered."""
        return self._release(math.inf)

    def _release(self, t_s: float) -> list[Event]:
        """The collision events held back until :func:`~flapnav.flight.direction.span_wingbeats`
        after their first counted wingbeat (the body's response to the touch), judged
        (:meth:`_judged`)."""
        ready, waiting = [], []
        span = self._span_wingbeats
        for event, period in self._pending:
            (ready if t_s >= event.onset_t_s + span * period else waiting).append((event, period))
        self._pending = waiting
        released: list[Event] = []
        for event, period in ready:
            judged = self._judged(event, period)
            if judged is None:
                self.dropped_events.append(event)
            else:
                released.append(judged)
        self.events += released
        return released

    def _judged(self, event: CollisionEvent, period_s: float) -> CollisionEvent | None:
        """The event with its ``direction_features`` and, with a ``direction_model``, the
        direction it finds most probable (None: it finds no wall)."""
        values = direction_features(
            event.onset_t_s,
            period_s,
            event.direction.sweep,
            self._rise_history,
            self.body,
            self.force,
            self.motion,
            self.params.direction,
        )
        event = replace(event, direction_features=tuple(float(v) for v in values))
        if self.direction_model is None:
            return event
        direction, probability = self.direction_model.direction(values)
        if direction is None:
            return None
        return replace(event, direction=direction, direction_probability=probability)
