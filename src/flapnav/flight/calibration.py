"""The calibrations the perception detectors use, with their JSON files.

:class:`GroundCalibration`: the paper's linear fits of each wing's cycle-averaged current at
3.3 c̄ against drive amplitude (i = slope·V + intercept: the "at 3.3 c̄" thresholds), plus the
measured current-vs-clearance table per voltage that the continuous clearance estimate
inverts, and the clearance band the state refers to.

:class:`WallBounds`: per wing and half-stroke, linear fits against drive amplitude of the
half-stroke mean current free and under the strike that loads that half-stroke most (which
strike that is — a wall met in the forward or in the backward sweep — is measured, stored in
``loaded_by``); the detection bound lies ``bound_fraction`` of the way from free to strike.

Both are produced by ``flapnav calibrate ground|wall`` (``src/flapnav/data/*.json`` are the
package defaults, made by those commands; their ``source`` says how). Loading validates
everything and raises :class:`~flapnav.config.ConfigError` naming the file and key.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from flapnav.config import WHOLE_FILE, ConfigError
from flapnav.flight.wingbeat import HalfStroke, Wing
from flapnav.logs import write_json_atomic

GROUND_FORMAT = "flapnav.ground_calibration/1"
WALL_FORMAT = "flapnav.wall_bounds/1"
DEFAULT_BAND_CHORDS = (2.8, 3.8)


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


# --- validation helpers ----------------------------------------------------------------------
def _read_json(path: str | Path) -> dict[str, Any]:
    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(file, WHOLE_FILE, f"cannot read file: {err.strerror or err}") from err
    except UnicodeDecodeError as err:
        raise ConfigError(file, WHOLE_FILE, f"not UTF-8 text: {err}") from err
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise ConfigError(file, WHOLE_FILE, f"not valid JSON: {err}") from err
    if not isinstance(data, dict):
        raise ConfigError(file, WHOLE_FILE, "must hold a JSON object")
    return data


def _get(table: Mapping[str, Any], name: str, file: str, prefix: str) -> Any:
    key = f"{prefix}.{name}" if prefix else name
    if not isinstance(table, Mapping):
        raise ConfigError(file, prefix or WHOLE_FILE, "must be an object")
    if name not in table:
        raise ConfigError(file, key, "missing")
    return table[name]


def _number(value: Any, file: str, key: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(file, key, f"must be a number, not {json.dumps(value)}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(file, key, "must be finite")
    if positive and value <= 0.0:
        raise ConfigError(file, key, f"must be positive, not {value:g}")
    return value


def _numbers(value: Any, file: str, key: str, increasing: bool = False) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) < 2:
        raise ConfigError(file, key, "must be a list of at least two numbers")
    out = tuple(_number(v, file, f"{key}[{i}]") for i, v in enumerate(value))
    if increasing and any(b <= a for a, b in zip(out, out[1:], strict=False)):
        raise ConfigError(file, key, "must be strictly increasing")
    return out


def _fit(table: Any, file: str, key: str) -> LinearFit:
    slope = _number(_get(table, "slope_a_per_v", file, key), file, f"{key}.slope_a_per_v")
    intercept = _number(_get(table, "intercept_a", file, key), file, f"{key}.intercept_a")
    return LinearFit(slope, intercept)


def _check_format(data: Mapping[str, Any], expected: str, file: str) -> None:
    fmt = _get(data, "format", file, "")
    if fmt != expected:
        raise ConfigError(file, "format", f"must be {expected!r}, not {json.dumps(fmt)}")


def _source(data: Mapping[str, Any], file: str) -> str:
    source = data.get("source", "")
    if not isinstance(source, str):
        raise ConfigError(file, "source", "must be a string")
    return source


# --- ground ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class GroundCalibration:
    """The ground-effect calibration of one robot (see the module docstring).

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
    source: str = ""

    def fit(self, wing: Wing) -> LinearFit:
        return self.left if wing is Wing.LEFT else self.right

    def threshold_a(self, wing: Wing, voltage_v: float) -> float:
        """The fitted "at 3.3 c̄" cycle-mean current of ``wing`` at ``voltage_v``."""
        return self.fit(wing)(voltage_v)

    def curve_a(self, wing: Wing, voltage_v: float) -> np.ndarray:
        """Cycle-mean current at each table clearance for ``voltage_v``: linear in voltage
        between the table's voltages, extrapolated linearly beyond them."""
        table = np.asarray(self.current_left_a if wing is Wing.LEFT else self.current_right_a)
        volts = self.voltages_v
        j = int(np.clip(np.searchsorted(volts, voltage_v) - 1, 0, len(volts) - 2))
        w = (voltage_v - volts[j]) / (volts[j + 1] - volts[j])
        return (1.0 - w) * table[j] + w * table[j + 1]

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
        }

    def save(self, path: str | Path) -> None:
        write_json_atomic(path, self.as_json())

    @classmethod
    def load(cls, path: str | Path) -> GroundCalibration:
        file = str(path)
        data = _read_json(path)
        _check_format(data, GROUND_FORMAT, file)
        chord = _number(_get(data, "chord_m", file, ""), file, "chord_m", positive=True)
        at = _number(
            _get(data, "fit_clearance_chords", file, ""), file, "fit_clearance_chords", True
        )
        left = _fit(_get(data, "left", file, ""), file, "left")
        right = _fit(_get(data, "right", file, ""), file, "right")
        band = _numbers(data.get("band_chords", list(DEFAULT_BAND_CHORDS)), file, "band_chords")
        if len(band) != 2 or not 0.0 < band[0] < band[1]:
            raise ConfigError(file, "band_chords", "must be [low, high] with 0 < low < high")
        table = _get(data, "table", file, "")
        volts = _numbers(_get(table, "voltages_v", file, "table"), file, "table.voltages_v", True)
        chords = _numbers(
            _get(table, "clearances_chords", file, "table"), file, "table.clearances_chords", True
        )
        if chords[0] <= 0.0:
            raise ConfigError(file, "table.clearances_chords", "must be positive")
        if not (chords[0] <= band[0] and band[1] <= chords[-1]):
            raise ConfigError(file, "band_chords", "must lie inside the table's clearances")
        grids = []
        for name in ("current_left_a", "current_right_a"):
            rows = _get(table, name, file, "table")
            key = f"table.{name}"
            if not isinstance(rows, list) or len(rows) != len(volts):
                raise ConfigError(file, key, f"must hold {len(volts)} rows, one per voltage")
            grid = []
            for j, row in enumerate(rows):
                values = _numbers(row, file, f"{key}[{j}]")
                if len(values) != len(chords):
                    raise ConfigError(
                        file, f"{key}[{j}]", f"must hold {len(chords)} values, one per clearance"
                    )
                grid.append(values)
            grids.append(tuple(grid))
        return cls(
            chord,
            at,
            left,
            right,
            volts,
            chords,
            grids[0],
            grids[1],
            (band[0], band[1]),
            _source(data, file),
        )

    @classmethod
    def default(cls) -> GroundCalibration:
        """The package's calibration (``flapnav/data/ground_calibration.json``)."""
        with resources.as_file(resources.files("flapnav") / "data" / "ground_calibration.json") as p:
            return cls.load(p)


