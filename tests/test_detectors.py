"""Perception detectors: stand batteries (strikes, free runs, gusts, clearance) and units.

The batteries run the flight software's Perception on sensor frames of the simulated stand
(flapnav.experiments.trials); truth is used only to score. Rates and errors are printed
with ``-s`` for the record.
"""

from __future__ import annotations

import ast
import dataclasses
import math
import os
from pathlib import Path

import numpy as np
import pytest

import flapnav.flight
from flapnav.experiments.trials import StandTrial, run_trials
from flapnav.flight.body import BodyRates
from flapnav.flight.calibration import GroundCalibration, WallBounds
from flapnav.flight.collision import StrikeDetector, balance, strike_shaped, struck_in_flight
from flapnav.flight.direction import CLASSES as DIRECTION_CLASSES
from flapnav.flight.direction import FEATURES as DIRECTION_FEATURES
from flapnav.flight.direction import DirectionModel, span_wingbeats
from flapnav.flight.events import (
    ClearanceState,
    CollisionEvent,
    Direction,
    GroundEvent,
    GustEvent,
    WindSide,
    event_json,
)
from flapnav.flight.ground import GroundDetector, invert_curve
from flapnav.flight.inflight import FEATURES, FlightModel
from flapnav.flight.motion import MotionHistory, yaw_of_quat
from flapnav.flight.perception import Perception
from flapnav.flight.perception_params import DirectionParams, GroundParams, StrikeParams
from flapnav.flight.waveform import WingKinematics
from flapnav.flight.wingbeat import HalfStroke, HalfStrokeStats, Wing, WingbeatStats, WingStats

WORKERS = min(2, os.cpu_count() or 1)
DIRECTIONS = ("front", "back", "front-left", "back-left", "front-right", "back-right")


def collisions(result) -> list[CollisionEvent]:
    return [e for e in result.events if isinstance(e, CollisionEvent)]


def gusts(result) -> list[GustEvent]:
    return [e for e in result.events if isinstance(e, GustEvent)]


# --- batteries --------------------------------------------------------------------------------
def test_strike_battery_all_six_directions() -> None:
    # the drives the robot flies at (hover needs about 11 V; 10-15 V with payloads and
    # randomised robots), walls at the paper's reach and 4 mm nearer
    trials = [
        StandTrial(v, 3.3, 20, wall_side=side, wall_distance_m=d)
        for v in (10.0, 11.0, 12.0, 13.0, 14.0, 15.0)
        for d in (0.058, 0.062)
        for side in DIRECTIONS
    ]
    trials += [
        StandTrial(v, c, 20, wall_side=side)
        for v in (10.0, 12.0, 14.0)
        for c in (2.5, 4.5)
        for side in DIRECTIONS
    ]
    results = run_trials(trials, workers=WORKERS, seed=11, progress=False)
    # struck: the wing in contact at least 1 ms a wingbeat on average (a graze is not a strike)
    struck = [r for r in results if sum(r.contact_ticks) >= r.trial.wingbeats * 2]
    detected = [r for r in struck if collisions(r)]
    right = [r for r in detected if collisions(r)[0].direction.value == r.trial.wall_side]
    sweep = [
        r
        for r in detected
        if collisions(r)[0].direction.sweep is Direction(r.trial.wall_side).sweep
    ]
    print(
        f"strike battery: {len(struck)} of {len(results)} struck, {len(detected)} detected, "
        f"{len(right)} with the right direction, {len(sweep)} with the right sweep"
    )
    # the fitted classifier on the mounted robot: about 80 % of strikes detected (grazes of
    # 1-2 ms a wingbeat are missed), nearly every detected one with its direction (the
    # bowing spar's strikes load the motor 8-18 %: a few are read as a neighbour's)
    assert len(struck) >= 0.8 * len(results)
    assert len(detected) >= 0.7 * len(struck)
    assert len(right) >= 0.95 * len(detected)
    assert len(sweep) >= len(right)


