"""Recorded sensor data for ``flapnav sense``: a CSV from a real robot, or a flight's log.

A CSV holds one row per sample: ``t_s``, the drive voltages and the sensed bus currents
(:data:`REQUIRED_COLUMNS`), optionally the IMU (:data:`IMU_COLUMNS`) and
``reference_clearance_chords``. A flight log (``log.parquet``) is read the same way, its
sensor columns only, never the simulator's truth. The format and its limits are in
docs/recorded-data.md. Every problem is a :class:`~flapnav.config.ConfigError` naming the
file, the column and data row (``column[row]``, from 0) and the reason.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flapnav.config import WHOLE_FILE, ConfigError
from flapnav.flight.motion import yaw_of_quat
from flapnav.frames import SENSOR_COLUMNS

REQUIRED_COLUMNS = ("t_s", "voltage_left_v", "voltage_right_v", "current_left_a", "current_right_a")
GYRO_COLUMNS = ("gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s")
IMU_COLUMNS = (
    *GYRO_COLUMNS,
    "accel_x_m_s2",
    "accel_y_m_s2",
    "accel_z_m_s2",
)
MOCAP_COLUMNS = tuple(name for name in SENSOR_COLUMNS if name.startswith("mocap_"))
REFERENCE_COLUMN = "reference_clearance_chords"
OPTIONAL_COLUMNS = (*IMU_COLUMNS, *MOCAP_COLUMNS, REFERENCE_COLUMN)
MIN_RATE_HZ = 1000.0  # median sample rate: the 200 Hz filter and wingbeat phase need it
MAX_GAP_S = 0.002  # s: a longer gap breaks the filtered stream and the wingbeat phase
_RATE_TOLERANCE = 1e-6  # relative, on the median interval
PHYSICAL_LIMITS = {
    # a 12 g robot's motors stall near 2 A (18 V across about 10 Ω): 10 A is beyond any driver
    "current_left_a": 10.0,
    "current_right_a": 10.0,
    # beyond any drive of a micro robot's motors (the Hummingbird's driver stops at 18 V)
    "voltage_left_v": 60.0,
    "voltage_right_v": 60.0,
    # twice the widest full scale of MEMS gyroscopes (4000 °/s) and accelerometers (400 g)
    **dict.fromkeys(GYRO_COLUMNS, 140.0),
    **dict.fromkeys(IMU_COLUMNS[3:], 8000.0),
}
"""Largest magnitude a sample may have, in its column's unit; more is a corrupt recording."""


def check_limits(columns: dict[str, np.ndarray], file: str, first_line: int | None = None) -> None:
    """ConfigError at the first sample whose magnitude is beyond :data:`PHYSICAL_LIMITS`."""
    for name, limit in PHYSICAL_LIMITS.items():
        if name not in columns:
            continue
        with np.errstate(invalid="ignore"):
            bad = np.flatnonzero(np.abs(columns[name]) > limit)
        if len(bad):
            k = int(bad[0])
            line = f" (line {first_line + k})" if first_line is not None else ""
            raise ConfigError(
                file,
                f"{name}[{k}]",
                f"{columns[name][k]:g} is beyond the physical limit of ±{limit:g}{line}",
            )


