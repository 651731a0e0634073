"""The collision direction classifier: its file, the label files it is fitted from, how an
event is labelled, the fit, and the package's model and the report it was shipped with."""

from __future__ import annotations

import json

import numpy as np
import pytest

from flapnav.benchmark.score import touch_episodes
from flapnav.config import ConfigError
from flapnav.experiments.direction_fit import (
    LABEL_COLUMNS,
    direction_report,
    event_label,
    fit_direction_model,
    read_touch_labels,
)
from flapnav.flight.direction import CLASSES, FEATURES, NONE, DirectionModel
from flapnav.flight.events import CollisionEvent, Direction
from flapnav.flight.wingbeat import HalfStroke

WINGBEAT_S = 1.0 / 34.0


def _synthetic(n_per_class: int, rng: np.random.Generator) -> tuple[np.ndarray, list[str]]:
    """Events whose class shifts three features apart, with noise."""
    features, labels = [], []
    for k, name in enumerate(CLASSES):
        centre = np.zeros(len(FEATURES))
        centre[k % len(FEATURES)] = 3.0
        centre[(2 * k + 1) % len(FEATURES)] = -3.0
        features.append(centre + rng.normal(size=(n_per_class, len(FEATURES))))
        labels += [name] * n_per_class
    return np.concatenate(features), labels


@pytest.mark.parametrize("hidden", [0, 8])
def test_a_fitted_model_classifies_what_it_was_fitted_on_and_survives_its_file(hidden, tmp_path):
    rng = np.random.default_rng(3)
    x, y = _synthetic(80, rng)  # as many events a class as features
    x[::7, 5] = np.nan  # a sensor that gave nothing: its mean
    model = fit_direction_model(x, y, "test", hidden)
    x_new, y_new = _synthetic(20, np.random.default_rng(4))
    right = np.mean([model.classify(v)[0] == t for v, t in zip(x_new, y_new, strict=True)])
    assert right > 0.9
    model.save(tmp_path / "m.json")
    loaded = DirectionModel.load(tmp_path / "m.json")
    for v in x_new[:10]:
        np.testing.assert_allclose(loaded.probabilities(v), model.probabilities(v), rtol=1e-12)
    missing = x_new[0].copy()
    missing[:] = np.nan  # nothing measured: every feature at its mean
    assert loaded.probabilities(missing) == pytest.approx(loaded.probabilities(loaded.mean))
    assert sum(loaded.probabilities(x_new[0])) == pytest.approx(1.0)


def test_a_fit_needs_every_class():
    x, y = _synthetic(5, np.random.default_rng(0))
    keep = [i for i, label in enumerate(y) if label != "back"]
    with pytest.raises(ValueError, match="back"):
        fit_direction_model(x[keep], [y[i] for i in keep], "", 0)


def test_a_bad_model_file_names_the_key(tmp_path):
    model = fit_direction_model(*_synthetic(10, np.random.default_rng(1)), "", 4)
    doc = model.as_json()
    for key, value, message in (
        ("format", "flapnav.strike_model/1", "must be 'flapnav.direction_model/1'"),
        ("features", ["rise"], "must be"),
        ("hidden_biases", [0.0], "shape"),
        ("coefficients", [[1.0]], "shape"),
    ):
        path = tmp_path / f"{key}.json"
        path.write_text(json.dumps({**doc, key: value}))
        with pytest.raises(ConfigError, match=message) as err:
            DirectionModel.load(path)
        assert key in str(err.value)


def test_touch_episodes_from_the_truth():
    t = np.arange(0.0, 2.0, 0.0005)
    left, right = np.zeros_like(t), np.zeros_like(t)
    left[(t >= 0.5) & (t < 0.51)] = 1.0  # one wing, its next touch a wingbeat later: one run
    left[(t >= 0.54) & (t < 0.55)] = 1.0
    left[(t >= 1.2) & (t < 1.21)] = 1.0  # both wings, the right 20 ms after the left
    right[(t >= 1.22) & (t < 1.23)] = 1.0
    stroke = np.where(t < 1.0, 0.8, -0.8)  # ahead, then behind
    truth = {
        "t_s": t,
        "contact_wing_left": left,
        "contact_wing_right": right,
        "stroke_left_rad": stroke,
        "stroke_right_rad": stroke,
    }
    episodes = touch_episodes(truth)
    assert [e.touch.direction for e in episodes] == ["front-left", "back"]
    assert episodes[0].touch.t_s == pytest.approx(0.5)
    assert episodes[0].end_t_s == pytest.approx(0.5495)
    assert episodes[1].end_t_s == pytest.approx(1.2295)


