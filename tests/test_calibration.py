"""Calibrations: the stand sweeps (reduced grids), their files, JSON loading, the executor."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np
import pytest

from flapnav.config import ConfigError
from flapnav.experiments.calibration import (
    GROUND_SWEEP_COLUMNS,
    WALL_COLUMNS,
    calibrate_ground,
    calibrate_wall,
)
from flapnav.experiments.executor import Task, TaskError, run_tasks, task_seeds
from flapnav.flight.calibration import GroundCalibration, WallBounds, interpolate_voltage
from flapnav.flight.wingbeat import HalfStroke, Wing

PAPER_12V = {"left": 0.242, "right": 0.205}
VOLTAGES = (10.0, 11.0, 12.0, 13.0, 14.0, 15.0)
CLEARANCES = (15.0, 5.0, 4.0, 3.6, 3.3, 3.0, 2.7, 2.5, 2.3, 2.1, 1.8, 1.5)
WORKERS = min(2, os.cpu_count() or 1)


@pytest.fixture(scope="module")
def ground(tmp_path_factory) -> tuple[Path, object]:
    out = tmp_path_factory.mktemp("ground")
    sweep = calibrate_ground(
        out,
        workers=WORKERS,
        seed=1,
        clearances_chords=CLEARANCES,
        voltages_v=VOLTAGES,
        biases_v=(-1.0, 1.0),
        datasets=4,
        wingbeats_per_dataset=3,
        settle_wingbeats=4,
        progress=False,
    )
    return out, sweep


@pytest.fixture(scope="module")
def wall(tmp_path_factory) -> tuple[Path, object]:
    out = tmp_path_factory.mktemp("wall")
    result = calibrate_wall(
        out,
        workers=WORKERS,
        seed=2,
        voltages_v=(10.0, 12.5, 15.0),
        datasets=4,
        wingbeats_per_dataset=3,
        settle_wingbeats=4,
        progress=False,
    )
    return out, result


def read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    return rows[0], rows[1:]


def test_ground_sweep_files(ground) -> None:
    out, sweep = ground
    header, rows = read_csv(out / "ground_sweep.csv")
    assert tuple(header) == GROUND_SWEEP_COLUMNS
    assert len(rows) == len(CLEARANCES) * len(VOLTAGES)
    assert float(rows[0][0]) == 15.0 and float(rows[-1][0]) == 1.5  # swept 15 → 1.5 c̄
    fit = json.loads((out / "ground_fit.json").read_text())
    assert fit["clearance_chords"] == 3.3
    for wing in ("left", "right"):
        assert set(fit[wing]) >= {"slope_a_per_v", "intercept_a"}
    for name in ("ground_lift.png", "ground_currents.png", "ground_calibration.json"):
        assert (out / name).stat().st_size > 1000
    loaded = GroundCalibration.load(out / "ground_calibration.json")
    assert loaded == sweep.calibration
    assert loaded.bias_response is not None


def test_ground_sweep_reproduces_the_paper(ground) -> None:
    _, sweep = ground
    for v in VOLTAGES:
        assert sweep.lift_peak_chords[v] == pytest.approx(3.3, abs=0.3), v
        assert sweep.drag_minimum_chords[v] == pytest.approx(2.3, abs=0.3), v
    by = {(p.voltage_v, p.clearance_chords): p for p in sweep.points}
    for v in VOLTAGES:
        for side in ("left", "right"):
            far = getattr(by[v, 15.0], f"current_{side}_a")
            at = getattr(by[v, 3.3], f"current_{side}_a")
            low = getattr(by[v, 2.3], f"current_{side}_a")
            assert at < far, (v, side)
            if v <= 13.0:  # at 14-15 V the stroke reaches its hinge limit near the ground
                assert low < at < far, (v, side)
    cal = sweep.calibration
    for side, fit in (("left", cal.left), ("right", cal.right)):
        assert fit(12.0) == pytest.approx(PAPER_12V[side], rel=0.25)


def test_bias_response_is_large_and_antisymmetric(ground) -> None:
    response = ground[1].calibration.bias_response
    fwd = response.shift_a(Wing.LEFT, HalfStroke.FORWARD, 12.0, 1.0)
    bwd = response.shift_a(Wing.LEFT, HalfStroke.BACKWARD, 12.0, 1.0)
    assert fwd > 0.03 and bwd < -0.02  # ±25 % of a 0.24 A half-stroke for 1 V
    assert response.shift_a(Wing.LEFT, HalfStroke.FORWARD, 12.0, 0.0) == pytest.approx(0.0)


def test_wall_calibration(wall) -> None:
    out, result = wall
    header, rows = read_csv(out / "wall_calibration.csv")
    assert tuple(header) == WALL_COLUMNS
    assert len(rows) == 3 * 2 * 2
    for v, wing, half, free, strike in rows:
        assert wing in ("left", "right") and half in ("forward", "backward")
        rise = float(strike) / float(free) - 1.0
        assert 0.05 < rise < 0.5, (v, wing, half, rise)
    bounds = WallBounds.load(out / "wall_bounds.json")
    assert bounds == result.bounds
    assert (out / "wall_calibration.png").stat().st_size > 1000
    for wing in Wing:
        # the measured mapping: the half-stroke after the impact is the one loaded
        assert bounds.half(wing, HalfStroke.FORWARD).loaded_by is HalfStroke.BACKWARD
        assert bounds.half(wing, HalfStroke.BACKWARD).loaded_by is HalfStroke.FORWARD
        for half in HalfStroke:
            # the rise grows with voltage (paper), the wall where it is (0.062 m from 12 V
            # up; below, the calibration's wall comes nearer, for the shorter stroke)
            rises = [bounds.bound_a(wing, half, v) / bounds.half(wing, half).free_at_a(v)
                     for v in (12.5, 15.0)]  # fmt: skip
            assert rises == sorted(rises)


def test_package_calibrations_load_and_say_where_they_come_from() -> None:
    ground = GroundCalibration.default()
    bounds = WallBounds.default()
    assert ground.source.startswith("flapnav calibrate ground")
    assert bounds.source.startswith("flapnav calibrate wall")
    assert min(ground.voltages_v) <= 10.0 and max(ground.voltages_v) >= 15.0
    assert ground.threshold_a(Wing.LEFT, 12.0) == pytest.approx(0.243, rel=0.02)


def test_interpolation_is_exact_for_quadratics() -> None:
    volts = (8.0, 9.0, 10.0, 11.0, 12.0)
    values = [[0.002 * v * v + 0.01 * v + 0.05] for v in volts]
    for v in (8.2, 9.5, 10.7, 12.0, 12.6, 7.5):
        assert interpolate_voltage(volts, values, v)[0] == pytest.approx(
            0.002 * v * v + 0.01 * v + 0.05, rel=1e-12
        )


# --- bad calibration files ---------------------------------------------------------------------
def _ground_json() -> dict:
    return GroundCalibration.default().as_json()


def _wall_json() -> dict:
    return WallBounds.default().as_json()


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        (lambda d: d.pop("chord_m"), "chord_m"),
        (lambda d: d["left"].update(slope_a_per_v="x"), "left.slope_a_per_v"),
        (lambda d: d.update(format="other"), "format"),
        (lambda d: d["table"]["current_left_a"].pop(), "table.current_left_a"),
        (lambda d: d["table"]["current_right_a"][1].pop(), "table.current_right_a[1]"),
        (lambda d: d["table"].update(voltages_v=[12, 11, 10, 13, 14, 15, 16, 17]),
         "table.voltages_v"),
        (lambda d: d.update(band_chords=[3.8, 2.8]), "band_chords"),
        (lambda d: d["bias_response"]["left"]["forward"][0].pop(), "bias_response.left.forward[0]"),
    ],
)  # fmt: skip
def test_bad_ground_file(tmp_path: Path, edit, key: str) -> None:
    data = _ground_json()
    edit(data)
    path = tmp_path / "g.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError) as err:
        GroundCalibration.load(path)
    assert err.value.key == key
    assert err.value.file == str(path)


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        (lambda d: d.pop("bound_fraction"), "bound_fraction"),
        (lambda d: d.update(bound_fraction=1.5), "bound_fraction"),
        (lambda d: d["left"]["forward"].update(loaded_by="up"), "left.forward.loaded_by"),
        (lambda d: d["right"]["backward"].pop("strike_a"), "right.backward.strike_a"),
        (lambda d: d["right"]["backward"].update(strike_a=d["right"]["backward"]["free_a"]),
         "right.backward.strike_a"),
        (lambda d: d.pop("left"), "left"),
    ],
)  # fmt: skip
def test_bad_wall_file(tmp_path: Path, edit, key: str) -> None:
    data = _wall_json()
    edit(data)
    path = tmp_path / "w.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError) as err:
        WallBounds.load(path)
    assert err.value.key == key


def test_unreadable_calibration_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        GroundCalibration.load(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ConfigError, match="not valid JSON"):
        WallBounds.load(bad)
    bad.write_text("[1, 2]")
    with pytest.raises(ConfigError, match="JSON object"):
        GroundCalibration.load(bad)


def test_save_load_round_trip(tmp_path: Path) -> None:
    ground, bounds = GroundCalibration.default(), WallBounds.default()
    ground.save(tmp_path / "g.json")
    bounds.save(tmp_path / "w.json")
    assert GroundCalibration.load(tmp_path / "g.json") == ground
    assert WallBounds.load(tmp_path / "w.json") == bounds


# --- executor ---------------------------------------------------------------------------------
def _square_plus_seed(x: int, *, offset: int = 0, seed: int) -> tuple[int, int]:
    return x * x + offset, seed


def _fail(x: int, *, seed: int) -> None:
    raise ValueError(f"bad {x}")


def test_executor_order_seeds_and_determinism() -> None:
    tasks = [Task(_square_plus_seed, (k,), {"offset": 1}) for k in range(7)]
    serial = run_tasks(tasks, workers=1, seed=5, progress=False)
    parallel = run_tasks(tasks, workers=WORKERS, seed=5, progress=False)
    assert serial == parallel
    assert [r[0] for r in serial] == [k * k + 1 for k in range(7)]
    seeds = [r[1] for r in serial]
    assert seeds == task_seeds(5, 7) and len(set(seeds)) == 7
    assert task_seeds(6, 7) != seeds


def test_executor_reports_the_failing_task() -> None:
    tasks = [Task(_square_plus_seed, (1,)), Task(_fail, (2,), label="the bad one")]
    with pytest.raises(TaskError, match="the bad one") as err:
        run_tasks(tasks, workers=WORKERS, progress=False)
    assert isinstance(err.value.__cause__, ValueError)


def test_ground_table_interpolates_between_voltages() -> None:
    cal = GroundCalibration.default()
    lo, hi = cal.threshold_a(Wing.RIGHT, 11.0), cal.threshold_a(Wing.RIGHT, 12.0)
    mid = cal.threshold_a(Wing.RIGHT, 11.5)
    assert lo < mid < hi
    curve = cal.curve_a(Wing.LEFT, 12.0)
    assert np.argmin(curve) == int(np.argmin(np.abs(np.array(cal.clearances_chords) - 2.3)))
