"""The calibrations the perception detectors use, with their JSON files.

:class:`GroundCalibration`: each wing's cycle-mean current per drive amplitude and clearance
(a table; the paper's linear fits at 3.3 c̄ as its summary), the clearance band and the
response to a drive bias (:class:`BiasResponse`). :class:`WallBounds`: per wing and
half-stroke, the mean current free and under the strike that loads it most. Both come from
``flapnav calibrate ground|wall`` (defaults in ``src/flapnav/data/*.json``); loading raises
:class:`~flapnav.config.ConfigError`. Why the table, not the line: docs/model.md (Perception).
"""

from __future__ import annotations

from bisect import bisect_left
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from flapnav.config import (
    ConfigError,
    build_dataclass,
    check_grid,
    check_increasing,
    check_positive,
    check_value,
    read_json,
)
from flapnav.flight.wingbeat import HalfStroke, Wing, WingbeatStats
from flapnav.logs import write_json_atomic

GROUND_FORMAT = "flapnav.ground_calibration/1"
WALL_FORMAT = "flapnav.wall_bounds/1"
DEFAULT_BAND_CHORDS = (2.8, 3.8)
CURVE_MEMO = 16  # curves kept by GroundCalibration.curve_a (two wings, a few voltages each)
# the paper's fit clearance: the 3.3 c̄ thresholds, and where the wall calibration was made
FIT_CLEARANCE_CHORDS = 3.3
GRID = tuple[tuple[float, ...], ...]


@dataclass(frozen=True, slots=True)
class LinearFit:
    """current_a = slope_a_per_v · voltage_v + intercept_a."""

    slope_a_per_v: float
    intercept_a: float

    def __call__(self, voltage_v: float) -> float:
        return self.slope_a_per_v * voltage_v + self.intercept_a

    @classmethod
    def of(cls, voltages_v: Sequence[float], currents_a: Sequence[float]) -> LinearFit:
        """Least-squares line through the points."""
        slope, intercept = np.polyfit(np.asarray(voltages_v), np.asarray(currents_a), 1)
        return cls(float(slope), float(intercept))

    def as_json(self) -> dict[str, float]:
        return {"slope_a_per_v": self.slope_a_per_v, "intercept_a": self.intercept_a}


def interpolate_voltage(voltages_v: Sequence[float], values, voltage_v: float):
    """Values measured at ``voltages_v`` (a sequence of numbers, or of rows), at
    ``voltage_v``: the quadratic through the nearest voltage and its neighbours (the line
    when only two), extrapolated beyond the ends with the end quadratic. A sequence of
    numbers gives a float (pure Python, for the per-wingbeat path), of rows an array."""
    n = len(voltages_v)
    v = float(voltage_v)
    if n < 3:
        x0, x1 = voltages_v[0], voltages_v[1]
        w = (v - x0) / (x1 - x0)
        pairs = ((0, 1.0 - w), (1, w))
    else:
        j = bisect_left(voltages_v, v)
        if j > 0 and (j == n or v - voltages_v[j - 1] <= voltages_v[j] - v):
            j -= 1  # the nearest voltage
        k = min(max(j - 1, 0), n - 3)
        x0, x1, x2 = voltages_v[k], voltages_v[k + 1], voltages_v[k + 2]
        pairs = (
            (k, (v - x1) * (v - x2) / ((x0 - x1) * (x0 - x2))),
            (k + 1, (v - x0) * (v - x2) / ((x1 - x0) * (x1 - x2))),
            (k + 2, (v - x0) * (v - x1) / ((x2 - x0) * (x2 - x1))),
        )
    first = values[0]
    if isinstance(first, (int, float)):
        return sum(w * float(values[i]) for i, w in pairs)
    return sum(w * np.asarray(values[i], dtype=float) for i, w in pairs)


# --- the files' shapes, checked by flapnav.config.build_dataclass ----------------------------
@dataclass(frozen=True)
class WingHalvesDoc:
    """One wing's table per half-stroke (a grid, or a wall-bound entry)."""

    forward: Any
    backward: Any


@dataclass(frozen=True)
class BiasDoc:
    voltages_v: tuple[float, ...]
    biases_v: tuple[float, ...]
    left: WingHalvesDoc
    right: WingHalvesDoc


@dataclass(frozen=True)
class TableDoc:
    voltages_v: tuple[float, ...]
    clearances_chords: tuple[float, ...]
    current_left_a: tuple[tuple[float, ...], ...]
    current_right_a: tuple[tuple[float, ...], ...]


@dataclass(frozen=True)
class GroundDoc:
    format: str
    chord_m: float
    fit_clearance_chords: float
    left: LinearFit
    right: LinearFit
    table: TableDoc
    band_chords: tuple[float, float] = DEFAULT_BAND_CHORDS
    bias_response: BiasDoc | None = None
    source: str = ""