# gusts classified from the right side while they blow: the hand-set gust rule on the realistic
# current gets about four in ten (on the clean current: all)
GUST_RATE = 0.3

FREE_KINEMATICS = (
    WingKinematics(0.0, differential_v=0.5),
    WingKinematics(0.0, differential_v=-1.0),
    WingKinematics(0.0, bias_v=1.5),
    WingKinematics(0.0, bias_v=-2.5),
    WingKinematics(0.0, split=0.1),
    WingKinematics(0.0, split=-0.15),
    WingKinematics(0.0, differential_v=0.5, bias_v=1.0, split=0.05),
)


@pytest.mark.slow
def test_no_false_events_on_free_stand_runs() -> None:
    trials = [
        StandTrial(v, c, 40)
        for v in (10.0, 11.0, 12.0, 14.0, 15.0)  # the drives the robot flies at
        for c in (1.5, 2.0, 2.3, 3.3, 4.0, 6.0, None)
    ]
    trials += [
        StandTrial(v, 3.3, 40, kinematics=dataclasses.replace(k, amplitude_v=v))
        for v in (11.0, 13.0, 15.0)
        for k in FREE_KINEMATICS
    ]
    results = run_trials(trials, workers=WORKERS, seed=12, progress=False)
    seconds = sum(r.duration_s for r in results)
    false_collisions = [(r.trial, collisions(r)) for r in results if collisions(r)]
    false_gusts = sum(len(gusts(r)) for r in results)
    print(
        f"free stand: {len(results)} runs, {seconds:.1f} s, false collisions: "
        f"{len(false_collisions)}, false gusts: {false_gusts}"
    )
    assert not false_collisions
    # the hand-set gust rule reads some of the realistic current's slow swings (the winding
    # warming, the wings' variability) as gusts: about one run in two
    assert false_gusts < len(results)


@pytest.mark.slow
def test_gusts_are_gusts_and_never_collisions() -> None:
    # 40/40 since the free currents follow the sensed clearance (out of ground effect at
    # 8 V they sat near the strike shape's level and reset every confirmation)
    trials = [
        StandTrial(v, c, 80, wind_from=side, wind_start_s=1.0, wind_duration_s=1.0)
        for v in (10.0, 11.0, 12.0, 14.0, 15.0)  # the drives the robot flies at
        for c in (3.3, None)
        for side in ("front", "back", "left", "right")
    ]
    results = run_trials(trials, workers=WORKERS, seed=13, progress=False)
    # at most one trial with a collision (the stand's strike model flags 0.1 % [0.0, 0.5]
    # of free wingbeats: one trial of 40 here, before its gust)
    struck = [(r.trial, r.events) for r in results if collisions(r)]
    assert len(struck) <= 1, struck
    classified = 0
    for r in results:
        start, end = r.trial.wind_start_s, r.trial.wind_start_s + r.trial.wind_duration_s
        events = [e for e in gusts(r) if start < e.t_s < end + 0.2]  # while it blows
        if events and all(e.side.value == r.trial.wind_from for e in events):
            classified += 1
    rate = classified / len(results)
    print(f"gusts: {classified}/{len(results)} classified as gusts from the right side")
    assert rate >= GUST_RATE