@dataclass(frozen=True)
class Recording:
    """Sensor samples of a recording: ``columns`` maps each read column to its array."""

    path: Path
    columns: dict[str, np.ndarray] = field(repr=False)

    @property
    def t_s(self) -> np.ndarray:
        return self.columns["t_s"]

    @property
    def samples(self) -> int:
        return len(self.t_s)

    @property
    def rate_hz(self) -> float:
        """Median sample rate."""
        return 1.0 / float(np.median(np.diff(self.t_s)))

    @property
    def has_imu(self) -> bool:
        return all(name in self.columns for name in IMU_COLUMNS)

    @property
    def has_mocap(self) -> bool:
        return all(name in self.columns for name in MOCAP_COLUMNS)

    @property
    def has_reference(self) -> bool:
        """Whether some sample is marked with a known clearance for referencing."""
        hold = self.columns.get(REFERENCE_COLUMN)
        return hold is not None and bool(np.any(hold > 0.0))

    def rows(self) -> Iterator[tuple[float, ...]]:
        """(t_s, voltage_left_v, voltage_right_v, current_left_a, current_right_a,
        reference_clearance_chords, gyro_x_rad_s, gyro_y_rad_s, gyro_z_rad_s, accel_x_m_s2,
        accel_y_m_s2, accel_z_m_s2, mocap_x_m, mocap_y_m, mocap heading rad) per sample (NaN
        where it is not referencing, or has no IMU or motion-capture sample): the arguments
        of ``Perception.update``."""
        nan = [math.nan] * self.samples
        arrays = [self.columns[name].tolist() for name in REQUIRED_COLUMNS]
        optional = []
        for name in (REFERENCE_COLUMN, *IMU_COLUMNS, "mocap_x_m", "mocap_y_m"):
            column = self.columns.get(name)
            optional.append(nan if column is None else column.tolist())
        yaw = nan
        if self.has_mocap:
            yaw = yaw_of_quat(*(self.columns[name] for name in MOCAP_COLUMNS[3:])).tolist()
        return zip(*arrays, *optional, yaw, strict=True)


def _parse(text: str, file: str, column: str, row: int, line: int, required: bool) -> float:
    stripped = text.strip()
    if not stripped:
        if required:
            raise ConfigError(file, f"{column}[{row}]", f"empty value (line {line})")
        return math.nan
    try:
        value = float(stripped)
    except ValueError:
        raise ConfigError(
            file, f"{column}[{row}]", f"not a number: {stripped!r} (line {line})"
        ) from None
    if math.isnan(value):
        if required:
            raise ConfigError(file, f"{column}[{row}]", f"NaN in a required column (line {line})")
        return value
    if math.isinf(value):
        raise ConfigError(file, f"{column}[{row}]", f"not finite: {stripped!r} (line {line})")
    return value


def check_timing(t_s: np.ndarray, file: str, first_line: int | None = None) -> None:
    """ConfigError unless ``t_s`` strictly increases at ≥ 1 kHz with no gap over 2 ms."""
    if len(t_s) < 2:
        raise ConfigError(file, "t_s", f"needs at least two samples, has {len(t_s)}")
    dt = np.diff(t_s)

    def where(k: int) -> str:
        return "" if first_line is None else f" (line {first_line + k})"

    bad = np.flatnonzero(~(dt > 0.0))
    if len(bad):
        k = int(bad[0]) + 1
        raise ConfigError(
            file,
            f"t_s[{k}]",
            f"time must increase: {t_s[k]!r} after {t_s[k - 1]!r}{where(k)}",
        )
    median = float(np.median(dt))
    if median > (1.0 + _RATE_TOLERANCE) / MIN_RATE_HZ:
        raise ConfigError(
            file, "t_s", f"sample rate {1.0 / median:.0f} Hz is below {MIN_RATE_HZ:.0f} Hz"
        )
    gaps = np.flatnonzero(dt > MAX_GAP_S * (1.0 + _RATE_TOLERANCE))
    if len(gaps):
        k = int(gaps[0]) + 1
        raise ConfigError(
            file,
            f"t_s[{k}]",
            f"gap of {1e3 * dt[k - 1]:.2f} ms before this sample (at most "
            f"{1e3 * MAX_GAP_S:g} ms){where(k)}",
        )


def check_reference(
    columns: dict[str, np.ndarray], file: str, first_line: int | None = None
) -> None:
    """ConfigError unless the optional ``reference_clearance_chords`` is ≥ 0 or NaN."""
    hold = columns.get(REFERENCE_COLUMN)
    if hold is None:
        return
    bad = np.flatnonzero(~(hold >= 0.0) & ~np.isnan(hold))
    if len(bad):
        k = int(bad[0])
        line = "" if first_line is None else f" (line {first_line + k})"
        raise ConfigError(
            file,
            f"{REFERENCE_COLUMN}[{k}]",
            f"must be a clearance ≥ 0 or empty, is {float(hold[k])!r}{line}",
        )