@dataclass(frozen=True)
class BoundDoc:
    loaded_by: HalfStroke
    free_a: tuple[float, ...]
    strike_a: tuple[float, ...]


@dataclass(frozen=True)
class WallDoc:
    format: str
    bound_fraction: float
    voltages_v: tuple[float, ...]
    left: WingHalvesDoc
    right: WingHalvesDoc
    clearance_chords: float = FIT_CLEARANCE_CHORDS
    wall_distances_m: tuple[float, ...] = ()
    source: str = ""


def read_doc(cls: type, path: str | Path, expected_format: str) -> Any:
    """The JSON file at ``path`` as the document dataclass ``cls`` (its format checked)."""
    file = str(path)
    doc = build_dataclass(cls, read_json(path), file, extra_keys=True)
    if doc.format != expected_format:
        raise ConfigError(file, "format", f"must be {expected_format!r}, not {doc.format!r}")
    return doc


def halves(doc: WingHalvesDoc, hint: Any, file: str, key: str) -> dict[HalfStroke, Any]:
    """Each half-stroke's table of one wing, checked against ``hint``."""
    return {
        half: check_value(
            getattr(doc, half.value), hint, file, f"{key}.{half.value}", extra_keys=True
        )
        for half in HalfStroke
    }


# --- drive bias --------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class BiasResponse:
    """How a drive bias V_b (the pitch input) shifts each half-stroke's mean current.

    The armature carries a steady V_b/R, so the bus current (duty × armature current) gains
    opposite shifts in the two half-strokes and V_b²/(R·V_bus) in both, more than a strike.
    ``shift_table_a[(wing, half)][j][k]`` is the measured shift at ``voltages_v[j]`` and
    ``biases_v[k]`` (0 V included, shift 0), interpolated by quadratics in both.
    :meth:`correct` removes it from a wingbeat's means (peaks are left as measured).
    """

    voltages_v: tuple[float, ...]
    biases_v: tuple[float, ...]
    shift_table_a: dict[tuple[Wing, HalfStroke], tuple[tuple[float, ...], ...]]

    def shift_a(self, wing: Wing, half: HalfStroke, amplitude_v: float, bias_v: float) -> float:
        """The half-stroke mean current's shift for a bias at an amplitude, A."""
        row = interpolate_voltage(self.voltages_v, self.shift_table_a[wing, half], amplitude_v)
        return float(interpolate_voltage(self.biases_v, row, bias_v))

    def correct(self, stats: WingbeatStats) -> WingbeatStats:
        """The wingbeat as if driven without bias (means corrected)."""
        wings = []
        for wing in Wing:
            w = stats.wing(wing)
            fwd = self.shift_a(wing, HalfStroke.FORWARD, w.amplitude_v, w.bias_v)
            bwd = self.shift_a(wing, HalfStroke.BACKWARD, w.amplitude_v, w.bias_v)
            t_f, t_b = w.forward.duration_s, w.backward.duration_s
            wings.append(
                replace(
                    w,
                    forward=replace(w.forward, mean_current_a=w.forward.mean_current_a - fwd),
                    backward=replace(w.backward, mean_current_a=w.backward.mean_current_a - bwd),
                    mean_current_a=w.mean_current_a - (fwd * t_f + bwd * t_b) / (t_f + t_b),
                )
            )
        return replace(stats, left=wings[0], right=wings[1])

    def as_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"voltages_v": list(self.voltages_v), "biases_v": list(self.biases_v)}
        for wing in Wing:
            out[wing.value] = {
                half.value: [list(row) for row in self.shift_table_a[wing, half]]
                for half in HalfStroke
            }
        return out

    @classmethod
    def from_doc(cls, doc: BiasDoc, file: str, key: str) -> BiasResponse:
        check_increasing(doc.voltages_v, file, f"{key}.voltages_v")
        check_increasing(doc.biases_v, file, f"{key}.biases_v")
        shape, what = (len(doc.voltages_v), len(doc.biases_v)), ("voltage", "bias")
        shifts = {}
        for wing in Wing:
            sub = f"{key}.{wing.value}"
            for half, grid in halves(getattr(doc, wing.value), GRID, file, sub).items():
                check_grid(grid, shape, what, file, f"{sub}.{half.value}")
                shifts[wing, half] = grid
        return cls(doc.voltages_v, doc.biases_v, shifts)


