"""Tests of flapnav.config: errors, TOML reading, dataclass overrides and their validation."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import pytest

from flapnav.config import (
    ConfigError,
    check_value,
    override_dataclass,
    read_toml,
    sign_constraint,
)
from flapnav.params import RobotParams, load_params

FILE = "params.toml"


def _as_toml_table(value: Any) -> Any:
    """A dataclass as the nested dict/list structure tomllib would return for it."""
    if dataclasses.is_dataclass(value):
        return {f.name: _as_toml_table(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple):
        return [_as_toml_table(item) for item in value]
    return value


def _error(table: dict[str, Any]) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        override_dataclass(RobotParams(), table, FILE)
    return info.value


def test_config_error_message_and_attributes() -> None:
    err = ConfigError("a.toml", "box[2].size", "must be > 0")
    assert (err.file, err.key, err.reason) == ("a.toml", "box[2].size", "must be > 0")
    assert str(err) == "a.toml: box[2].size: must be > 0"


def test_read_toml_reads_a_file(tmp_path: Path) -> None:
    path = tmp_path / "ok.toml"
    path.write_text('[motor]\nresistance_ohm = 13.0\nname = "x"\n', encoding="utf-8")
    assert read_toml(path) == {"motor": {"resistance_ohm": 13.0, "name": "x"}}


def test_read_toml_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "absent.toml"
    with pytest.raises(ConfigError) as info:
        read_toml(path)
    assert (info.value.file, info.value.key) == (str(path), "-")
    assert "cannot read" in info.value.reason


def test_read_toml_syntax_error(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("[motor\nresistance_ohm = 13.0\n", encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        read_toml(path)
    assert (info.value.file, info.value.key) == (str(path), "-")
    assert "invalid TOML" in info.value.reason


def test_override_nested_tables() -> None:
    defaults = RobotParams()
    table = {
        "motor": {"resistance_ohm": 13.0},
        "ground_effect": {"enabled": False},
        "body": {"torso": {"mass_kg": 0.011}, "landing_ring_segments": 16},
        "aero": {"cop_coeff": [0.5, -0.3, 0.0, 0.0]},
    }
    params = override_dataclass(defaults, table, FILE)
    assert isinstance(params, RobotParams)
    assert params.motor.resistance_ohm == 13.0
    assert params.ground_effect.enabled is False
    assert params.body.torso.mass_kg == 0.011
    assert params.body.torso.com_m == defaults.body.torso.com_m
    assert params.body.landing_ring_segments == 16
    assert params.aero.cop_coeff == (0.5, -0.3, 0.0, 0.0)
    assert params.motor.gear_ratio == defaults.motor.gear_ratio
    assert params.wing == defaults.wing
    assert defaults == RobotParams(), "the input must not be mutated"


def test_int_accepted_for_float_and_stored_as_float() -> None:
    params = override_dataclass(RobotParams(), {"motor": {"resistance_ohm": 13}}, FILE)
    assert params.motor.resistance_ohm == 13.0
    assert type(params.motor.resistance_ohm) is float
    vec = override_dataclass(RobotParams(), {"imu": {"gyro_bias_std_rad_s": [1, 0, 2]}}, FILE)
    assert vec.imu.gyro_bias_std_rad_s == (1.0, 0.0, 2.0)
    assert all(type(v) is float for v in vec.imu.gyro_bias_std_rad_s)


def test_defaults_round_trip_empty_table() -> None:
    assert override_dataclass(RobotParams(), {}, FILE) == RobotParams()


def test_defaults_round_trip_full_table_passes_validation() -> None:
    table = _as_toml_table(RobotParams())
    assert override_dataclass(RobotParams(), table, FILE) == RobotParams()


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"colour": 1}, "colour"),
        ({"motor": {"resistance": 13.0}}, "motor.resistance"),
        ({"body": {"torso": {"mass": 0.01}}}, "body.torso.mass"),
        ({"body": {"total_mass_kg": 0.01}}, "body.total_mass_kg"),
    ],
)
def test_unknown_key(table: dict[str, Any], key: str) -> None:
    err = _error(table)
    assert (err.file, err.key) == (FILE, key)
    assert "unknown key" in err.reason


def test_unknown_key_suggests_a_close_name() -> None:
    assert "resistance_ohm" in _error({"motor": {"resistance_ohms": 13.0}}).reason


@pytest.mark.parametrize(
    ("table", "key", "reason"),
    [
        ({"motor": {"resistance_ohm": "12"}}, "motor.resistance_ohm", "expected a number"),
        ({"motor": {"resistance_ohm": True}}, "motor.resistance_ohm", "got boolean"),
        ({"body": {"landing_ring_segments": 12.0}}, "body.landing_ring_segments", "integer"),
        ({"body": {"landing_ring_segments": True}}, "body.landing_ring_segments", "integer"),
        ({"terms": {"gravity": 1}}, "terms.gravity", "expected a boolean"),
        ({"motor": 3.0}, "motor", "expected a table"),
        ({"motor": {"resistance_ohm": {"a": 1}}}, "motor.resistance_ohm", "got table"),
        ({"imu": {"gyro_bias_std_rad_s": 0.1}}, "imu.gyro_bias_std_rad_s", "expected an array"),
        ({"imu": {"gyro_bias_std_rad_s": [0.1, "a", 0.1]}}, "imu.gyro_bias_std_rad_s[1]", "number"),
    ],
)
def test_wrong_type(table: dict[str, Any], key: str, reason: str) -> None:
    err = _error(table)
    assert (err.file, err.key) == (FILE, key)
    assert reason in err.reason


def test_wrong_tuple_length() -> None:
    err = _error({"imu": {"gyro_bias_std_rad_s": [0.1, 0.2]}})
    assert err.key == "imu.gyro_bias_std_rad_s"
    assert "3 values, got 2" in err.reason
    err = _error({"body": {"torso": {"inertia_kg_m2": [1.0, 2.0, 3.0]}}})
    assert err.key == "body.torso.inertia_kg_m2"
    assert "6 values, got 3" in err.reason


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite(value: float) -> None:
    err = _error({"sim": {"gravity_m_s2": value}})
    assert err.key == "sim.gravity_m_s2"
    assert "finite" in err.reason
    err = _error({"body": {"torso": {"com_m": [0.0, value, 0.0]}}})
    assert err.key == "body.torso.com_m[1]"


@pytest.mark.parametrize("value", [0.0, -1.0, 0])
def test_non_positive_resistance(value: float) -> None:
    err = _error({"motor": {"resistance_ohm": value}})
    assert (err.file, err.key) == (FILE, "motor.resistance_ohm")
    assert "must be > 0" in err.reason


@pytest.mark.parametrize(
    ("section", "name"),
    [
        ("sim", "physics_dt_s"),
        ("imu", "rate_hz"),
        ("wing", "length_m"),
        ("aero", "air_density_kg_m3"),
        ("motor", "rotor_inertia_kg_m2"),
        ("joints", "limit_time_constant_s"),
    ],
)
def test_non_positive_physical_quantities(section: str, name: str) -> None:
    assert _error({section: {name: 0.0}}).key == f"{section}.{name}"


def test_signed_and_zero_values_allowed_where_meaningful() -> None:
    table = {
        "body": {"landing_ring_height_m": -0.05, "torso": {"com_m": [-1e-3, 0.0, -2e-3]}},
        "joints": {"stroke_mid_rad": -0.1},
        "contact": {"margin_m": 0.0},
        "motor": {"coulomb_friction_n_m": 0.0},
        "imu": {"gyro_noise_rad_s": 0.0},
        "mocap": {"delay_s": 0.0},
        "sim": {"gravity_m_s2": 0.0},
    }
    params = override_dataclass(RobotParams(), table, FILE)
    assert params.body.landing_ring_height_m == -0.05
    assert params.contact.margin_m == 0.0
    assert _error({"contact": {"margin_m": -0.001}}).key == "contact.margin_m"
    assert ">= 0" in _error({"motor": {"coulomb_friction_n_m": -1e-6}}).reason


@pytest.mark.parametrize(
    ("name", "rule"),
    [
        ("resistance_ohm", "> 0"),
        ("sample_rate_hz", "> 0"),
        ("mass_kg", "> 0"),
        ("air_density_kg_m3", "> 0"),
        ("rotor_inertia_kg_m2", "> 0"),
        ("landing_ring_height_m", None),
        ("torso_center_m", None),
        ("stroke_mid_rad", None),
        ("margin_m", ">= 0"),
        ("gyro_noise_rad_s", ">= 0"),
        ("gear_ratio", None),
        ("limit_damping_ratio", None),
        ("lift_peak_chords", None),
    ],
)
def test_sign_constraint(name: str, rule: str | None) -> None:
    assert sign_constraint(name) == rule


def test_check_value_variable_tuple() -> None:
    hint = tuple[tuple[float, float], ...]
    assert check_value([[1, 2], [3.5, 4]], hint, FILE, "w") == ((1.0, 2.0), (3.5, 4.0))
    assert check_value([], hint, FILE, "w") == ()
    with pytest.raises(ConfigError) as info:
        check_value([[1, 2], [3]], hint, FILE, "w")
    assert info.value.key == "w[1]"


def test_load_params_from_file(tmp_path: Path) -> None:
    path = tmp_path / "robot.toml"
    path.write_text("[motor]\nresistance_ohm = 13.0\n\n[ground_effect]\nenabled = false\n")
    params = load_params(path)
    assert params.motor.resistance_ohm == 13.0
    assert params.ground_effect.enabled is False
    path.write_text("[motor]\nresistance_ohm = -1\n")
    with pytest.raises(ConfigError) as info:
        load_params(path)
    assert (info.value.file, info.value.key) == (str(path), "motor.resistance_ohm")