def read_csv(path: str | Path) -> Recording:
    """Read and validate a recorded CSV (the format: docs/recorded-data.md)."""
    file = str(path)
    try:
        handle = Path(path).open(newline="", encoding="utf-8-sig")  # a byte-order mark is fine
    except OSError as err:
        raise ConfigError(file, WHOLE_FILE, f"cannot read file: {err.strerror or err}") from err
    with handle:
        try:
            reader = csv.reader(handle)
            header = next(reader, None)
            if header is None:
                raise ConfigError(file, WHOLE_FILE, "empty file: no header line")
            names = [name.strip() for name in header]
            missing = [name for name in REQUIRED_COLUMNS if name not in names]
            if missing:
                raise ConfigError(
                    file,
                    missing[0],
                    f"missing column (required: {', '.join(REQUIRED_COLUMNS)}; "
                    f"the header has: {', '.join(names)})",
                )
            duplicates = sorted({n for n in names if names.count(n) > 1 and n})
            if duplicates:
                raise ConfigError(file, duplicates[0], "column appears more than once")
            wanted = list(REQUIRED_COLUMNS) + [n for n in OPTIONAL_COLUMNS if n in names]
            index = [names.index(n) for n in wanted]
            required = [n in REQUIRED_COLUMNS for n in wanted]
            values: list[list[float]] = [[] for _ in wanted]
            row = 0
            for line, fields in enumerate(reader, start=2):
                if not fields or all(not f.strip() for f in fields):
                    continue
                if len(fields) != len(names):
                    raise ConfigError(
                        file,
                        f"row {row}",
                        f"has {len(fields)} fields, the header {len(names)} (line {line})",
                    )
                for out, k, name, req in zip(values, index, wanted, required, strict=True):
                    out.append(_parse(fields[k], file, name, row, line, req))
                row += 1
        except UnicodeDecodeError as err:
            raise ConfigError(file, WHOLE_FILE, f"not UTF-8 text: {err}") from err
        except csv.Error as err:
            raise ConfigError(file, WHOLE_FILE, f"not a valid CSV file: {err}") from err
    if row == 0:
        raise ConfigError(file, WHOLE_FILE, "no data rows after the header")
    columns = {name: np.array(v, dtype=float) for name, v in zip(wanted, values, strict=True)}
    check_timing(columns["t_s"], file, first_line=2)
    check_limits(columns, file, first_line=2)
    check_reference(columns, file, first_line=2)
    return Recording(Path(path), columns)


def read_flight_log(path: str | Path) -> Recording:
    """The sensor columns of a flight's ``log.parquet`` (the truth columns are not read)."""
    from flapnav.logs import read_log

    file = str(path)
    if not Path(path).is_file():
        raise ConfigError(file, WHOLE_FILE, "cannot read file: no such file")
    try:
        import pyarrow.parquet as pq

        names = pq.read_schema(path).names
    except (OSError, ValueError) as err:
        raise ConfigError(file, WHOLE_FILE, f"not a readable Parquet log: {err}") from err
    missing = [name for name in REQUIRED_COLUMNS if name not in names]
    if missing:
        raise ConfigError(file, missing[0], "missing column in the flight log")
    wanted = list(REQUIRED_COLUMNS) + [n for n in OPTIONAL_COLUMNS if n in names]
    columns = {name: np.asarray(v, dtype=float) for name, v in read_log(path, wanted).items()}
    if len(columns["t_s"]) == 0:
        raise ConfigError(file, WHOLE_FILE, "no data rows")
    for name in REQUIRED_COLUMNS:
        bad = np.flatnonzero(~np.isfinite(columns[name]))
        if len(bad):
            raise ConfigError(
                file, f"{name}[{int(bad[0])}]", "NaN or infinite in a required column"
            )
    check_timing(columns["t_s"], file)
    check_limits(columns, file)
    check_reference(columns, file)
    return Recording(Path(path), columns)


def read_recording(path: str | Path) -> Recording:
    """A recorded CSV, or a flight log when the file name ends in ``.parquet``."""
    if str(path).lower().endswith(".parquet"):
        return read_flight_log(path)
    return read_csv(path)
