"""The flight software's nominal model (flight/config.py ModelParams) against the simulated
robot: thrust map and the three torque maps re-identified on the test stand, within 20 %.
If the simulator's physics changes, this says the firmware's model must be re-identified."""

import numpy as np
import pytest

from flapnav.flight.config import ModelParams
from flapnav.flight.waveform import WingKinematics, wing_voltages
from flapnav.frames import MotorCommand
from flapnav.params import RobotParams
from flapnav.sim.rig import StandConfig, run_stand, stand_plant

MODEL = ModelParams()


def mean_torque_and_lift(kinematics: WingKinematics, wingbeats: int = 24):
    """Cycle-mean aerodynamic torque about the torso origin and lift, far from any ground."""
    params = RobotParams()
    f = params.sim.flap_frequency_hz
    with stand_plant(StandConfig(10.0, None, wingbeats), params, np.random.default_rng(0)) as p:
        ticks = int(wingbeats / f / p.tick_dt_s)
        for k in range(ticks):
            if k == ticks // 3:
                p.aero.reset_accumulators()
            p.step(MotorCommand(*wing_voltages(p.t_s, f, kinematics)))
        lift, _, _, steps = p.aero.accumulated()
        return p.aero.accumulated_torque_n_m() / steps, lift / steps


def test_thrust_map():
    lift = {
        v: run_stand(StandConfig(v, None, 40), rng=np.random.default_rng(0)).summary["lift_n"]
        for v in (10.0, 12.0)
    }
    slope = (lift[12.0] - lift[10.0]) / 2.0
    offset = 10.0 - lift[10.0] / slope
    assert slope == pytest.approx(MODEL.thrust_per_volt_n_per_v, rel=0.2)
    assert offset == pytest.approx(MODEL.thrust_offset_v, rel=0.2)


@pytest.mark.parametrize(
    ("kinematics", "axis", "per_unit", "expected"),
    [
        (WingKinematics(10.0, differential_v=1.0), 0, 1.0, MODEL.roll_torque_n_m_per_v),
        (WingKinematics(10.0, bias_v=1.0), 1, 1.0, MODEL.pitch_torque_n_m_per_v),
        (WingKinematics(10.0, split=0.1), 2, 0.1, MODEL.yaw_torque_n_m_per_split),
    ],
)
def test_torque_maps(kinematics, axis, per_unit, expected):
    base, _ = mean_torque_and_lift(WingKinematics(10.0))
    torque, _ = mean_torque_and_lift(kinematics)
    measured = (torque - base)[axis] / per_unit
    assert measured == pytest.approx(expected, rel=0.2)
    others = np.delete(torque - base, axis)
    assert np.abs(others).max() < 0.1 * abs(measured * per_unit)  # the maps are decoupled


@pytest.mark.parametrize("voltage", [9.0, 12.0])
def test_stroke_amplitude_map(voltage):
    """The stroke amplitude the wall mapping takes from the drive (navigation.py)."""
    summary = run_stand(StandConfig(voltage, None, 20), rng=np.random.default_rng(0)).summary
    for side in ("left", "right"):
        measured = summary[f"stroke_amplitude_{side}_rad"] / voltage
        assert measured == pytest.approx(MODEL.stroke_amplitude_rad_per_v, rel=0.05)


def test_wing_geometry_is_the_robots():
    params = RobotParams()
    assert MODEL.wing_length_m == pytest.approx(params.wing.length_m)
    assert MODEL.shoulder_half_width_m == pytest.approx(params.joints.shoulder_half_width_m)