# --- ground ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class GroundCalibration:
    """The ground-effect calibration of one robot.

    ``current_left_a[j][k]`` is the left wing's cycle-mean current at ``voltages_v[j]`` and
    ``clearances_chords[k]`` (ascending), likewise right.
    """

    chord_m: float
    fit_clearance_chords: float
    left: LinearFit
    right: LinearFit
    voltages_v: tuple[float, ...]
    clearances_chords: tuple[float, ...]
    current_left_a: tuple[tuple[float, ...], ...]
    current_right_a: tuple[tuple[float, ...], ...]
    band_chords: tuple[float, float] = DEFAULT_BAND_CHORDS
    bias_response: BiasResponse | None = None
    source: str = ""
    # the curves of the last voltages asked for (a wingbeat asks for each several times)
    _curves: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def fit(self, wing: Wing) -> LinearFit:
        return self.left if wing is Wing.LEFT else self.right

    def curve_a(self, wing: Wing, voltage_v: float) -> np.ndarray:
        """Cycle-mean current at each table clearance for ``voltage_v``
        (:func:`interpolate_voltage`), read-only."""
        key = (wing, float(voltage_v))
        curve = self._curves.get(key)
        if curve is None:
            if len(self._curves) >= CURVE_MEMO:
                self._curves.clear()
            table = self.current_left_a if wing is Wing.LEFT else self.current_right_a
            curve = interpolate_voltage(self.voltages_v, table, voltage_v)
            curve.flags.writeable = False
            self._curves[key] = curve
        return curve

    def current_at_a(self, wing: Wing, voltage_v: float, clearance_chords: float) -> float:
        """The calibrated cycle-mean current at a clearance (linear between table clearances)."""
        curve = self.curve_a(wing, voltage_v)
        return float(np.interp(clearance_chords, self.clearances_chords, curve))

    def threshold_a(self, wing: Wing, voltage_v: float) -> float:
        """The "at 3.3 c̄" cycle-mean current of ``wing`` at ``voltage_v``: the measured 3.3 c̄
        currents interpolated in voltage (docs/model.md says why not the line)."""
        return self.current_at_a(wing, voltage_v, self.fit_clearance_chords)

    def as_json(self) -> dict[str, Any]:
        return {
            "format": GROUND_FORMAT,
            "source": self.source,
            "chord_m": self.chord_m,
            "fit_clearance_chords": self.fit_clearance_chords,
            "left": self.left.as_json(),
            "right": self.right.as_json(),
            "band_chords": list(self.band_chords),
            "table": {
                "voltages_v": list(self.voltages_v),
                "clearances_chords": list(self.clearances_chords),
                "current_left_a": [list(row) for row in self.current_left_a],
                "current_right_a": [list(row) for row in self.current_right_a],
            },
            "bias_response": None if self.bias_response is None else self.bias_response.as_json(),
        }

    def save(self, path: str | Path) -> None:
        write_json_atomic(path, self.as_json())

    @classmethod
    def load(cls, path: str | Path) -> GroundCalibration:
        file = str(path)
        doc: GroundDoc = read_doc(GroundDoc, path, GROUND_FORMAT)
        for key in ("chord_m", "fit_clearance_chords"):
            check_positive(getattr(doc, key), file, key)
        band, table = doc.band_chords, doc.table
        if not 0.0 < band[0] < band[1]:
            raise ConfigError(file, "band_chords", "must be [low, high] with 0 < low < high")
        check_increasing(table.voltages_v, file, "table.voltages_v")
        check_increasing(table.clearances_chords, file, "table.clearances_chords")
        chords = table.clearances_chords
        check_positive(chords[0], file, "table.clearances_chords")
        if not (chords[0] <= band[0] and band[1] <= chords[-1]):
            raise ConfigError(file, "band_chords", "must lie inside the table's clearances")
        shape = (len(table.voltages_v), len(chords))
        for name in ("current_left_a", "current_right_a"):
            grid = getattr(table, name)
            check_grid(grid, shape, ("voltage", "clearance"), file, f"table.{name}")
        bias = doc.bias_response
        return cls(
            doc.chord_m,
            doc.fit_clearance_chords,
            doc.left,
            doc.right,
            table.voltages_v,
            chords,
            table.current_left_a,
            table.current_right_a,
            band,
            None if bias is None else BiasResponse.from_doc(bias, file, "bias_response"),
            doc.source,
        )

    @classmethod
    def default(cls) -> GroundCalibration:
        """The package's calibration (``flapnav/data/ground_calibration.json``)."""
        with resources.as_file(
            resources.files("flapnav") / "data" / "ground_calibration.json"
        ) as p:
            return cls.load(p)