def test_clearance_estimate_in_the_ground_effect_band() -> None:
    trials = [
        StandTrial(v, c, 30)
        for v in (9.0, 10.0, 12.0)
        for c in (2.0, 2.3, 2.5, 2.8, 3.0, 3.3, 3.6, 4.0)
    ]
    results = run_trials(trials, workers=WORKERS, seed=14, progress=False)
    errors = []
    for r in results:
        truth = r.trial.clearance_chords
        est = r.estimate
        assert est is not None
        if truth >= 3.8 and est.clearance_chords is None:  # the curve flattens out there
            assert est.ceiling_chords < truth + 0.3
            continue
        if truth >= 2.3:
            assert est.clearance_chords is not None, r.trial
            errors.append(est.clearance_chords - truth)
        else:  # below the drag minimum the curve is within ~1 % of its lowest: too low
            assert est.state is ClearanceState.TOO_LOW, r.trial
            assert est.ambiguous or est.clearance_chords < 2.6, r.trial
        band = ClearanceState.TOO_LOW if truth < 2.8 else ClearanceState.IN_BAND
        if truth > 3.8:
            band = ClearanceState.TOO_HIGH
        if abs(truth - 2.8) > 0.05 and truth != 2.0:
            assert est.state is band, (r.trial, est.state)
    errors = np.abs(errors)
    print(f"clearance 2-4 c̄: mean |error| {errors.mean():.3f} c̄, max {errors.max():.3f} c̄")
    assert errors.max() < 0.5  # 1 cm: the terrain map's target
    assert errors.mean() < 0.15


# --- units ------------------------------------------------------------------------------------
def test_direction_values() -> None:
    assert [d.value for d in Direction] == list(DIRECTIONS)
    assert Direction.of(frozenset(Wing), HalfStroke.FORWARD) is Direction.FRONT
    assert Direction.of(frozenset({Wing.RIGHT}), HalfStroke.BACKWARD) is Direction.BACK_RIGHT
    for d in Direction:
        assert Direction.of(d.wings, d.sweep) is d
    assert [s.value for s in ClearanceState] == ["too_high", "in_band", "too_low"]
    assert {s.value for s in WindSide} == {"front", "back", "left", "right"}


def _stats(index: int, halves: dict[tuple[Wing, HalfStroke], float], volts=12.0) -> WingbeatStats:
    period = 1 / 34
    t0 = index * period
    wings = []
    for wing in Wing:
        f, b = halves[wing, HalfStroke.FORWARD], halves[wing, HalfStroke.BACKWARD]
        wings.append(
            WingStats(
                t0,
                t0 + period,
                0.5 * (f + b),
                HalfStrokeStats(f, 2 * f, period / 2),
                HalfStrokeStats(b, 2 * b, period / 2),
                volts,
                0.0,
            )
        )
    return WingbeatStats(index, t0 + period, wings[0], wings[1])


def _free(bounds: WallBounds, volts=12.0) -> dict[tuple[Wing, HalfStroke], float]:
    return {(w, h): bounds.half(w, h).free_at_a(volts) for w in Wing for h in HalfStroke}


def test_strike_confirmation_and_episodes() -> None:
    bounds = WallBounds.default()
    free = _free(bounds)
    struck = dict(free)
    for wing in Wing:  # a wall ahead loads the backward half-stroke most (calibrated)
        struck[wing, HalfStroke.BACKWARD] = 1.3 * bounds.bound_a(wing, HalfStroke.BACKWARD, 12.0)
        # ...and the forward one less: a strike's lopsided shape
        fwd = bounds.bound_a(wing, HalfStroke.FORWARD, 12.0) - free[wing, HalfStroke.FORWARD]
        struck[wing, HalfStroke.FORWARD] = free[wing, HalfStroke.FORWARD] + 0.6 * fwd
    detector = StrikeDetector(bounds)
    # one touch is not enough; a second within the window confirms (the paper's several
    # strikes at a spot)
    pattern = [free] * 3 + [struck] + [free] * 20
    assert not [e for k, h in enumerate(pattern) for e in detector.update(_stats(k, h))]
    events = [e for k in range(24, 30) for e in detector.update(_stats(k, struck))]
    assert [e.direction for e in events] == [Direction.FRONT]
    assert events[0].wingbeat == 24 and events[0].half_stroke is HalfStroke.BACKWARD
    for k in range(30, 36):  # quiet long enough: the episode ends, its hits are spent
        assert not detector.update(_stats(k, free))
    assert not detector.update(_stats(36, struck))  # a new episode needs two strikes again
    # a rise of both half-strokes alike (a change of ground clearance) is no strike
    both = _at_rise(bounds, dict.fromkeys(free, 1.3), 12.0)
    assert not [e for k in range(80, 90) for e in detector.update(_stats(k, both))]
    detector = StrikeDetector(bounds)
    left_back = dict(free)
    left_back[Wing.LEFT, HalfStroke.FORWARD] *= 1.25
    left_back[Wing.LEFT, HalfStroke.BACKWARD] *= 1.06
    events = [e for k in range(40, 44) for e in detector.update(_stats(k, left_back))]
    assert [e.direction for e in events] == [Direction.BACK_LEFT]
    assert json_ok(events[0])


