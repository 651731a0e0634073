"""The fitted strike classifier: which wall, if any, one wingbeat's currents say was struck.

A multinomial logistic model over ``FEATURES`` (per wing and half-stroke: the rise ρ over
the calibrated free current, and the half-stroke's mean and peak current relative to that
free current) gives each class of ``CLASSES`` (``free`` and the six strike directions) a
probability. It is fitted by ``flapnav calibrate perception`` on labelled wingbeats (the log's
truth says which wing touched) and evaluated here with NumPy alone. The package's model is
``flapnav/data/strike_model.json``; the reasons are in docs/model.md (Perception).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from flapnav.config import ConfigError, read_json
from flapnav.flight.events import Direction
from flapnav.flight.wingbeat import PAIRS, HalfStroke, Wing, WingbeatStats
from flapnav.logs import write_json_atomic

FORMAT = "flapnav.strike_model/1"
FEATURES = tuple(
    f"{kind}_{wing.value}_{half.value}"
    for wing, half in PAIRS
    for kind in ("rise", "mean_excess", "peak_excess")
)
FREE = "free"
CLASSES = (FREE, *(d.value for d in Direction))


def strike_features(
    stats: WingbeatStats,
    rises: Mapping[tuple[Wing, HalfStroke], float],
    free_a: Mapping[tuple[Wing, HalfStroke], float],
) -> np.ndarray:
    """The wingbeat's ``FEATURES``: per (wing, half-stroke) its rise ρ, and its mean and peak
    current over the calibrated free current, less 1."""
    values = []
    for wing, half in PAIRS:
        h = stats.wing(wing).half(half)
        free = free_a[wing, half]
        values += [rises[wing, half], h.mean_current_a / free - 1.0, h.peak_current_a / free - 1.0]
    return np.array(values)


@dataclass(frozen=True)
class LogisticModel:
    """A fitted classifier: standardisation (``mean``, ``scale``), optionally a hidden layer of
    rectified units (``hidden_weights``: units × features, ``hidden_biases``), and the
    multinomial logistic output (``coefficients``: classes × features or units,
    ``intercepts``: per class). A subclass names its file format, ``FEATURES``, ``CLASSES``
    and the package's data file. A feature that was not measured (NaN) counts as its mean."""

    FORMAT: ClassVar[str]
    FEATURES: ClassVar[tuple[str, ...]]
    CLASSES: ClassVar[tuple[str, ...]]
    DATA_FILE: ClassVar[str]

    mean: np.ndarray
    scale: np.ndarray
    coefficients: np.ndarray
    intercepts: np.ndarray
    source: str = ""
    report: Mapping[str, Any] | None = None
    hidden_weights: np.ndarray | None = None
    hidden_biases: np.ndarray | None = None

    def probabilities(self, features: np.ndarray) -> np.ndarray:
        """The probability of each of ``CLASSES`` for one sample's features."""
        x = (np.asarray(features, dtype=float) - self.mean) / self.scale
        x = np.where(np.isfinite(x), x, 0.0)
        if self.hidden_weights is not None:
            x = np.maximum(self.hidden_weights @ x + self.hidden_biases, 0.0)
        z = self.coefficients @ x + self.intercepts
        z = np.exp(z - z.max())
        return z / z.sum()

    def classify(self, features: np.ndarray) -> tuple[str, float]:
        """The most probable class and its probability."""
        p = self.probabilities(features)
        k = int(np.argmax(p))
        return self.CLASSES[k], float(p[k])

    def as_json(self) -> dict[str, Any]:
        hidden = {}
        if self.hidden_weights is not None:
            hidden = {
                "hidden_weights": self.hidden_weights.tolist(),
                "hidden_biases": self.hidden_biases.tolist(),
            }
        return {
            "format": self.FORMAT,
            "source": self.source,
            "features": list(self.FEATURES),
            "classes": list(self.CLASSES),
            "mean": self.mean.tolist(),
            "scale": self.scale.tolist(),
            "coefficients": self.coefficients.tolist(),
            "intercepts": self.intercepts.tolist(),
            **hidden,
            "report": dict(self.report or {}),
        }

    def save(self, path: str | Path) -> None:
        write_json_atomic(path, self.as_json())

    @classmethod
    def load(cls, path: str | Path) -> LogisticModel:
        file = str(path)
        doc = read_json(path)
        if doc.get("format") != cls.FORMAT:
            raise ConfigError(file, "format", f"must be {cls.FORMAT!r}, got {doc.get('format')!r}")
        for key, expected in (("features", cls.FEATURES), ("classes", cls.CLASSES)):
            if list(doc.get(key, ())) != list(expected):
                raise ConfigError(file, key, f"must be {list(expected)}")
        features, classes = len(cls.FEATURES), len(cls.CLASSES)
        units = None
        if "hidden_weights" in doc:
            units = len(doc["hidden_weights"]) if isinstance(doc["hidden_weights"], list) else 0
        shapes = {
            "mean": (features,),
            "scale": (features,),
            "coefficients": (classes, features if units is None else units),
            "intercepts": (classes,),
        }
        if units is not None:
            shapes |= {"hidden_weights": (units, features), "hidden_biases": (units,)}
        arrays = {}
        for key, shape in shapes.items():
            try:
                value = np.asarray(doc.get(key), dtype=float)
            except (TypeError, ValueError):
                raise ConfigError(file, key, "must be numbers") from None
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise ConfigError(file, key, f"must be finite numbers of shape {shape}")
            arrays[key] = value
        if np.any(arrays["scale"] <= 0.0):
            raise ConfigError(file, "scale", "must be > 0")
        return cls(**arrays, source=str(doc.get("source", "")), report=doc.get("report"))

    @classmethod
    def default(cls) -> LogisticModel:
        """The package's model (``flapnav/data/`` ``DATA_FILE``)."""
        with resources.as_file(resources.files("flapnav") / "data" / cls.DATA_FILE) as p:
            return cls.load(p)


class StrikeModel(LogisticModel):
    """The stand's per-wingbeat strike classifier (module docstring)."""

    FORMAT: ClassVar[str] = FORMAT
    FEATURES: ClassVar[tuple[str, ...]] = FEATURES
    CLASSES: ClassVar[tuple[str, ...]] = CLASSES
    DATA_FILE: ClassVar[str] = "strike_model.json"