# --- wall ------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class HalfStrokeBound:
    """One wing's half-stroke: its mean current per calibration voltage, free and under the
    strike that loads it most."""

    voltages_v: tuple[float, ...]
    free_a: tuple[float, ...]
    strike_a: tuple[float, ...]
    loaded_by: HalfStroke  # the sweep in which the wing meets the wall for that strike

    def free_at_a(self, voltage_v: float) -> float:
        return float(interpolate_voltage(self.voltages_v, self.free_a, voltage_v))

    def strike_at_a(self, voltage_v: float) -> float:
        return float(interpolate_voltage(self.voltages_v, self.strike_a, voltage_v))

    def margin_a(self, voltage_v: float, fraction: float) -> float:
        """Bound minus free current at ``voltage_v``, A."""
        return fraction * (self.strike_at_a(voltage_v) - self.free_at_a(voltage_v))


@dataclass(frozen=True)
class WallBounds:
    """Detection bounds per wing and half-stroke: the bound lies ``bound_fraction`` of the
    way from the free current to that under the strike that loads the half-stroke most (in
    the sweep stored as ``loaded_by``, measured, not assumed)."""

    left_forward: HalfStrokeBound
    left_backward: HalfStrokeBound
    right_forward: HalfStrokeBound
    right_backward: HalfStrokeBound
    bound_fraction: float = 0.5
    clearance_chords: float = FIT_CLEARANCE_CHORDS
    wall_distances_m: tuple[float, ...] = ()  # per calibration voltage
    source: str = ""

    @property
    def voltages_v(self) -> tuple[float, ...]:
        return self.left_forward.voltages_v

    def half(self, wing: Wing, half: HalfStroke) -> HalfStrokeBound:
        if wing is Wing.LEFT:
            return self.left_forward if half is HalfStroke.FORWARD else self.left_backward
        return self.right_forward if half is HalfStroke.FORWARD else self.right_backward

    def bound_a(self, wing: Wing, half: HalfStroke, voltage_v: float) -> float:
        """The half-stroke mean current above which ``half`` of ``wing`` counts as struck."""
        entry = self.half(wing, half)
        return entry.free_at_a(voltage_v) + entry.margin_a(voltage_v, self.bound_fraction)

    def as_json(self) -> dict[str, Any]:
        wings: dict[str, Any] = {}
        f = self.bound_fraction
        for wing in Wing:
            wings[wing.value] = {}
            for half in HalfStroke:
                entry = self.half(wing, half)
                bound = [a + f * (b - a) for a, b in zip(entry.free_a, entry.strike_a, strict=True)]
                wings[wing.value][half.value] = {
                    "loaded_by": entry.loaded_by.value,
                    "free_a": list(entry.free_a),
                    "strike_a": list(entry.strike_a),
                    "bound_a": bound,
                    "free_fit": LinearFit.of(entry.voltages_v, entry.free_a).as_json(),
                    "strike_fit": LinearFit.of(entry.voltages_v, entry.strike_a).as_json(),
                }
        return {
            "format": WALL_FORMAT,
            "source": self.source,
            "clearance_chords": self.clearance_chords,
            "wall_distances_m": list(self.wall_distances_m),
            "bound_fraction": self.bound_fraction,
            "voltages_v": list(self.voltages_v),
            **wings,
        }

    def save(self, path: str | Path) -> None:
        write_json_atomic(path, self.as_json())

    @classmethod
    def load(cls, path: str | Path) -> WallBounds:
        file = str(path)
        doc: WallDoc = read_doc(WallDoc, path, WALL_FORMAT)
        if not 0.0 < doc.bound_fraction < 1.0:
            raise ConfigError(file, "bound_fraction", "must lie strictly between 0 and 1")
        volts = doc.voltages_v
        check_increasing(volts, file, "voltages_v")
        entries = []
        for wing in Wing:
            for half, bound in halves(getattr(doc, wing.value), BoundDoc, file, wing.value).items():
                key = f"{wing.value}.{half.value}"
                for name in ("free_a", "strike_a"):
                    if len(getattr(bound, name)) != len(volts):
                        raise ConfigError(
                            file, f"{key}.{name}", f"must hold {len(volts)} values, one per voltage"
                        )
                if any(s <= f for f, s in zip(bound.free_a, bound.strike_a, strict=True)):
                    raise ConfigError(
                        file, f"{key}.strike_a", "each strike current must exceed the free one"
                    )
                entries.append(
                    HalfStrokeBound(volts, bound.free_a, bound.strike_a, bound.loaded_by)
                )
        check_positive(doc.wall_distances_m, file, "wall_distances_m")
        return cls(
            *entries,
            bound_fraction=doc.bound_fraction,
            clearance_chords=doc.clearance_chords,
            wall_distances_m=doc.wall_distances_m,
            source=doc.source,
        )

    @classmethod
    def default(cls) -> WallBounds:
        """The package's bounds (``flapnav/data/wall_bounds.json``)."""
        with resources.as_file(resources.files("flapnav") / "data" / "wall_bounds.json") as p:
            return cls.load(p)