STILL = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))  # the gyro's rates: a body not turning


def _at_rise(bounds: WallBounds, rises: dict, volts=9.0) -> dict[tuple[Wing, HalfStroke], float]:
    """Half-stroke currents at the given rises ρ (0 free, 1 at the strike bound)."""
    free = _free(bounds, volts)
    return {
        pair: free[pair] + rises.get(pair, 0.0) * (bounds.bound_a(*pair, volts) - free[pair])
        for pair in free
    }


def test_in_flight_a_gust_plateau_is_no_strike_and_a_touch_is() -> None:
    """A gust lifts one half-stroke over ten wingbeats onto a plateau at the strike bound (as
    the gust from behind on the right does at 9 V in examples/gusty-hover.toml): no strike in
    flight, where the same wingbeats without the plateau rule confirm one; single-wingbeat
    touches from calm flight, and a wing pressed far beyond its bound, still confirm."""
    bounds = WallBounds.default()
    lb, lf = (Wing.LEFT, HalfStroke.BACKWARD), (Wing.LEFT, HalfStroke.FORWARD)
    ramp = [{lb: min(1.1, 0.1 * k), lf: 0.3} for k in range(40)]
    gust = [{}] * 120 + ramp + [{}] * 10

    def events(detector, pattern):
        return [
            e
            for k, rises in enumerate(pattern)
            for e in detector.update(_stats(k, _at_rise(bounds, rises), 9.0), STILL)
        ]

    assert not events(StrikeDetector(bounds), gust)
    without_rule = StrikeParams(min_jump=-10.0)
    assert events(StrikeDetector(bounds, params=without_rule), gust)  # without the rule: false
    touch = {lb: 1.2, lf: -0.3}
    touches = [{}] * 120 + [touch] + [{}] * 19 + [touch] + [{}] * 5
    assert len(events(StrikeDetector(bounds), touches)) == 1
    pressed = [{}] * 120 + [{lb: 2.5, lf: 0.8}] * 12
    assert len(events(StrikeDetector(bounds), pressed)) == 1


def _rises(lf, lb, rf, rb) -> dict[tuple[Wing, HalfStroke], float]:
    f, b = HalfStroke.FORWARD, HalfStroke.BACKWARD
    return {(Wing.LEFT, f): lf, (Wing.LEFT, b): lb, (Wing.RIGHT, f): rf, (Wing.RIGHT, b): rb}


