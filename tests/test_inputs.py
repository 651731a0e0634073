"""Bad input gets one clear line naming the input and the reason, exit 2, nothing written:
command-line arguments, output paths, parameter files, recordings, and the Python API."""

from __future__ import annotations

import math

import numpy as np
import pytest

import flapnav
from flapnav.cli import EXIT_BAD_INPUT, main
from flapnav.config import ConfigError
from flapnav.experiments.flight import FlightOptions
from flapnav.experiments.sweep import sweep
from flapnav.params import load_params
from flapnav.recorded import read_csv
from flapnav.world import load_world


def _bad_params(tmp_path, text: str) -> str:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return str(path)


CASES = {
    "fly seed": (["fly", "hover", "--seed", "-1"], "--seed"),
    "stand seed": (["stand", "--seed", "-1"], "--seed"),
    "sweep seed": (["sweep", "hover", "--trials", "2", "--seed", "-1"], "--seed"),
    "stand voltage beyond the driver": (["stand", "--voltage", "100"], "--voltage"),
    "hover of 30 years": (["fly", "hover", "--duration", "1e9"], "--duration"),
    "zero wingbeats": (["stand", "--wingbeats", "0"], "--wingbeats"),
    "zero flights": (["fly", "hover", "--flights", "0"], "--flights"),
    "zero trials": (["sweep", "hover", "--trials", "0"], "--trials"),
    "nan clearance": (["stand", "--clearance-chords", "nan"], "--clearance-chords"),
}


@pytest.mark.parametrize("case", CASES, ids=list(CASES))
def test_bad_arguments_exit_2_with_one_line_and_nothing_written(tmp_path, capsys, case):
    argv, name = CASES[case]
    out = tmp_path / "out"
    if "--out" not in argv:
        argv = [*argv, "--out", str(out)]
    assert main(argv) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert name in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


def _out_cases(tmp_path):
    a_file = tmp_path / "a-file"
    a_file.write_text("x")
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    return {
        "at a file": a_file,
        "inside a file": a_file / "run",
        "unwritable": "/proc/flapnav/run",
        "a folder of someone else's files": foreign,
    }


COMMANDS = {
    "fly": ["fly", "hover", "--duration", "1"],
    "stand": ["stand", "--wingbeats", "4"],
    "sweep": ["sweep", "hover", "--trials", "1", "--duration", "1"],
    "calibrate ground": ["calibrate", "ground", "--voltages", "10", "12"],
    "calibrate wall": ["calibrate", "wall", "--voltages", "10", "12"],
    "calibrate flight": ["calibrate", "flight", "--flights", "1"],
    "strikes": ["strikes", "--seeds", "1"],
    "benchmark": ["benchmark", "--kinds", "gust", "--per-kind", "1", "--split", "dev"],
}


@pytest.mark.parametrize("command", COMMANDS, ids=list(COMMANDS))
def test_output_folders_are_checked_before_any_work(tmp_path, capsys, command):
    for where, out in _out_cases(tmp_path).items():
        assert main([*COMMANDS[command], "--out", str(out)]) == EXIT_BAD_INPUT, where
        err = capsys.readouterr().err
        assert str(out) in err and "Traceback" not in err, where
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file", "foreign"]
    assert [p.name for p in (tmp_path / "foreign").iterdir()] == ["notes.txt"]


def test_output_files_are_checked_before_any_work(tmp_path, capsys):
    folder = tmp_path / "model"
    folder.mkdir()
    assert main(["export-mjcf", "hover", "--out", str(folder)]) == EXIT_BAD_INPUT
    assert "is a folder" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == [folder] and not list(folder.iterdir())
    run = tmp_path / "run"
    assert main(["fly", "hover", "--duration", "0.5", "--no-sensing", "--out", str(run)]) == 0
    capsys.readouterr()
    (run / "flight.mp4").mkdir()
    assert main(["video", str(run)]) == EXIT_BAD_INPUT
    assert "flight.mp4" in capsys.readouterr().err


