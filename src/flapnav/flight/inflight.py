"""The in-flight current model: how the free half-stroke currents move in free flight.

The wall calibration's free currents were measured on the stand, the body held still and
the drive symmetric. In flight the body turns and the controller drives the wings apart;
each moves current between the half-strokes. The model predicts each (wing, half-stroke)'s
rise ρ as linear in ``FEATURES`` (the gyro's body rates over this wingbeat and the one
before, the drive's differential and bias step; rate terms 0 without a gyro), fitted by
:func:`fit_flight_model` (``flapnav calibrate flight``). Reasons: docs/model.md (Perception).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from flapnav.config import ConfigError, check_keys, check_positive, check_table, check_value
from flapnav.flight.calibration import WingHalvesDoc, halves, read_doc
from flapnav.flight.wingbeat import PAIRS, HalfStroke, Wing, WingbeatStats
from flapnav.logs import write_json_atomic

FORMAT = "flapnav.flight_model/1"
FEATURES = (
    "roll_rate_rad_s",
    "pitch_rate_rad_s",
    "yaw_rate_rad_s",
    "previous_roll_rate_rad_s",
    "previous_pitch_rate_rad_s",
    "previous_yaw_rate_rad_s",
    "differential_v",
    "bias_step_v",
)
RATE_FEATURES = 6  # the first six are gyro rates
FREE_RISE = 1.5  # wingbeats with any |ρ| above this are left out of the fit


def features(
    stats: WingbeatStats,
    previous: WingbeatStats | None,
    rates: tuple[Sequence[float], Sequence[float]] | None,
) -> tuple[float, ...]:
    """``FEATURES`` of one wingbeat (rates: this wingbeat's and the one before's mean body
    rates, :meth:`~flapnav.flight.body.BodyRates.wingbeat_rates`; zeros where None)."""
    body = (0.0,) * RATE_FEATURES if rates is None else (*rates[0], *rates[1])
    step = 0.0 if previous is None else stats.left.bias_v - previous.left.bias_v
    return (*(float(r) for r in body), stats.left.amplitude_v - stats.right.amplitude_v, step)


@dataclass(frozen=True)
class PairDoc:
    """One wing and half-stroke of ``flight_model.json``."""

    coefficients: Any  # an object keyed by FEATURES
    residual_rise: float
    free_rise: float


@dataclass(frozen=True)
class FlightModelDoc:
    """The shape of ``flight_model.json``."""

    format: str
    features: tuple[str, ...]
    wingbeats: int
    left: WingHalvesDoc
    right: WingHalvesDoc
    source: str = ""


@dataclass(frozen=True)
class FlightModel:
    """ρ per unit of each feature, per (wing, half-stroke); the package default is
    ``flapnav/data/flight_model.json`` (its ``source`` says how it was made)."""

    coefficients: dict[tuple[Wing, HalfStroke], tuple[float, ...]]
    residual_rise: dict[tuple[Wing, HalfStroke], float]  # rms of ρ after the model
    free_rise: dict[tuple[Wing, HalfStroke], float]  # rms of ρ before
    wingbeats: int
    source: str = ""

    @classmethod
    def none(cls) -> FlightModel:
        """No correction (the stand's free currents as they are)."""
        zeros = (0.0,) * len(FEATURES)
        return cls(
            dict.fromkeys(PAIRS, zeros), dict.fromkeys(PAIRS, 0.0), dict.fromkeys(PAIRS, 0.0), 0
        )

    def predicted_rise(self, values: Sequence[float]) -> dict[tuple[Wing, HalfStroke], float]:
        """The model's ρ per (wing, half-stroke) for a wingbeat's ``features``."""
        return {
            pair: sum(c * v for c, v in zip(coef, values, strict=True))
            for pair, coef in self.coefficients.items()
        }

    def as_json(self) -> dict[str, Any]:
        table: dict[str, Any] = {}
        for wing, half in PAIRS:
            table.setdefault(wing.value, {})[half.value] = {
                "coefficients": dict(zip(FEATURES, self.coefficients[wing, half], strict=True)),
                "residual_rise": self.residual_rise[wing, half],
                "free_rise": self.free_rise[wing, half],
            }
        return {
            "format": FORMAT,
            "source": self.source,
            "features": list(FEATURES),
            "wingbeats": self.wingbeats,
            **table,
        }

    def save(self, path: str | Path) -> None:
        write_json_atomic(path, self.as_json())

    @classmethod
    def load(cls, path: str | Path) -> FlightModel:
        file = str(path)
        doc: FlightModelDoc = read_doc(FlightModelDoc, path, FORMAT)
        if list(doc.features) != list(FEATURES):
            raise ConfigError(file, "features", f"must be {list(FEATURES)}")
        check_positive(doc.wingbeats, file, "wingbeats")
        coefficients, residual, free = {}, {}, {}
        for wing in Wing:
            for half, entry in halves(getattr(doc, wing.value), PairDoc, file, wing.value).items():
                key = f"{wing.value}.{half.value}.coefficients"
                table = check_table(entry.coefficients, file, key)
                check_keys(table, FEATURES, FEATURES, file, key)
                coefficients[wing, half] = tuple(
                    check_value(table[name], float, file, f"{key}.{name}") for name in FEATURES
                )
                residual[wing, half], free[wing, half] = entry.residual_rise, entry.free_rise
        return cls(coefficients, residual, free, doc.wingbeats, doc.source)

    @classmethod
    def default(cls) -> FlightModel:
        """The package's model (``flapnav/data/flight_model.json``)."""
        with resources.as_file(resources.files("flapnav") / "data" / "flight_model.json") as p:
            return cls.load(p)


def fit_flight_model(
    values: np.ndarray, rises: np.ndarray, source: str = "", free_rise: float = FREE_RISE
) -> FlightModel:
    """Least-squares coefficients from ``values`` (wingbeats × ``FEATURES``) and the
    uncorrected ``rises`` (wingbeats × ``PAIRS``, ρ), over the wingbeats whose |ρ| all stay
    under ``free_rise`` (a strike, a landing or a gust's onset is not the model's to learn).
    ``residual_rise`` and ``free_rise`` are about the means."""
    values, rises = np.asarray(values, float), np.asarray(rises, float)
    if (
        values.ndim != 2
        or values.shape[1] != len(FEATURES)
        or rises.shape
        != (
            len(values),
            len(PAIRS),
        )
    ):
        raise ValueError("values must be wingbeats × FEATURES and rises wingbeats × PAIRS")
    free = np.all(np.isfinite(values), axis=1) & np.all(np.abs(rises) < free_rise, axis=1)
    if free.sum() < 10 * len(FEATURES):
        raise ValueError(f"only {int(free.sum())} free wingbeats to fit {len(FEATURES)} features")
    x, y = values[free], rises[free]
    # with an intercept, left out of the model: the detector's baseline holds the offsets
    fitted, *_ = np.linalg.lstsq(np.column_stack([np.ones(len(x)), x]), y, rcond=None)
    coef = fitted[1:]
    residual = y - fitted[0] - x @ coef
    y = y - y.mean(axis=0)

    def rms(a: np.ndarray) -> float:
        return float(np.sqrt(np.mean(a**2)))

    return FlightModel(
        {pair: tuple(float(c) for c in coef[:, k]) for k, pair in enumerate(PAIRS)},
        {pair: rms(residual[:, k]) for k, pair in enumerate(PAIRS)},
        {pair: rms(y[:, k]) for k, pair in enumerate(PAIRS)},
        int(free.sum()),
        source,
    )