def test_strikes_in_free_flight_gust_from_the_side_and_balance() -> None:
    # medians of the touching wingbeat, flown into walls (collision.py): the left wing alone
    touch_left = _rises(-0.4, 1.1, 0.8, -0.45)
    assert struck_in_flight(touch_left, Wing.LEFT)
    assert not struck_in_flight(touch_left, Wing.RIGHT)  # rocked up, not at the bound
    assert balance(touch_left) > 1.0  # the left wing's halves lopsided the other way
    # a touch flown backward: the other half falls further; the mirrored wing allows it
    assert struck_in_flight(_rises(-1.1, 1.7, 2.1, -1.35), Wing.LEFT)
    # a harder touch recoils harder: a robot carrying 7 g flown backward into a wall with
    # both wings (its first touch, replayed), the other halves falling past -0.5
    deep = _rises(1.89, -0.72, 2.0, -0.77)
    assert all(struck_in_flight(deep, w, recoil=True) for w in Wing)
    assert not struck_in_flight(deep, Wing.LEFT)  # on the stand: no recoil
    low = _rises(0.9, -0.72, 0.95, -0.77)
    assert not struck_in_flight(low, Wing.LEFT, recoil=True)  # below the bound
    assert not strike_shaped(1.2, -0.9, recoil=True)  # too deep a fall for a rise this small
    # the same robot's later touches of that wall fell to -0.6 of the rise (replayed)
    assert struck_in_flight(_rises(1.68, -1.01, -0.04, -0.51), Wing.LEFT, recoil=True)
    assert not strike_shaped(1.68, -1.2, recoil=True)
    # both wings lopsided the same way with a deep fall (a pitch input): no strike
    pitch = _rises(1.1, -1.4, 1.4, -1.4)
    assert not any(struck_in_flight(pitch, w, recoil=True) for w in Wing)
    # a gust from the side loads one wing and unloads the other on both halves
    gust = _rises(1.4, -0.06, -1.9, -0.35)
    assert not struck_in_flight(gust, Wing.LEFT)
    # the stand's strike shape (the other half rises too), other wing at rest
    assert struck_in_flight(_rises(0.6, 1.3, 0.0, 0.02), Wing.LEFT)
    assert abs(balance(_rises(0.3, 0.7, 0.2, 0.75))) < 0.2  # both wings alike


def _touch_gyro(k: int) -> tuple[float, float, float, float]:
    """Gyro sample k (1 kHz) of a flight touched at 1.0 s: a wingbeat-period ripple of the
    yaw rate, then +2 rad/s of yaw from the touch on for 15 ms (the struck wing pushed back,
    in the wingbeat's first half) and a roll of -1.5 rad/s from 60 to 120 ms."""
    t = k * 0.001
    yaw = 0.2 + 0.5 * math.sin(2.0 * math.pi * 34.0 * t)
    if 1.001 <= t < 1.016:
        yaw += 2.0
    roll = 0.1 - (1.5 if 1.06 <= t < 1.12 else 0.0)
    return t, roll, 0.5, yaw


def test_body_rates_over_a_window_and_a_wingbeat() -> None:
    body = BodyRates()
    assert body.mean_rad_s(0.0, 1.0) is None and body.wingbeat_rates(0.5, 0.53) is None
    for k in range(2200):
        body.add(*_touch_gyro(k))
    assert body.mean_rad_s(0.5, 0.9) == pytest.approx((0.1, 0.5, 0.2), abs=0.03)
    now, before = body.wingbeat_rates(0.6, 0.6 + 1.0 / 34.0)  # over whole ripple periods
    assert now == pytest.approx((0.1, 0.5, 0.2), abs=0.03)
    assert before == pytest.approx(now, abs=0.03)


def test_motion_capture_velocity_in_the_heading_frame() -> None:
    motion = MotionHistory()
    assert motion.velocity_m_s(0.0, 1.0) is None
    heading = math.pi / 2  # facing world +y
    for k in range(100):  # 100 Hz, moving along world +y at 0.2 m/s: straight ahead
        motion.add(0.01 * k, 1.0, 0.2 * 0.01 * k, heading)
    assert motion.velocity_m_s(0.2, 0.5) == pytest.approx([0.2, 0.0], abs=1e-9)
    assert motion.velocity_m_s(0.2, 0.205) is None  # one sample there
    assert yaw_of_quat(math.cos(heading / 2), 0.0, 0.0, math.sin(heading / 2)) == pytest.approx(
        heading
    )


