"""Regression tests for simulator defects found in review: contact columns, CLI exit codes,
divergence detection on the tick, the mocap dropout window edges, a quiet exit with a
plant left open, and whole-wingbeat averaging on the stand."""

import subprocess
import sys

import numpy as np

from flapnav.cli import main
from flapnav.frames import MotorCommand
from flapnav.params import RobotParams, Terms
from flapnav.sim.plant import Plant
from flapnav.sim.rig import StandConfig, run_stand, stand_plant
from flapnav.world import load_world, parse_world

CONTACTS = ("contact_wing_left", "contact_wing_right", "contact_torso", "contact_gear")


def test_contact_columns_are_zero_before_any_contact():
    with stand_plant(StandConfig(12.0, None, 1), RobotParams(), np.random.default_rng(0)) as plant:
        plant.step(MotorCommand(8.0, 8.0))
        truth = plant.truth()
    assert [truth[c] for c in CONTACTS] == [0.0, 0.0, 0.0, 0.0]


def test_main_returns_2_for_a_bad_argument(tmp_path):
    assert main(["stand", "--voltage", "-3", "--out", str(tmp_path / "o")]) == 2


def test_divergence_is_flagged_on_the_step_it_happens():
    with Plant(load_world("hover"), rng=np.random.default_rng(0)) as plant:
        plant.step(MotorCommand(0.0, 0.0))
        plant.data.qvel[0:3] = 1e3
        plant.step(MotorCommand(0.0, 0.0))
        assert plant.diverged


def test_mocap_dropout_window_matches_world_availability():
    world = parse_world(
        'name="d"\n[[mocap_dropout]]\nstart_s=0.1\nduration_s=0.1\n'
        "[mission]\nstart=[0.0,0.0]\ngoal=[0.0,0.0]\n",
        "d.toml",
    )
    with Plant(world, rng=np.random.default_rng(0)) as plant:
        for _ in range(600):
            frame = plant.step(MotorCommand(0.0, 0.0))
            if frame.mocap_position_m is not None:
                assert world.mocap_available(frame.t_s), frame.t_s
            elif plant.tick % 10 == 0 and plant.tick > 70:
                assert not world.mocap_available(frame.t_s), frame.t_s


def test_unclosed_plant_exits_quietly():
    code = (
        "import numpy as np\nfrom flapnav.sim.plant import Plant\n"
        "from flapnav.world import load_world\n"
        "plant = Plant(load_world('hover'), rng=np.random.default_rng(0))\n"
        "def uses_the_plant():\n    return plant\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0
    assert done.stderr == "", done.stderr


def test_settled_wingbeats_agree_to_one_percent():
    """Whole-wingbeat averaging of a steady robot (disturbances and noise off: they vary it)."""
    steady = RobotParams(terms=Terms(disturbances=False, sensor_noise=False))
    rows = run_stand(StandConfig(12.0, 3.3, 40), steady, rng=np.random.default_rng(0)).rows[13:]
    assert np.ptp(rows[:, 1]) < 0.01 * rows[:, 1].mean()  # lift
    # the on-time reading jumps at each drive zero crossing (sgn V): where that falls between
    # the 2 kHz samples moves a wingbeat's mean by up to ~2 % (the paper averages 60 beats)
    for column in (3, 4):  # current left, current right
        assert np.ptp(rows[:, column]) < 0.03 * rows[:, column].mean()