# --- wall ------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class HalfStrokeBound:
    """One wing's half-stroke: its mean current free and under the strike that loads it."""

    free: LinearFit
    strike: LinearFit
    loaded_by: HalfStroke  # the sweep in which the wing meets the wall for that strike

    def free_a(self, voltage_v: float) -> float:
        return self.free(voltage_v)

    def margin_a(self, voltage_v: float, fraction: float) -> float:
        """Bound minus free current at ``voltage_v``, A (positive)."""
        return fraction * (self.strike(voltage_v) - self.free(voltage_v))


@dataclass(frozen=True)
class WallBounds:
    """Detection bounds per wing and half-stroke (see the module docstring)."""

    left_forward: HalfStrokeBound
    left_backward: HalfStrokeBound
    right_forward: HalfStrokeBound
    right_backward: HalfStrokeBound
    bound_fraction: float = 0.5
    clearance_chords: float = 3.3
    wall_distance_m: float = 0.062
    voltages_v: tuple[float, ...] = ()
    source: str = ""

    def half(self, wing: Wing, half: HalfStroke) -> HalfStrokeBound:
        if wing is Wing.LEFT:
            return self.left_forward if half is HalfStroke.FORWARD else self.left_backward
        return self.right_forward if half is HalfStroke.FORWARD else self.right_backward

    def bound_a(self, wing: Wing, half: HalfStroke, voltage_v: float) -> float:
        """The half-stroke mean current above which ``half`` of ``wing`` counts as struck."""
        entry = self.half(wing, half)
        return entry.free_a(voltage_v) + entry.margin_a(voltage_v, self.bound_fraction)

    def as_json(self) -> dict[str, Any]:
        wings: dict[str, Any] = {}
        for wing in Wing:
            wings[wing.value] = {}
            for half in HalfStroke:
                entry = self.half(wing, half)
                f = self.bound_fraction
                bound = LinearFit(
                    entry.free.slope_a_per_v
                    + f * (entry.strike.slope_a_per_v - entry.free.slope_a_per_v),
                    entry.free.intercept_a + f * (entry.strike.intercept_a - entry.free.intercept_a),
                )
                wings[wing.value][half.value] = {
                    "free": entry.free.as_json(),
                    "strike": entry.strike.as_json(),
                    "bound": bound.as_json(),
                    "loaded_by": entry.loaded_by.value,
                }
        return {
            "format": WALL_FORMAT,
            "source": self.source,
            "clearance_chords": self.clearance_chords,
            "wall_distance_m": self.wall_distance_m,
            "voltages_v": list(self.voltages_v),
            "bound_fraction": self.bound_fraction,
            **wings,
        }

    def save(self, path: str | Path) -> None:
        write_json_atomic(path, self.as_json())

    @classmethod
    def load(cls, path: str | Path) -> WallBounds:
        file = str(path)
        data = _read_json(path)
        _check_format(data, WALL_FORMAT, file)
        fraction = _number(_get(data, "bound_fraction", file, ""), file, "bound_fraction")
        if not 0.0 < fraction < 1.0:
            raise ConfigError(file, "bound_fraction", "must lie strictly between 0 and 1")
        entries = []
        for wing in Wing:
            for half in HalfStroke:
                key = f"{wing.value}.{half.value}"
                table = _get(_get(data, wing.value, file, ""), half.value, file, wing.value)
                free = _fit(_get(table, "free", file, key), file, f"{key}.free")
                strike = _fit(_get(table, "strike", file, key), file, f"{key}.strike")
                loaded = _get(table, "loaded_by", file, key)
                try:
                    loaded_by = HalfStroke(loaded)
                except ValueError:
                    raise ConfigError(
                        file, f"{key}.loaded_by", f"must be 'forward' or 'backward', not {loaded!r}"
                    ) from None
                entries.append(HalfStrokeBound(free, strike, loaded_by))
        volts = data.get("voltages_v", [])
        voltages = _numbers(volts, file, "voltages_v", True) if volts else ()
        out = cls(
            *entries,
            bound_fraction=fraction,
            clearance_chords=_number(data.get("clearance_chords", 3.3), file, "clearance_chords"),
            wall_distance_m=_number(data.get("wall_distance_m", 0.062), file, "wall_distance_m"),
            voltages_v=voltages,
            source=_source(data, file),
        )
        for wing in Wing:
            for half in HalfStroke:
                if any(out.half(wing, half).margin_a(v, fraction) <= 0.0 for v in voltages or (12.0,)):
                    raise ConfigError(
                        file,
                        f"{wing.value}.{half.value}.strike",
                        "the strike current must exceed the free current",
                    )
        return out

    @classmethod
    def default(cls) -> WallBounds:
        """The package's bounds (``flapnav/data/wall_bounds.json``)."""
        with resources.as_file(resources.files("flapnav") / "data" / "wall_bounds.json") as p:
            return cls.load(p)