def _touched_perception(model=None) -> Perception:
    """A perception fed the gyro of a touch at 1.0 s, the accelerometer of the wall's push
    back (-3 m/s² along body x for 15 ms from 1.001 s) and motion capture of a robot at
    0.1 m/s ahead that is pushed back to -0.1 m/s from 1.01 s, holding a collision event
    whose first counted wingbeat ended at 1.03 s."""
    perception = Perception(direction_model=model)
    event = CollisionEvent(1.12, Direction.FRONT, 1.5, HalfStroke.FORWARD, 30, 1.03, 0.0)
    perception._pending = [(event, 1 / 34)]
    x = 0.0
    for k in range(1400):
        perception.body.add(*_touch_gyro(k))
        perception.force.add(k * 0.001, -3.0 if 1001 <= k < 1016 else 0.0, 0.0, 9.81)
        if k % 5 == 0:  # 200 Hz
            x += (0.1 if k < 1010 else -0.1) * 0.005
            perception.motion.add(k * 0.001, x, 0.0, 0.0)
    return perception


def test_a_collision_goes_out_once_the_bodys_response_is_in_with_its_features() -> None:
    perception = _touched_perception()
    out = 1.03 + span_wingbeats(DirectionParams()) / 34
    assert perception._release(out - 0.002) == []  # held: the response is not in yet
    (released,) = perception._release(out + 0.001)
    names = list(DIRECTION_FEATURES)
    values = dict(zip(names, released.direction_features, strict=True))
    # the yaw departs in the first half of the impact's wingbeat (0.971-1.0 s is the second
    # half of the one before): +2 rad/s for 15 of its 14.7 ms
    assert values["yaw_rate_half_2"] == pytest.approx(2.0, abs=0.25)
    assert abs(values["yaw_rate_half_1"]) < 0.2
    assert values["roll_rate_3"] < -1.0  # the roll that followed, in the second wingbeat after
    # the push, in the same half-wingbeat, and over the wingbeat that holds it
    assert values["accel_x_half_2"] == pytest.approx(-3.0, abs=0.25)
    assert abs(values["accel_x_half_1"]) < 0.2 and abs(values["accel_y_half_2"]) < 1e-9
    assert values["accel_x_0"] == pytest.approx(-3.0 * 15 / 29.4, abs=0.2)
    assert values["velocity_x_m_s"] == pytest.approx(0.1, abs=0.01)
    assert values["velocity_change_x_m_s"] == pytest.approx(-0.2, abs=0.02)
    assert values["sweep_sign"] == 1.0
    assert released.direction is Direction.FRONT and released.direction_probability is None
    # at the end of a recording a held event goes out with what the sensors covered
    perception = _touched_perception()
    (flushed,) = perception.flush()
    assert flushed.direction_features is not None and perception._pending == []


def test_the_direction_model_decides_the_direction_and_drops_what_it_finds_no_wall_in() -> None:
    n = len(DIRECTION_FEATURES)

    def model(winner: str) -> DirectionModel:
        intercepts = np.array([5.0 if c == winner else 0.0 for c in DIRECTION_CLASSES])
        weights = np.zeros((len(DIRECTION_CLASSES), n))
        return DirectionModel(np.zeros(n), np.ones(n), weights, intercepts)

    (released,) = _touched_perception(model("back-left")).flush()
    assert released.direction is Direction.BACK_LEFT
    assert released.direction_probability == pytest.approx(np.exp(5) / (np.exp(5) + 6), rel=1e-6)
    assert event_json(released)["direction_probability"] == pytest.approx(0.961, abs=1e-3)
    dropping = _touched_perception(model("none"))
    assert dropping.flush() == [] and len(dropping.dropped_events) == 1


