"""Streaming wingbeat statistics (flapnav.flight.wingbeat): filter, phase, half-strokes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from flapnav.flight.waveform import WingKinematics, wing_voltages
from flapnav.flight.wingbeat import (
    HalfStroke,
    LowPass,
    Wing,
    WingbeatTracker,
    low_pass_sections,
)
from flapnav.frames import MotorCommand
from flapnav.params import RobotParams
from flapnav.sim.kernel import COL
from flapnav.sim.rig import StandConfig, stand_plant

F_HZ = 34.0


def synthetic(
    times: np.ndarray,
    kinematics: WingKinematics,
    current=lambda v: 0.2 + 0.01 * v,
):
    """Feed voltages from the drive waveform and currents ``current(voltage)`` (per wing)."""
    tracker = WingbeatTracker()
    out = []
    for t in times:
        vl, vr = wing_voltages(t, F_HZ, kinematics)
        stats = tracker.update(t, vl, vr, current(vl), current(vr))
        if stats is not None:
            out.append(stats)
    return out


def test_filter_is_the_scipy_butterworth_design() -> None:
    ((b0, b1, b2, a1, a2),) = low_pass_sections(2000, 200.0, 2)
    sos = signal.butter(2, 200.0, fs=2000.0, output="sos")[0]
    np.testing.assert_allclose((b0, b1, b2, 1.0, a1, a2), sos, rtol=1e-12)
    lp = LowPass(200.0, 2)
    x = np.random.default_rng(0).standard_normal(4000)
    ours = [lp.step(v, 5e-4) for v in x]
    zi = signal.sosfilt_zi(signal.butter(2, 200.0, fs=2000.0, output="sos")) * x[0]
    ref, _ = signal.sosfilt(signal.butter(2, 200.0, fs=2000.0, output="sos"), x, zi=zi)
    np.testing.assert_allclose(ours, ref, atol=1e-12)


def test_filter_passes_the_wingbeat_and_rejects_noise() -> None:
    t = np.arange(4000) * 5e-4
    for f_hz, low, high in ((34.0, 0.98, 1.02), (600.0, 0.0, 0.15)):
        lp = LowPass(200.0, 2)
        y = np.array([lp.step(math.sin(2 * math.pi * f_hz * tk), 5e-4) for tk in t])
        amplitude = 0.5 * (y[2000:].max() - y[2000:].min())
        assert low <= amplitude <= high, f_hz


def test_boundaries_and_half_strokes_follow_the_waveform() -> None:
    t = np.arange(1, 2 * 2000) * 5e-4
    stats = synthetic(t, WingKinematics(10.0))
    assert len(stats) >= 60
    # the causal 200 Hz filter delays the 34 Hz current: its response there
    _, h = signal.sosfreqz(signal.butter(2, 200.0, fs=2000.0, output="sos"), [F_HZ], fs=2000.0)
    lag = abs(h[0]) * math.cos(np.angle(h[0]))
    for s in stats[2:]:
        assert s.period_s == pytest.approx(1 / F_HZ, rel=1e-3)
        for w in (s.left, s.right):
            assert w.amplitude_v == pytest.approx(10.0, rel=2e-3)
            assert abs(w.bias_v) < 5e-3
            # current = 0.2 + 0.01·v: half means 0.2 ± 0.01·(2/π)·10, through the filter
            assert w.forward.mean_current_a == pytest.approx(0.2 + 0.2 / math.pi * lag, abs=2e-4)
            assert w.backward.mean_current_a == pytest.approx(0.2 - 0.2 / math.pi * lag, abs=2e-4)
            assert w.mean_current_a == pytest.approx(0.2, abs=2e-4)
            assert w.forward.peak_current_a == pytest.approx(0.3, abs=2e-3)
            assert w.forward.duration_s == pytest.approx(0.5 / F_HZ, rel=2e-3)
        # the forward sweep starts where the voltage crosses zero upward (phase 0.75)
        phase = (s.left.t_start_s * F_HZ) % 1.0
        assert phase == pytest.approx(0.75, abs=2e-3)


@pytest.mark.parametrize(
    "kinematics",
    [
        WingKinematics(12.0, bias_v=2.0),
        WingKinematics(12.0, bias_v=-3.0),
        WingKinematics(12.0, split=0.12),
        WingKinematics(11.0, differential_v=1.5, bias_v=1.0, split=-0.1),
    ],
)
def test_bias_split_and_differential(kinematics: WingKinematics) -> None:
    k = kinematics.clipped()
    t = np.arange(1, 2000) * 5e-4
    stats = synthetic(t, kinematics)
    assert len(stats) >= 28
    for s in stats[2:]:
        for wing, amplitude in ((s.left, k.amplitude_v + k.differential_v),
                                (s.right, k.amplitude_v - k.differential_v)):  # fmt: skip
            assert wing.amplitude_v == pytest.approx(amplitude, rel=5e-3)
            assert wing.bias_v == pytest.approx(k.bias_v, abs=5e-3)
            # whatever the split, the voltage is above its bias for half the period
            assert wing.forward.duration_s == pytest.approx(0.5 / F_HZ, rel=3e-3)
            assert wing.mean_current_a == pytest.approx(0.2 + 0.01 * k.bias_v, abs=3e-4)


def test_non_uniform_and_slow_sampling_give_the_same_statistics() -> None:
    kin = WingKinematics(12.0)
    uniform = synthetic(np.arange(1, 4000) * 5e-4, kin)
    jitter = np.cumsum(np.random.default_rng(3).uniform(0.25e-3, 0.75e-3, 4000))
    jittered = synthetic(jitter[jitter < 2.0], kin)
    slow = synthetic(np.arange(1, 2000) * 1e-3, kin)
    for other in (jittered, slow):
        a = np.array([s.left.forward.mean_current_a for s in uniform[3:50]])
        b = np.array([s.left.forward.mean_current_a for s in other[3:50]])
        assert len(b) == len(a)
        np.testing.assert_allclose(b, a, atol=2e-3)
        np.testing.assert_allclose([s.left.mean_current_a for s in other[3:50]], 0.2, atol=5e-4)


def test_noisy_voltage_gives_no_spurious_wingbeats() -> None:
    rng = np.random.default_rng(1)
    tracker = WingbeatTracker()
    count = 0
    for k in range(1, 4001):
        t = k * 5e-4
        vl, vr = wing_voltages(t, F_HZ, WingKinematics(10.0))
        vl += rng.normal(0.0, 0.2)
        vr += rng.normal(0.0, 0.2)
        count += tracker.update(t, vl, vr, 0.2, 0.2) is not None
    assert count == pytest.approx(2.0 * F_HZ - 1, abs=1)


def test_time_must_increase() -> None:
    tracker = WingbeatTracker()
    tracker.update(0.001, 1.0, 1.0, 0.1, 0.1)
    with pytest.raises(ValueError, match="increase"):
        tracker.update(0.001, 1.0, 1.0, 0.1, 0.1)


def test_forward_sweep_is_the_positive_voltage_half_on_the_stand() -> None:
    """Truth check (test only): during the half the tracker calls forward, the stroke angle
    rises (the wing sweeps toward the head)."""
    params = RobotParams()
    kin = WingKinematics(12.0, bias_v=1.0)
    tracker = WingbeatTracker()
    times, strokes, stats = [], [], []
    with stand_plant(StandConfig(12.0, 3.3), params, np.random.default_rng(0)) as plant:
        for _ in range(600):
            vl, vr = wing_voltages(plant.t_s, params.sim.flap_frequency_hz, kin)
            frame = plant.step(MotorCommand(vl, vr))
            times.append(frame.t_s)
            strokes.append(plant.row[COL["stroke_left_rad"]])
            s = tracker.update_frame(frame)
            if s is not None:
                stats.append(s)
    t, stroke = np.array(times), np.array(strokes)
    rate = np.gradient(stroke, t)
    for s in stats[3:]:
        w = s.wing(Wing.LEFT)
        fwd_end = w.t_start_s + w.half(HalfStroke.FORWARD).duration_s
        fwd = (t > w.t_start_s) & (t < fwd_end)
        bwd = (t > fwd_end) & (t < w.t_end_s)
        assert (rate[fwd] > 0).mean() > 0.9
        assert (rate[bwd] < 0).mean() > 0.9
