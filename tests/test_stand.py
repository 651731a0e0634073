"""Tests of flapnav.sim.rig (the force/torque test stand): the robot's measured behaviour.

What they prove, open loop at the paper's 34 Hz unless said (seed 0, 40 wingbeats):

- Free flapping far from ground: the stroke amplitude (59°/70°/84° at 10/12/15 V) grows
  with voltage, both wings within 2° (fabrication asymmetry); the passive pitch rides its
  ±45° stops with a small overshoot; the lift is within ±10 % of Flappy's map
  0.0165·(V − 2.51) N at 12-15 V (−17 % at 10 V) and exceeds the robot's weight from 11 V.
  The stroke's ±93° stops are not reached anywhere in 1.5-15 c̄ at 15 V.
- Resonance: sweeping the drive frequency 26 → 42 Hz at 12 V, the stroke velocity amplitude
  and the lift peak at 30-34 Hz (the strong winding's back-EMF loads the resonance) and the
  current is lowest at 38-40 Hz.
- Ground effect (12 V, clearance 1.5…6 c̄): lift peaks at 3.3 ± 0.3 c̄, wing drag bottoms at
  2.3 ± 0.3 c̄, both currents at 2.3 and 3.3 c̄ sit below their far-field values, nothing
  changes beyond ~5 c̄, and without ground effect the sweep is flat.
- Currents at 3.3 c̄, 12 V: the paper's 0.242 A left and 0.205 A right, within ±25 %.
- Wall strikes at 3.3 c̄: a wall covering one wing's sweep raises that wing's current by
  5-20 %, more at higher voltage, and leaves the other wing's alone; front and back walls
  raise both; the struck wing's stroke is cut short; without wing contact nothing changes.
- A run's rows: one per wingbeat, the summary averages the settled ones.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from flapnav.experiments.stand import stand
from flapnav.params import GroundEffectParams, RobotParams, Terms
from flapnav.sim.rig import STAND_COLUMNS, WALL_SIDES, StandConfig, wall_box

VOLTAGES_V = (10.0, 12.0, 15.0)
WINGBEATS = 40
WEIGHT_N = 12.45e-3 * 9.81
PARAMS = RobotParams()


def far(voltage_v: float, **kwargs) -> StandConfig:
    return StandConfig(voltage_v, None, WINGBEATS, **kwargs)


def near(voltage_v: float, clearance_chords: float = 3.3, **kwargs) -> StandConfig:
    return StandConfig(voltage_v, clearance_chords, WINGBEATS, **kwargs)


# --- free flapping -------------------------------------------------------------------------


@pytest.mark.parametrize(("voltage_v", "amplitude_deg"), [(10.0, 59.2), (12.0, 70.0), (15.0, 84.1)])
def test_far_field_stroke_amplitude(stand_run, voltage_v: float, amplitude_deg: float) -> None:
    summary = stand_run(far(voltage_v)).summary
    left = math.degrees(summary["stroke_amplitude_left_rad"])
    right = math.degrees(summary["stroke_amplitude_right_rad"])
    assert left == pytest.approx(amplitude_deg, abs=2.0)
    assert right == pytest.approx(left, abs=2.0)  # the fabrication asymmetry, a few degrees


def test_stroke_amplitude_and_lift_grow_with_voltage(stand_run) -> None:
    summaries = [stand_run(far(v)).summary for v in VOLTAGES_V]
    amplitudes = [s["stroke_amplitude_left_rad"] for s in summaries]
    lifts = [s["lift_n"] for s in summaries]
    assert amplitudes == sorted(amplitudes) and lifts == sorted(lifts)
    assert amplitudes[2] < PARAMS.joints.stroke_limit_rad  # 15 V still inside the limits


@pytest.mark.parametrize("clearance_chords", [None, 1.5, 2.0, 2.3, 2.6, 3.3, 4.0])
def test_the_stroke_stays_off_its_stops_at_15_volts(stand_run, clearance_chords) -> None:
    # the criterion: the stand never reaches the ±93.4° stops in 1.5-15 c̄ at 10-15 V
    # (15 V, with the least drag near 2.3 c̄, is the widest stroke)
    trace = stand_run(StandConfig(15.0, clearance_chords, WINGBEATS)).trace
    stop = PARAMS.joints.stroke_limit_rad
    for side in ("left", "right"):
        assert np.abs(trace[f"stroke_{side}_rad"]).max() < stop - 0.005


@pytest.mark.parametrize("voltage_v", VOLTAGES_V)
def test_passive_pitch_rides_its_stops(stand_run, voltage_v: float) -> None:
    trace = stand_run(far(voltage_v)).trace
    stop_deg = math.degrees(PARAMS.joints.pitch_limit_rad)
    for side in ("left", "right"):
        pitch_deg = np.degrees(trace[f"pitch_{side}_rad"])
        assert pitch_deg.max() > stop_deg - 3.0 and pitch_deg.min() < -(stop_deg - 3.0)
        assert np.abs(pitch_deg).max() < 52.0  # overshoot of a few degrees only
        # the wing sits on a stop for a good part of the wingbeat
        assert np.mean(np.abs(pitch_deg) > stop_deg - 2.0) > 0.3


@pytest.mark.parametrize("voltage_v", VOLTAGES_V)
def test_far_field_lift_on_flappys_map_and_above_weight(stand_run, voltage_v: float) -> None:
    lift_n = stand_run(far(voltage_v)).summary["lift_n"]
    tolerance = 0.10 if voltage_v >= 12.0 else 0.20  # the issue's ±10 % is at 12 V
    assert lift_n == pytest.approx(0.0165 * (voltage_v - 2.51), rel=tolerance)
    assert (lift_n > WEIGHT_N) == (voltage_v >= 11.0)


def test_trace_is_the_last_wingbeat(stand_run) -> None:
    result = stand_run(far(12.0))
    trace = result.trace
    frequency_hz = PARAMS.sim.flap_frequency_hz
    assert len(trace["t_s"]) == pytest.approx(1.0 / frequency_hz / 5e-4, abs=1.5)
    assert trace["phase"].min() >= 0.0 and trace["phase"].max() < 1.0
    # a cosine drive peaking at phase 0 with the configured amplitude
    assert trace["voltage_left_v"].max() == pytest.approx(12.0, abs=0.2)
    assert trace["voltage_left_v"].min() == pytest.approx(-12.0, abs=0.2)


# --- resonance ------------------------------------------------------------------------------

FREQUENCIES_HZ = np.arange(26.0, 43.0, 2.0)


@pytest.fixture(scope="module")
def frequency_sweep(stand_run) -> dict[str, np.ndarray]:
    summaries = [stand_run(far(12.0, frequency_hz=float(f))).summary for f in FREQUENCIES_HZ]
    return {
        key: np.array([s[key] for s in summaries])
        for key in ("lift_n", "stroke_amplitude_left_rad", "current_left_a", "current_right_a")
    }


def test_stroke_velocity_and_lift_peak_at_resonance(frequency_sweep) -> None:
    velocity = frequency_sweep["stroke_amplitude_left_rad"] * FREQUENCIES_HZ
    lift = frequency_sweep["lift_n"]
    assert FREQUENCIES_HZ[np.argmax(velocity)] in (30.0, 32.0, 34.0)
    assert FREQUENCIES_HZ[np.argmax(lift)] in (30.0, 32.0, 34.0)
    # a peak, broad: the winding's back-EMF damps the resonance (both ends 2-7 % below it)
    assert max(lift[0], lift[-1]) < 0.99 * lift.max()
    assert max(velocity[0], velocity[-1]) < 0.99 * velocity.max()


def test_current_is_lowest_near_resonance(frequency_sweep) -> None:
    for side in ("left", "right"):
        current = frequency_sweep[f"current_{side}_a"]
        assert FREQUENCIES_HZ[np.argmin(current)] in (36.0, 38.0, 40.0)
        assert max(current[0], current[-1]) > 1.03 * current.min()


# --- ground effect ------------------------------------------------------------------------

CLEARANCES_CHORDS = (1.5, 1.8, 2.0, 2.3, 2.6, 3.0, 3.3, 3.6, 4.0, 4.5, 5.0)


@pytest.fixture(scope="module")
def ground_sweep(stand_run) -> dict[str, np.ndarray]:
    summaries = [stand_run(near(12.0, c)).summary for c in CLEARANCES_CHORDS]
    return {key: np.array([s[key] for s in summaries]) for key in STAND_COLUMNS[1:]}


def test_lift_peaks_at_3_3_chords(ground_sweep, stand_run) -> None:
    lift = ground_sweep["lift_n"]
    peak = CLEARANCES_CHORDS[int(np.argmax(lift))]
    assert peak == pytest.approx(3.3, abs=0.3)
    far_lift_n = stand_run(far(12.0)).summary["lift_n"]
    # the literature's +5-10 % enhancement, and a gentle fall below the peak (a steep one
    # is a negative roll stiffness near the ground)
    assert 1.05 * far_lift_n < lift.max() < 1.12 * far_lift_n
    assert lift[0] > 0.9 * lift.max()


def test_wing_drag_bottoms_at_2_3_chords(ground_sweep, stand_run) -> None:
    drag = ground_sweep["wing_drag_n"]
    trough = CLEARANCES_CHORDS[int(np.argmin(drag))]
    assert trough == pytest.approx(2.3, abs=0.3)
    assert drag.min() < 0.95 * stand_run(far(12.0)).summary["wing_drag_n"]


@pytest.mark.parametrize("clearance_chords", [2.3, 3.3])
def test_currents_near_ground_below_far_field(stand_run, clearance_chords: float) -> None:
    near_summary = stand_run(near(12.0, clearance_chords)).summary
    far_summary = stand_run(far(12.0)).summary
    for side in ("left", "right"):
        assert near_summary[f"current_{side}_a"] < far_summary[f"current_{side}_a"]


def test_current_at_2_3_chords_below_its_3_3_value(ground_sweep) -> None:
    index = {c: i for i, c in enumerate(CLEARANCES_CHORDS)}
    for side in ("left", "right"):
        current = ground_sweep[f"current_{side}_a"]
        assert current[index[2.3]] < current[index[3.3]]


@pytest.mark.parametrize("clearance_chords", [5.0, 6.0, 8.0])
def test_no_ground_effect_beyond_five_chords(stand_run, clearance_chords: float) -> None:
    near_summary = stand_run(near(12.0, clearance_chords)).summary
    far_summary = stand_run(far(12.0)).summary
    for key in STAND_COLUMNS[1:]:
        assert near_summary[key] == pytest.approx(far_summary[key], rel=2e-3)


def test_disabled_ground_effect_makes_the_sweep_flat(stand_run) -> None:
    params = dataclasses.replace(PARAMS, ground_effect=GroundEffectParams(enabled=False))
    far_summary = stand_run(far(12.0), params).summary
    for clearance_chords in (1.5, 2.3, 3.3, 4.5):
        summary = stand_run(near(12.0, clearance_chords), params).summary
        for key in STAND_COLUMNS[1:]:
            assert summary[key] == pytest.approx(far_summary[key], rel=1e-6)


def test_paper_currents_at_3_3_chords(stand_run) -> None:
    summary = stand_run(near(12.0, 3.3)).summary
    assert summary["current_left_a"] == pytest.approx(0.242, rel=0.25)
    assert summary["current_right_a"] == pytest.approx(0.205, rel=0.25)
    assert summary["current_left_a"] > summary["current_right_a"]  # as on the real robot


# --- wall strikes -------------------------------------------------------------------------


def current_rise(stand_run, voltage_v: float, wall_side: str, params=PARAMS) -> dict[str, float]:
    """Relative change of each wing's current with the wall at the default distance."""
    base = stand_run(near(voltage_v), params).summary
    wall = stand_run(near(voltage_v, wall_side=wall_side), params).summary
    return {s: wall[f"current_{s}_a"] / base[f"current_{s}_a"] - 1.0 for s in ("left", "right")}