def test_touches_while_the_drive_changes_sharply_are_judged_and_the_step_modelled() -> None:
    bounds = WallBounds.default()
    free = _free(bounds)
    struck = dict(free)
    for wing in Wing:
        struck[wing, HalfStroke.BACKWARD] = 1.3 * bounds.bound_a(wing, HalfStroke.BACKWARD, 12.0)
        fwd = bounds.bound_a(wing, HalfStroke.FORWARD, 12.0) - free[wing, HalfStroke.FORWARD]
        struck[wing, HalfStroke.FORWARD] = free[wing, HalfStroke.FORWARD] + 0.6 * fwd

    def answering(k: int, halves, bias_v: float, apart_v: float = 0.3) -> WingbeatStats:
        """The controller answering: the bias jumps, the wings' amplitudes part."""
        stats = _stats(k, halves)
        return dataclasses.replace(
            stats,
            left=dataclasses.replace(stats.left, amplitude_v=12.0 + apart_v / 2, bias_v=bias_v),
            right=dataclasses.replace(stats.right, amplitude_v=12.0 - apart_v / 2, bias_v=bias_v),
        )

    detector = StrikeDetector(bounds, model=FlightModel.none())
    for k in range(150):
        detector.update(_stats(k, free))
    events = [
        e for k, b in ((150, 1.5), (152, -0.5)) for e in detector.update(answering(k, struck, b))
    ]
    assert [(e.direction, e.wingbeat) for e in events] == [(Direction.FRONT, 152)]
    assert detector.last_features[FEATURES.index("bias_step_v")] == pytest.approx(-2.0)
    assert detector.last_features[FEATURES.index("differential_v")] == pytest.approx(0.3)
    # a bias step that raises the backward half-strokes looks like a strike of both wings;
    # a model that knows what the step does takes it out
    k = FEATURES.index("bias_step_v")
    coef = {p: tuple(0.0 for _ in FEATURES) for p in FlightModel.none().coefficients}
    raised = dict(free)
    for wing in Wing:
        values = [0.0] * len(FEATURES)
        values[k] = -0.65  # ρ per V: a −2 V step raises the backward half-strokes by 1.3
        coef[wing, HalfStroke.BACKWARD] = tuple(values)
        margin = bounds.half(wing, HalfStroke.BACKWARD).margin_a(12.0, bounds.bound_fraction)
        raised[wing, HalfStroke.BACKWARD] = free[wing, HalfStroke.BACKWARD] + 1.3 * margin
    steps = ((free, 1.5), (raised, -0.5), (free, 1.5), (raised, -0.5))
    stepping = [answering(k, h, b, 0.0) for k, (h, b) in enumerate(steps, 150)]
    for model, expected in (
        (FlightModel.none(), 1),
        (dataclasses.replace(FlightModel.none(), coefficients=coef), 0),
    ):
        detector = StrikeDetector(bounds, model=model)
        for j in range(150):
            detector.update(_stats(j, free))
        still = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))  # a gyro that sees no turning
        assert len([e for st in stepping for e in detector.update(st, still)]) == expected


def test_hits_of_different_wings_and_sweeps_confirm_together() -> None:
    bounds = WallBounds.default()
    free = _free(bounds)
    detector = StrikeDetector(bounds, model=FlightModel.none())
    left_fwd, right_back = dict(free), dict(free)
    left_fwd[Wing.LEFT, HalfStroke.BACKWARD] = 1.3 * bounds.bound_a(
        Wing.LEFT, HalfStroke.BACKWARD, 12.0
    )
    right_back[Wing.RIGHT, HalfStroke.FORWARD] = 1.3 * bounds.bound_a(
        Wing.RIGHT, HalfStroke.FORWARD, 12.0
    )
    pattern = [free] * 3 + [left_fwd] + [free] * 10 + [right_back] + [free] * 3
    events = [e for k, h in enumerate(pattern) for e in detector.update(_stats(k, h))]
    assert len(events) == 1 and events[0].wingbeat == 14
    assert events[0].impact_t_s == pytest.approx(_stats(3, free).t_s)  # the first hit's


