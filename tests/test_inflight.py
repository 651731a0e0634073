"""The in-flight current model: its fit, its file, and ``flapnav calibrate flight``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from flapnav.cli import main as cli
from flapnav.config import ConfigError
from flapnav.experiments.inflight import calibrate_flight, sortie_world
from flapnav.flight.inflight import FEATURES, PAIRS, FlightModel, features, fit_flight_model
from flapnav.flight.wingbeat import HalfStroke, HalfStrokeStats, Wing, WingbeatStats, WingStats


def _stats(amplitude_left_v: float, bias_v: float) -> WingbeatStats:
    half = HalfStrokeStats(0.2, 0.4, 0.015)
    left = WingStats(0.0, 0.03, 0.2, half, half, amplitude_left_v, bias_v)
    right = WingStats(0.0, 0.03, 0.2, half, half, 10.0, bias_v)
    return WingbeatStats(7, 0.03, left, right)


def test_features_of_a_wingbeat() -> None:
    rates = ((0.1, 0.2, 0.3), (0.4, 0.5, 0.6))
    values = features(_stats(10.5, 0.3), _stats(10.0, 0.1), rates)
    assert len(values) == len(FEATURES)
    assert values == pytest.approx((0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.5, 0.2))
    # without a gyro the rate terms are zero; the first wingbeat has no bias step
    assert features(_stats(10.0, 0.3), None, None) == (0.0,) * len(FEATURES)


def test_the_fit_recovers_the_coefficients_and_leaves_out_what_is_not_free() -> None:
    rng = np.random.default_rng(3)
    values = rng.normal(0.0, 1.0, (2000, len(FEATURES)))
    truth = rng.normal(0.0, 0.5, (len(FEATURES), len(PAIRS)))
    rises = 0.2 + values @ truth * 0.2 + rng.normal(0.0, 0.05, (2000, len(PAIRS)))
    rises[:50] += 5.0  # strikes: left out of the fit, else they would bias it
    model = fit_flight_model(values, rises, "test")
    for k, pair in enumerate(PAIRS):
        np.testing.assert_allclose(model.coefficients[pair], truth[:, k] * 0.2, atol=0.01)
        assert model.residual_rise[pair] == pytest.approx(0.05, rel=0.1)
        assert model.free_rise[pair] > model.residual_rise[pair]
    assert model.wingbeats < 2000
    predicted = model.predicted_rise(values[100])
    assert predicted[PAIRS[0]] == pytest.approx(float(values[100] @ truth[:, 0] * 0.2), abs=0.05)
    with pytest.raises(ValueError, match="free wingbeats"):
        fit_flight_model(values[:20], rises[:20])


def test_model_file_round_trip_and_errors(tmp_path: Path) -> None:
    default = FlightModel.default()
    assert default.wingbeats > 1000 and default.source.startswith("flapnav calibrate flight")
    path = tmp_path / "flight_model.json"
    default.save(path)
    assert FlightModel.load(path) == default
    data = json.loads(path.read_text())
    data["left"]["forward"]["coefficients"]["yaw_rate_rad_s"] = "fast"
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError) as err:
        FlightModel.load(path)
    assert (
        err.value.file == str(path) and err.value.key == "left.forward.coefficients.yaw_rate_rad_s"
    )
    data["features"] = ["yaw"]
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError, match="features"):
        FlightModel.load(path)
    assert FlightModel.none().predicted_rise([1.0] * len(FEATURES)) == dict.fromkeys(PAIRS, 0.0)


def test_the_default_model_has_the_yaw_rate_move_the_wings_half_strokes_apart() -> None:
    """A yaw rate speeds one wing's forward sweep through the air and slows its backward
    sweep, and the other wing's the other way round: opposite signs across wings and halves."""
    model = FlightModel.default()
    k = FEATURES.index("previous_yaw_rate_rad_s")
    f, b = HalfStroke.FORWARD, HalfStroke.BACKWARD
    left_f = model.coefficients[Wing.LEFT, f][k]
    assert np.sign(left_f) == -np.sign(model.coefficients[Wing.LEFT, b][k])
    assert np.sign(left_f) == -np.sign(model.coefficients[Wing.RIGHT, f][k])
    assert abs(left_f) > 0.1  # a tenth of the strike bound per rad/s of yaw rate
    assert all(model.residual_rise[p] < model.free_rise[p] for p in PAIRS)


@pytest.mark.slow
def test_calibrate_flight_flies_a_sortie_and_fits(tmp_path: Path) -> None:
    assert sortie_world(0).name != sortie_world(1).name
    fit = calibrate_flight(tmp_path / "fit", flights=1, workers=1, progress=False)
    assert (tmp_path / "fit" / "flight_model.png").stat().st_size > 10_000
    model = FlightModel.load(tmp_path / "fit" / "flight_model.json")
    assert model.wingbeats > 300
    assert np.mean([model.residual_rise[p] for p in PAIRS]) < np.mean(
        [model.free_rise[p] for p in PAIRS]
    )
    metrics = json.loads((tmp_path / "fit" / "sortie-0" / "metrics.json").read_text())
    assert metrics["status"] in ("reached_goal", "time_limit")  # it flew its sortie
    # the same sortie read back as a recording gives the same model
    again = tmp_path / "again"
    assert cli(["calibrate", "flight", "--logs", fit.recordings[0], "--out", str(again)]) == 0
    assert FlightModel.load(again / "flight_model.json").coefficients == model.coefficients


def test_calibrate_flight_bad_logs_exit_2_and_write_nothing(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "rec.csv"
    bad.write_text("t_s,voltage_left_v\n0,1\n")
    out = tmp_path / "out"
    assert cli(["calibrate", "flight", "--logs", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "rec.csv" in err[0]
    assert not out.exists()