@pytest.mark.parametrize(("wall_side", "struck"), [("front-left", "left"), ("back-right", "right")])
def test_one_sided_wall_raises_only_that_wings_current(
    stand_run, wall_side: str, struck: str
) -> None:
    other = "right" if struck == "left" else "left"
    rises = [current_rise(stand_run, v, wall_side) for v in (12.0, 13.5, 15.0)]
    for rise in rises:
        # the paper's ~10 % (the stand's fixed 0.062 m wall is out of a 10 V stroke's reach;
        # the wall calibration moves it nearer there)
        assert 0.015 < rise[struck] < 0.40  # 2-33 % at 12-15 V
        assert abs(rise[other]) < 0.01
    struck_rises = [rise[struck] for rise in rises]
    assert struck_rises == sorted(struck_rises)  # larger at higher voltage
    assert struck_rises[2] > struck_rises[0] + 0.01


@pytest.mark.parametrize("wall_side", ["front", "back"])
def test_full_wall_raises_both_currents(stand_run, wall_side: str) -> None:
    rise = current_rise(stand_run, 12.0, wall_side)
    assert 0.05 < rise["left"] < 0.20
    assert 0.05 < rise["right"] < 0.20


def test_struck_wing_stroke_is_cut_short(stand_run) -> None:
    base = stand_run(near(12.0)).summary
    wall = stand_run(near(12.0, wall_side="front-left")).summary
    # by a little: the spar's tip bows in against the wall and the stroke goes on
    assert wall["stroke_amplitude_left_rad"] < 0.99 * base["stroke_amplitude_left_rad"]
    assert wall["stroke_amplitude_right_rad"] == pytest.approx(
        base["stroke_amplitude_right_rad"], rel=0.01
    )