PARAMS = {
    "a physics step longer than the tick": "[sim]\nphysics_dt_s = 0.01\n",
    "a step that does not divide the tick": "[sim]\nphysics_dt_s = 0.00015\n",
    "a ring of no segments": "[body]\nlanding_ring_segments = 0\n",
    "an ADC of no bits": "[current_sense]\nadc_bits = 0\n",
}


@pytest.mark.parametrize("case", PARAMS, ids=list(PARAMS))
def test_parameter_files_that_cannot_be_simulated_exit_2(tmp_path, capsys, case):
    path = _bad_params(tmp_path, PARAMS[case])
    with pytest.raises(ConfigError, match=r"bad\.toml"):
        load_params(path)
    out = tmp_path / "out"
    assert main(["stand", "--wingbeats", "4", "--params", path, "--out", str(out)]) == 2
    key = PARAMS[case].split("\n")[1].split(" =")[0]
    assert key in capsys.readouterr().err and not out.exists()


def test_a_byte_order_mark_is_accepted_in_toml_and_csv(tmp_path):
    params = tmp_path / "bom.toml"
    params.write_bytes(b"\xef\xbb\xbf[motor]\nresistance_ohm = 13.0\n")
    assert load_params(params).motor.resistance_ohm == 13.0
    world = tmp_path / "bom-world.toml"
    world.write_bytes(b'\xef\xbb\xbfname = "bom"\n[mission]\nstart = [0, 0]\ngoal = [0, 0]\n')
    assert load_world(world).name == "bom"
    csv = tmp_path / "bom.csv"
    rows = "".join(f"{k * 5e-4:.4f},10,10,0.2,0.2\n" for k in range(100))
    header = "t_s,voltage_left_v,voltage_right_v,current_left_a,current_right_a\n"
    csv.write_bytes(b"\xef\xbb\xbf" + (header + rows).encode())
    assert read_csv(csv).samples == 100


def test_recorded_currents_beyond_any_motor_are_refused(tmp_path, capsys):
    csv = tmp_path / "spike.csv"
    rows = [f"{k * 5e-4:.4f},10,10,0.2,0.2" for k in range(100)]
    rows[41] = "0.0205,10,10,1e30,0.2"
    header = "t_s,voltage_left_v,voltage_right_v,current_left_a,current_right_a"
    csv.write_text("\n".join([header, *rows]) + "\n")
    with pytest.raises(ConfigError, match=r"current_left_a\[41\].*line 43"):
        read_csv(csv)
    assert main(["sense", str(csv), "--out", str(tmp_path / "out")]) == 2
    assert "current_left_a[41]" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_the_python_api_checks_as_the_command_line_does(tmp_path):
    with pytest.raises(ConfigError, match="workers"):
        sweep("hover", 2, workers=0, out_dir=tmp_path / "sweep")
    with pytest.raises(ConfigError, match="trials"):
        sweep("hover", 0, out_dir=tmp_path / "sweep")
    with pytest.raises(ConfigError, match="hover_s"):
        FlightOptions(hover_s=-1.0)
    with pytest.raises(ConfigError, match="seed"):
        FlightOptions(seed=-1)
    with pytest.raises(ConfigError, match="hover_s"):
        flapnav.fly("hover", tmp_path / "fly", hover_s=-1.0)
    with pytest.raises(ConfigError, match="wingbeats"):
        flapnav.stand(tmp_path / "stand", wingbeats=0)
    with pytest.raises(ConfigError, match="voltage_v"):
        flapnav.stand(tmp_path / "stand", voltage_v=100.0)
    assert not list(tmp_path.iterdir())


def test_a_non_finite_action_is_refused_by_the_environment():
    import gymnasium as gym

    env = gym.make("flapnav/Hover-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([math.nan, 0.0, 0.0, 0.0], dtype=np.float32))
    env.close()