def test_the_in_flight_model_takes_out_the_body_rotation() -> None:
    """A yaw rate moves current between the half-strokes, one wing's one way and the
    other's the other way, like a touch of one wing; the model predicts it."""
    bounds = WallBounds.default()
    free = _free(bounds)
    yawing = dict(free)
    for wing, sign in ((Wing.LEFT, 1.0), (Wing.RIGHT, -1.0)):
        for half, h in ((HalfStroke.FORWARD, 1.0), (HalfStroke.BACKWARD, -0.3)):
            margin = bounds.half(wing, half).margin_a(12.0, bounds.bound_fraction)
            yawing[wing, half] = free[wing, half] + sign * h * 1.2 * margin
    coef = {}
    for wing, sign in ((Wing.LEFT, 1.0), (Wing.RIGHT, -1.0)):
        for half, h in ((HalfStroke.FORWARD, 1.0), (HalfStroke.BACKWARD, -0.3)):
            values = [0.0] * len(FEATURES)
            values[FEATURES.index("previous_yaw_rate_rad_s")] = sign * h * 1.2
            coef[wing, half] = tuple(values)
    model = dataclasses.replace(FlightModel.none(), coefficients=coef)
    rates = ((0.0, 0.0, 1.0), (0.0, 0.0, 1.0))  # 1 rad/s of yaw, this wingbeat and the last
    for m, expected in ((FlightModel.none(), True), (model, False)):
        detector = StrikeDetector(bounds, model=m)
        for k in range(150):  # a settled baseline
            detector.update(_stats(k, free))
        events = [e for k in range(150, 154) for e in detector.update(_stats(k, yawing), rates)]
        assert bool(events) is expected
        assert detector.last_features[FEATURES.index("yaw_rate_rad_s")] == 1.0


def json_ok(event) -> bool:
    entry = event_json(event)
    return entry["kind"] == "collision" and entry["direction"] == event.direction.value


def test_ground_detector_states_and_estimate() -> None:
    cal = GroundCalibration.default()
    detector = GroundDetector(cal)
    events = []
    for k, h in enumerate([3.3] * 8 + [2.5] * 8 + [6.0] * 8):
        i = {w: cal.current_at_a(w, 12.0, h) for w in Wing}
        halves = {(w, s): i[w] for w in Wing for s in HalfStroke}
        events += detector.update(_stats(k, halves))
        if h == 2.5 and detector.estimate is not None and detector.state is ClearanceState.TOO_LOW:
            assert detector.estimate.clearance_chords == pytest.approx(2.5, abs=0.02)
    states = [e.state for e in events]
    assert states[:2] == [ClearanceState.IN_BAND, ClearanceState.TOO_LOW]
    assert states[-1] is ClearanceState.TOO_HIGH  # (the running mean may cross the band)
    assert isinstance(events[0], GroundEvent) and events[0].previous is None
    assert events[0].estimate.clearance_chords == pytest.approx(3.3, abs=0.02)
    assert events[-1].estimate.clearance_chords is None  # 6 c̄: above the ceiling
    assert event_json(events[1])["clearance_chords"] == pytest.approx(2.5, abs=0.02)


CEILING = GroundParams().ceiling_fraction


def test_invert_curve() -> None:
    h = np.linspace(1.5, 8.0, 66)
    c = 1.0 - 0.05 * np.exp(-0.5 * ((h - 2.3) / 0.75) ** 2) * (h < 5.5)
    reading = invert_curve(h, c, float(np.interp(3.0, h, c)), CEILING)
    assert reading.clearance_chords == pytest.approx(3.0, abs=0.01)
    assert reading.minimum_chords == pytest.approx(2.3, abs=0.1)
    assert reading.alternative_chords == pytest.approx(1.6, abs=0.02)
    assert reading.slope_a_per_chord > 0.0
    far = invert_curve(h, c, 0.9999, CEILING)
    assert far.clearance_chords is None and far.ceiling_chords > 3.5
    bottom = invert_curve(h, c, 0.9, CEILING)
    assert bottom.clearance_chords == pytest.approx(bottom.minimum_chords)


def test_flight_software_never_imports_the_simulator() -> None:
    root = Path(flapnav.flight.__file__).parent
    for path in sorted(root.glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            for name in names:
                assert not name.startswith("flapnav.sim"), (path.name, name)
                assert not name.startswith("flapnav.experiments"), (path.name, name)