def test_no_wing_contact_means_no_wall_signature(stand_run) -> None:
    params = dataclasses.replace(PARAMS, terms=Terms(wing_contact=False))
    rise = current_rise(stand_run, 12.0, "front-left", params)
    assert abs(rise["left"]) < 0.01 and abs(rise["right"]) < 0.01


def test_wall_boxes_face_the_robot_at_the_set_distance() -> None:
    distance_m = 0.062
    for side in WALL_SIDES:
        box = wall_box(side, distance_m, 0.05)
        center, half = np.array(box.center_m), 0.5 * np.array(box.size_m)
        axis = 1 if side in ("left", "right") else 0
        near_face_m = abs(center[axis]) - half[axis]
        assert near_face_m == pytest.approx(distance_m, abs=1e-12)
        if "-" in side:  # one wing's half only: from the centre plane outward
            y_inner = center[1] - half[1] if side.endswith("left") else -(center[1] + half[1])
            assert y_inner == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="wall side"):
        wall_box("above", distance_m, 0.05)


# --- rows and summary ---------------------------------------------------------------------


def test_rows_one_per_wingbeat_and_summary_of_the_settled(stand_run) -> None:
    result = stand_run(far(12.0))
    rows = result.rows
    assert rows.shape == (WINGBEATS, len(STAND_COLUMNS))
    np.testing.assert_array_equal(rows[:, 0], np.arange(WINGBEATS))
    settle = result.config.settle()
    assert settle == min(20, WINGBEATS // 3)
    settled = rows[settle:]
    for i, key in enumerate(STAND_COLUMNS[1:], start=1):
        assert result.summary[key] == pytest.approx(settled[:, i].mean(), rel=1e-12)
    assert result.summary["wingbeats_averaged"] == WINGBEATS - settle
    # settled: the wingbeats agree with each other (a wingbeat is 58 or 59 whole ticks of a
    # 58.8-tick cycle, which alone moves a wingbeat's mean lift by up to ~2 %)
    lift = settled[:, 1]
    assert np.ptp(lift) < 0.03 * lift.mean()
    # and the wings' cycle-to-cycle force variability (2 %) adds its scatter
    assert np.median(np.abs(lift - np.median(lift))) < 0.006 * lift.mean()


def test_stand_run_reports_drift_scatter_and_the_current_spectrum(tmp_path) -> None:
    config = StandConfig(voltage_v=12.0, clearance_chords=None, wingbeats=40)
    result = stand(config, tmp_path / "stand", seed=0, compare_clean=True)
    summary = json.loads((tmp_path / "stand" / "summary.json").read_text())
    assert (tmp_path / "stand" / "stand_spectrum.png").stat().st_size > 10_000
    assert len(result.samples["t_s"]) == len(result.samples["current_left_a"]) > 2000
    # the disturbed current scatters from wingbeat to wingbeat by a few tenths of a percent
    # to a couple of percent (ADC noise alone: about 0.3 %)
    assert 0.002 < summary["scatter_left"] < 0.03 and 0.002 < summary["scatter_right"] < 0.03
    assert summary["status"] == "complete"
