"""Tests of the simulator's command line: ``flapnav stand``, ``export-mjcf`` and ``bench``.

What they prove: ``stand`` writes ``stand.csv`` (the exact header, one row per wingbeat),
``summary.json`` (the same quantities, floats, the mean of the settled rows, equal to the
library's own run) and ``stand_wingbeat.png``, honours ``--far``, ``--params`` and the wall
options; ``export-mjcf`` writes a model MuJoCo loads, for a built-in world or a world file;
``bench`` reports its timings; the installed ``flapnav`` console script runs and exits 0.
Bad input (a missing or invalid parameter file, a negative voltage, ``--wall-side`` without
``--wall-distance-m``, an unknown world, a world file with a bad key) ends with exit status
2 and one line on stderr naming the file and the key, no traceback, nothing written.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from flapnav.cli import main
from flapnav.params import RobotParams
from flapnav.sim.model import build_mjcf
from flapnav.sim.rig import STAND_COLUMNS, StandConfig, run_stand

HEADER = (
    "wingbeat,lift_n,wing_drag_n,current_left_a,current_right_a,"
    "stroke_amplitude_left_rad,stroke_amplitude_right_rad"
)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
WINGBEATS = 12


def cli(argv: list[str]) -> int:
    """``flapnav.cli.main`` as a shell would see it: the exit status."""
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's own errors leave through sys.exit
        return int(exc.code)


def read_stand_csv(path: Path) -> tuple[str, np.ndarray]:
    text = path.read_text()
    header = text.splitlines()[0]
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))[1:]
    return header, np.array(rows, dtype=float)


def test_stand_writes_csv_summary_and_figure(tmp_path: Path, capsys) -> None:
    out = tmp_path / "stand"
    argv = ["stand", "--voltage", "12", "--wingbeats", str(WINGBEATS), "--out", str(out)]
    assert cli(argv) == 0
    stdout = capsys.readouterr().out
    header, rows = read_stand_csv(out / "stand.csv")
    assert header == HEADER
    assert rows.shape == (WINGBEATS, len(STAND_COLUMNS))
    np.testing.assert_array_equal(rows[:, 0], np.arange(WINGBEATS))
    assert np.isfinite(rows).all()
    assert (rows[1:, 1] > 0.1).all()  # lift, N: after the first wingbeat, more than its weight
    summary = json.loads((out / "summary.json").read_text())
    settle = StandConfig(wingbeats=WINGBEATS).settle()
    for i, key in enumerate(STAND_COLUMNS[1:], start=1):
        assert "wingbeat" not in summary
        assert isinstance(summary[key], float)
        assert summary[key] == pytest.approx(rows[settle:, i].mean(), rel=1e-7)
    assert summary["voltage_v"] == 12.0 and summary["clearance_chords"] == 3.3
    assert summary["wall_side"] is None
    assert (out / "stand_wingbeat.png").read_bytes()[:8] == PNG_MAGIC
    assert json.loads(stdout[: stdout.rindex("}") + 1])["lift_n"] == pytest.approx(
        summary["lift_n"], rel=1e-5
    )
    assert "stand.csv" in stdout
    assert not list(out.glob("*.tmp"))


def test_stand_matches_the_library_run_with_a_wall(tmp_path: Path) -> None:
    out = tmp_path / "wall"
    argv = [
        "stand",
        "--voltage=15",
        f"--wingbeats={WINGBEATS}",
        "--clearance-chords=3.3",
        "--wall-side=front-left",
        "--wall-distance-m=0.062",
        "--seed=0",
        f"--out={out}",
    ]
    assert cli(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    config = StandConfig(15.0, 3.3, WINGBEATS, wall_side="front-left", wall_distance_m=0.062)
    expected = run_stand(config, rng=np.random.default_rng(0)).summary
    for key in STAND_COLUMNS[1:]:
        assert summary[key] == pytest.approx(expected[key], rel=1e-12)
    assert summary["wall_side"] == "front-left" and summary["wall_distance_m"] == 0.062


def test_stand_far_and_params_file(tmp_path: Path) -> None:
    """Ground effect switched off by a params file: 2.3 c̄ gives the far-field lift."""
    params = tmp_path / "no-ground-effect.toml"
    params.write_text("[ground_effect]\nenabled = false\n")
    far, low = tmp_path / "far", tmp_path / "low"
    base = ["stand", "--wingbeats", str(WINGBEATS)]
    assert cli([*base, "--far", "--out", str(far)]) == 0
    low_argv = [*base, "--clearance-chords", "2.3", "--params", str(params), "--out", str(low)]
    assert cli(low_argv) == 0
    far_summary = json.loads((far / "summary.json").read_text())
    low_summary = json.loads((low / "summary.json").read_text())
    assert far_summary["clearance_chords"] is None
    assert low_summary["lift_n"] == pytest.approx(far_summary["lift_n"], rel=1e-6)


def test_export_mjcf_writes_a_loadable_model(tmp_path: Path, capsys) -> None:
    out = tmp_path / "models" / "hover.xml"
    assert cli(["export-mjcf", "hover", "--out", str(out)]) == 0
    assert "hover" in capsys.readouterr().out
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.opt.timestep == pytest.approx(1e-4)
    assert model.nu == 2
    assert int(np.sum(model.jnt_type == mujoco.mjtJoint.mjJNT_FREE)) == 1
    assert not list(out.parent.glob("*.tmp"))


def test_export_mjcf_of_a_world_file(tmp_path: Path) -> None:
    world = tmp_path / "box.toml"
    world.write_text(
        'name = "box"\n[[box]]\ncenter = [0.5, 0.0, 0.05]\nsize = [0.1, 0.1, 0.1]\n'
        "[mission]\nstart = [0.0, 0.0]\ngoal = [1.0, 0.0]\n"
    )
    out = tmp_path / "box.xml"
    assert cli(["export-mjcf", str(world), "--out", str(out)]) == 0
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.geom("box0").size == pytest.approx([0.05, 0.05, 0.05])


def test_bench_reports_timings(capsys) -> None:
    assert cli(["bench", "--seconds", "0.02", "--repeats", "1", "--sweep-trials", "0"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert "sweep_speedup" not in report
    assert report["world"] == "hover"
    # the same simulated time at the flight's physics rate for every measurement
    assert report["simulated_s"] == pytest.approx(0.02) and report["physics_rate_hz"] == 1e4
    for name in ("bare", "plant", "closed_loop"):
        assert math.isfinite(report[f"{name}_us_per_step"]) and report[f"{name}_us_per_step"] > 0
    assert mujoco.get_mjcb_passive() is None  # the bench's plants are gone


def test_bare_stepping_is_refused_while_a_plant_is_live() -> None:
    # a live plant's aerodynamics callback would be timed as part of bare MuJoCo
    from flapnav.experiments.bench import _bare
    from flapnav.sim.plant import Plant
    from flapnav.world import load_world

    world = load_world("hover")
    plant = Plant(world, RobotParams(), rng=np.random.default_rng(0))
    try:
        with pytest.raises(RuntimeError, match="bare"):
            _bare(build_mjcf(RobotParams(), world), np.zeros((2, 2)), 5)
    finally:
        plant.close()


@pytest.mark.slow
def test_bench_measures_a_sweeps_throughput_on_one_worker_and_on_all_cores(capsys) -> None:
    assert cli(["bench", "--seconds", "0.02", "--repeats", "1", "--sweep-trials", "2"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["sweep_trials"] == 2 and report["sweep_workers"] >= 1
    one, all_ = (
        report["sweep_one_worker_flights_per_min"],
        report["sweep_all_workers_flights_per_min"],
    )
    assert one > 0.0 and all_ > 0.0 and report["sweep_speedup"] > 0.0


# --- bad input ----------------------------------------------------------------------------

BAD_WORLD = 'name = "bad"\nflor = true\n[mission]\nstart = [0.0, 0.0]\ngoal = [0.0, 0.0]\n'


def _bad_cases() -> list[tuple[str, list[str], dict[str, str], tuple[str, ...]]]:
    """(id, argv with {tmp}, files to write, strings the error must contain)."""
    stand = ["stand", "--wingbeats", "3", "--out", "{tmp}/out"]
    export = ["--out", "{tmp}/out/model.xml"]
    return [
        ("missing-params", [*stand, "--params", "{tmp}/absent.toml"], {}, ("absent.toml", ": -:")),
        (
            "unknown-param-key",
            [*stand, "--params", "{tmp}/p.toml"],
            {"p.toml": "[motor]\nresistanse_ohm = 13.0\n"},
            ("p.toml", "motor.resistanse_ohm", "unknown key"),
        ),
        (
            "wrong-param-type",
            [*stand, "--params", "{tmp}/p.toml"],
            {"p.toml": '[motor]\nresistance_ohm = "high"\n'},
            ("p.toml", "motor.resistance_ohm", "number"),
        ),
        (
            "negative-param",
            [*stand, "--params", "{tmp}/p.toml"],
            {"p.toml": "[motor]\nresistance_ohm = -12.4\n"},
            ("p.toml", "motor.resistance_ohm", "> 0"),
        ),
        ("negative-voltage", [*stand, "--voltage", "-3"], {}, ("--voltage",)),
        ("negative-voltage-eq", [*stand, "--voltage=-3"], {}, ("--voltage",)),
        ("wall-without-distance", [*stand, "--wall-side", "front"], {}, ("--wall-distance-m",)),
        ("unknown-world", ["export-mjcf", "atlantis", *export], {}, ("atlantis", "built-in")),
        (
            "bad-world-key",
            ["export-mjcf", "{tmp}/w.toml", *export],
            {"w.toml": BAD_WORLD},
            ("w.toml", "flor", "unknown key"),
        ),
        (
            "calibrate-one-voltage",
            ["calibrate", "ground", "--voltages", "10", "--out", "{tmp}/out"],
            {},
            ("--voltages", "two voltages"),
        ),
        (
            "calibrate-wall-one-voltage",
            ["calibrate", "wall", "--voltages", "12", "12", "--out", "{tmp}/out"],
            {},
            ("--voltages", "two voltages"),
        ),
        ("video-zero-fps", ["video", "{tmp}", "--fps", "0", "--out", "{tmp}/out"], {}, ("--fps",)),
        (
            "video-negative-width",
            ["video", "{tmp}", "--width", "-5", "--out", "{tmp}/out"],
            {},
            ("--width", "16 pixels"),
        ),
        (
            "export-bad-params",
            ["export-mjcf", "hover", *export, "--params", "{tmp}/p.toml"],
            {"p.toml": "[wing]\nlength_m = true\n"},
            ("p.toml", "wing.length_m"),
        ),
    ]


@pytest.mark.parametrize(
    ("argv", "files", "expected"),
    [pytest.param(a, f, e, id=i) for i, a, f, e in _bad_cases()],
)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(
    tmp_path: Path, capsys, argv: list[str], files: dict[str, str], expected: tuple[str, ...]
) -> None:
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    status = cli([arg.replace("{tmp}", str(tmp_path)) for arg in argv])
    captured = capsys.readouterr()
    assert status == 2
    error = captured.err.strip()
    assert error.count("\n") == 0, error
    assert error.startswith("flapnav")
    assert "error" in error and "Traceback" not in error
    for text in expected:
        assert text in error, (text, error)
    assert not (tmp_path / "out").exists()


# --- the installed console script --------------------------------------------------------


def test_console_script_runs(tmp_path: Path) -> None:
    script = Path(sys.executable).parent / "flapnav"
    assert script.exists(), script
    out = tmp_path / "script"
    completed = subprocess.run(
        [str(script), "stand", "--far", "--wingbeats", "6", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert completed.returncode == 0, completed.stderr
    assert completed.stderr == ""
    header, rows = read_stand_csv(out / "stand.csv")
    assert header == HEADER and rows.shape == (6, len(STAND_COLUMNS))
    assert (out / "summary.json").exists() and (out / "stand_wingbeat.png").exists()
