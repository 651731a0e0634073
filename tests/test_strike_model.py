"""The fitted strike classifier: its file, its evaluation, its fit and the shipped model."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from flapnav.config import ConfigError
from flapnav.experiments.perception_fit import fit_strike_model, held_out_report
from flapnav.flight.strike_model import CLASSES, FEATURES, FREE, StrikeModel


def _synthetic(rng: np.random.Generator, per_class: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """Wingbeats whose class shows as a rise of a feature of its own (class k: feature k − 1;
    free: none), with noise."""
    x, y = [], []
    for k, name in enumerate(CLASSES):
        block = rng.normal(0.0, 0.1, (per_class, len(FEATURES)))
        if name != FREE:
            block[:, k - 1] += 1.5
        x.append(block)
        y += [name] * per_class
    return np.concatenate(x), np.array(y)


def test_fit_classifies_held_out_synthetic_wingbeats() -> None:
    rng = np.random.default_rng(0)
    model = fit_strike_model(*_synthetic(rng), source="synthetic")
    report = held_out_report(model, *_synthetic(rng))
    assert report["struck_right"]["rate"] > 0.95 and report["free_flagged"]["rate"] < 0.05
    assert sum(map(sum, report["confusion"])) == report["wingbeats"] == 60 * len(CLASSES)
    low, high = report["struck_right"]["ci95"]
    assert low < report["struck_right"]["rate"] <= high
    p = model.probabilities(np.zeros(len(FEATURES)))
    assert p.shape == (len(CLASSES),) and p.sum() == pytest.approx(1.0)


def test_fit_refuses_a_class_without_wingbeats() -> None:
    x, y = _synthetic(np.random.default_rng(1))
    keep = y != "back-left"
    with pytest.raises(ValueError, match="back-left"):
        fit_strike_model(x[keep], y[keep], source="")


def test_model_file_round_trip_and_refusals(tmp_path: Path) -> None:
    model = fit_strike_model(*_synthetic(np.random.default_rng(2)), source="synthetic")
    model.save(tmp_path / "m.json")
    again = StrikeModel.load(tmp_path / "m.json")
    x = np.random.default_rng(3).normal(size=len(FEATURES))
    assert np.allclose(again.probabilities(x), model.probabilities(x))
    doc = json.loads((tmp_path / "m.json").read_text())
    for key, value in (("format", "other/1"), ("scale", [0.0] * len(FEATURES)), ("mean", [1.0])):
        bad = dict(doc, **{key: value})
        (tmp_path / "bad.json").write_text(json.dumps(bad))
        with pytest.raises(ConfigError, match=key):
            StrikeModel.load(tmp_path / "bad.json")


def test_the_shipped_model_was_judged_on_held_out_wingbeats() -> None:
    model = StrikeModel.default()
    assert "flapnav calibrate perception" in model.source
    report = model.report
    assert report["struck_right"]["n"] >= 1000 and report["free_flagged"]["n"] >= 1000
    # the bowing spar's strikes raise a half-stroke by 8-18 %: about one in six is missed
    # or read as a neighbour's
    assert report["struck_right"]["ci95"][0] > 0.8
    assert report["free_flagged"]["ci95"][1] < 0.01