def test_an_event_is_labelled_by_the_touch_under_its_first_counted_wingbeat():
    touches = [(1.00, 1.01, "front-left"), (3.0, 3.2, "back")]

    def event(impact):
        return CollisionEvent(impact + 0.1, Direction.FRONT, 1.2, HalfStroke.FORWARD, 9, impact)

    assert event_label(event(1.02), WINGBEAT_S, touches) == "front-left"
    assert event_label(event(1.09), WINGBEAT_S, touches) == "front-left"  # 3 wingbeats after
    assert event_label(event(1.11), WINGBEAT_S, touches) == NONE  # too late: a false event
    assert event_label(event(0.975), WINGBEAT_S, touches) == "front-left"  # just before
    assert event_label(event(0.95), WINGBEAT_S, touches) == NONE
    assert event_label(event(3.1), WINGBEAT_S, touches) == "back"  # inside a long touch


def test_label_files_are_checked(tmp_path):
    good = tmp_path / "touches.csv"
    good.write_text(",".join(LABEL_COLUMNS) + "\n1.0,1.01,front-left\n\n2.5,2.6,back\n")
    assert read_touch_labels(good) == [(1.0, 1.01, "front-left"), (2.5, 2.6, "back")]
    for text, message in (
        ("t,direction\n", "header"),
        (",".join(LABEL_COLUMNS) + "\n1.0,0.9,front\n", "row 0"),
        (",".join(LABEL_COLUMNS) + "\n1.0,1.1,left\n", "direction must be one of"),
        (",".join(LABEL_COLUMNS) + "\n1.0,x,front\n", "must be numbers"),
        (",".join(LABEL_COLUMNS) + "\n1.0,1.1\n", "has 2 fields"),
    ):
        bad = tmp_path / "bad.csv"
        bad.write_text(text)
        with pytest.raises(ConfigError, match=message):
            read_touch_labels(bad)
    with pytest.raises(ConfigError, match="cannot read"):
        read_touch_labels(tmp_path / "missing.csv")


def test_the_report_counts_walls_first_events_and_false_ones():
    labels = ["front", "front-left", NONE, NONE, "back"]
    predicted = ["front", "front", NONE, "back", NONE]
    report = direction_report(predicted, labels, [True, False, True, False, True])
    assert report["wall_right"]["n"] == 3 and report["wall_right"]["rate"] == pytest.approx(1 / 3)
    assert report["first_wall_right"]["n"] == 2 and report["first_wall_right"]["rate"] == 0.5
    assert report["false_found"]["rate"] == 0.5
    assert report["wall_dropped"]["rate"] == pytest.approx(1 / 3)
    assert np.sum(report["confusion"]) == 5


def test_the_package_model_was_fitted_by_the_command_and_beats_the_detector():
    model = DirectionModel.default()
    assert model.source.startswith("flapnav calibrate direction")
    report = model.report
    # cross-validated by flight on the dev split and the strike battery (600 flights): the
    # fitted direction is right clearly more often than the detector's own reading, and a
    # flight's first wall more often than not
    assert report["wall_right"]["n"] >= 1000
    assert report["wall_right"]["ci95"][0] > 1.5 * report["detector_wall_right"]["ci95"][1]
    assert report["first_wall_right"]["ci95"][0] > 0.5
    assert report["false_found"]["rate"] > 0.9


@pytest.mark.slow
def test_the_command_flies_labels_cross_validates_and_writes_a_model_perception_loads(tmp_path):
    from flapnav.cli import main

    out = tmp_path / "direction"
    args = ["calibrate", "direction", "--out", str(out), "--flights-per-kind", "1"]
    assert main([*args, "--battery-seeds", "1", "--workers", "2"]) == 0
    model = DirectionModel.load(out / "direction_model.json")
    assert model.source.startswith("flapnav calibrate direction")
    assert model.hidden_weights.shape == (32, len(FEATURES))
    report = json.loads((out / "direction_report.json").read_text())
    assert report["events"] == sum(map(sum, report["confusion"])) > 20
    assert (out / "direction_confusion.png").stat().st_size > 10_000
    labels = sorted((out / "labels").glob("*.csv"))
    from flapnav.experiments.direction_fit import BATTERY_PAYLOADS_G

    # three dev worlds, and a battery flight per direction and payload
    assert len(labels) == 3 + 6 * len(BATTERY_PAYLOADS_G)
    assert any(read_touch_labels(path) for path in labels)  # the walls were touched
    assert (
        main(
            [
                "calibrate",
                "direction",
                "--out",
                str(tmp_path / "x"),
                "--flights",
                str(tmp_path / "none"),
            ]
        )
        == 2
    )
