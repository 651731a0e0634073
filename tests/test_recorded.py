"""Reading recorded data (flapnav.recorded): good CSVs and logs, and every kind of bad one."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from flapnav.cli import main
from flapnav.config import ConfigError
from flapnav.frames import SENSOR_COLUMNS
from flapnav.logs import LogWriter
from flapnav.recorded import (
    MOCAP_COLUMNS,
    REQUIRED_COLUMNS,
    read_csv,
    read_flight_log,
    read_recording,
)

HEADER = ",".join(REQUIRED_COLUMNS)


def rows(n: int = 200, dt: float = 5e-4) -> list[list[float]]:
    out = []
    for k in range(n):
        t = (k + 1) * dt
        v = 10.0 * math.cos(2 * math.pi * 34.0 * t)
        out.append([t, v, v, 0.2 + 0.01 * v, 0.15 + 0.01 * v])
    return out


def write(path: Path, header: str, body: list[list[object]]) -> Path:
    lines = [header] + [",".join(repr(x) if isinstance(x, float) else str(x) for x in r)
                        for r in body]  # fmt: skip
    path.write_text("\n".join(lines) + "\n")
    return path


def test_good_csv_with_imu_and_extra_columns(tmp_path: Path) -> None:
    body = [[*r, 0.1, "", 0.3, "nan", 0.0, 9.8, "x"] for r in rows()]
    header = HEADER + ",gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s,accel_x_m_s2,accel_y_m_s2," \
        "accel_z_m_s2,comment"  # fmt: skip
    rec = read_csv(write(tmp_path / "r.csv", header, body))
    assert rec.samples == 200
    assert rec.rate_hz == pytest.approx(2000.0)
    assert rec.has_imu
    assert (
        np.isnan(rec.columns["gyro_y_rad_s"]).all() and np.isnan(rec.columns["accel_x_m_s2"]).all()
    )
    assert "comment" not in rec.columns
    first = next(rec.rows())[:5]
    assert first == pytest.approx(tuple(rows()[0]))


def test_non_uniform_and_1_khz_csvs_are_accepted(tmp_path: Path) -> None:
    body = rows(400)
    del body[5::7]  # dropped samples: 1 ms gaps among 0.5 ms steps
    rec = read_csv(write(tmp_path / "a.csv", HEADER, body))
    assert rec.samples == len(body)
    rec = read_csv(write(tmp_path / "b.csv", HEADER, rows(100, dt=1e-3)))
    assert rec.rate_hz == pytest.approx(1000.0)


def _bad_cases():
    good = rows(50)

    def edit(k, j, value):
        body = [list(r) for r in good]
        body[k][j] = value
        return body

    non_monotonic = [list(r) for r in good]
    non_monotonic[20][0] = non_monotonic[19][0]
    backwards = [list(r) for r in good]
    backwards[30][0] = backwards[28][0] - 1e-4
    gap = [list(r) for r in good]
    for r in gap[25:]:
        r[0] += 0.004
    header_without = "t_s,voltage_left_v,voltage_right_v,current_left_a"
    return [
        ("header only", HEADER, [], "-", "no data rows"),
        ("missing column", header_without, [r[:4] for r in good], "current_right_a", "missing"),
        ("non-numeric", HEADER, edit(7, 3, "abc"), "current_left_a[7]", "not a number"),
        ("NaN", HEADER, edit(9, 4, "nan"), "current_right_a[9]", "NaN"),
        ("empty value", HEADER, edit(3, 1, ""), "voltage_left_v[3]", "empty"),
        ("infinite", HEADER, edit(4, 2, "inf"), "voltage_right_v[4]", "finite"),
        ("repeated time", HEADER, non_monotonic, "t_s[20]", "increase"),
        ("time backwards", HEADER, backwards, "t_s[30]", "increase"),
        ("slow", HEADER, rows(50, dt=2e-3), "t_s", "below 1000 Hz"),
        ("gap", HEADER, gap, "t_s[25]", "gap"),
        ("ragged row", HEADER, [*good[:10], good[10][:3], *good[11:]], "row 10", "fields"),
        ("duplicate column", HEADER + ",t_s", [[*r, 1.0] for r in good], "t_s", "more than once"),
        ("one sample", HEADER, good[:1], "t_s", "at least two"),
    ]


BAD = _bad_cases()


@pytest.mark.parametrize(("name", "header", "body", "key", "reason"), BAD, ids=[b[0] for b in BAD])
def test_bad_csv(tmp_path: Path, name, header, body, key, reason) -> None:
    path = write(tmp_path / "bad.csv", header, body)
    with pytest.raises(ConfigError) as err:
        read_csv(path)
    assert err.value.file == str(path)
    assert err.value.key == key
    assert reason in err.value.reason


def test_missing_and_empty_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        read_csv(tmp_path / "nope.csv")
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(ConfigError, match="empty file"):
        read_csv(empty)
    binary = tmp_path / "bin.csv"
    binary.write_bytes(b"\xff\xfe\x00\x01")
    with pytest.raises(ConfigError, match="UTF-8"):
        read_csv(binary)


@pytest.mark.parametrize("case", [*BAD[:3], ("missing file", None, None, "-", "")],
                         ids=lambda c: c[0])  # fmt: skip
def test_sense_cli_exits_2_with_one_line(tmp_path: Path, capsys, case) -> None:
    _, header, body, _, _ = case
    path = tmp_path / "in.csv"
    if header is not None:
        write(path, header, body)
    out = tmp_path / "out"
    assert main(["sense", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("flapnav: error: ")
    assert str(path) in err
    assert not out.exists()  # nothing written


def test_flight_log_reads_only_sensor_columns(tmp_path: Path) -> None:
    path = tmp_path / "log.parquet"
    columns = [*SENSOR_COLUMNS, "z_m", "contact_wing_left"]
    with LogWriter(path, columns) as log:
        for r in rows(100):
            row = np.full(len(columns), np.nan)
            row[:5] = r
            row[-2:] = (0.1, 0.0)
            log.append(row)
    rec = read_recording(path)
    assert set(rec.columns) == {
        *REQUIRED_COLUMNS,
        "gyro_x_rad_s",
        "gyro_y_rad_s",
        "gyro_z_rad_s",
        "accel_x_m_s2",
        "accel_y_m_s2",
        "accel_z_m_s2",
        *MOCAP_COLUMNS,
    }
    assert rec.samples == 100


def test_bad_flight_logs(tmp_path: Path) -> None:
    path = tmp_path / "log.parquet"
    with LogWriter(path, ["t_s", "voltage_left_v"]) as log:
        log.append(np.array([0.0, 1.0]))
    with pytest.raises(ConfigError) as err:
        read_flight_log(path)
    assert err.value.key == "voltage_right_v"
    with LogWriter(path, list(REQUIRED_COLUMNS)) as log:
        for r in rows(10):
            log.append(np.array(r))
        log.append(np.array([0.001, np.nan, 1.0, 0.1, 0.1]))
    with pytest.raises(ConfigError) as err:
        read_flight_log(path)
    assert err.value.key == "voltage_left_v[10]"
    junk = tmp_path / "junk.parquet"
    junk.write_text("not parquet")
    with pytest.raises(ConfigError, match="Parquet"):
        read_recording(junk)
