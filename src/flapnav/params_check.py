"""Physical checks of a whole parameter set, beyond the per-field types and signs.

A parameter file can hold values that are each well-formed yet cannot be simulated (a
physics step that does not divide the onboard tick, a landing ring of no segments, an ADC of
no bits). :func:`check_params` refuses them with a :class:`ConfigError` naming the file, the
key and the reason, before anything is built or written.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from flapnav.config import ConfigError

if TYPE_CHECKING:
    from flapnav.params import RobotParams
    from flapnav.sim.rig import StandConfig

MAX_SEED = 2**63 - 1  # NumPy's SeedSequence takes any non-negative integer; 63 bits are plenty
MIN_RING_SEGMENTS = 3  # a closed ring needs at least a triangle of capsules
ADC_BITS_RANGE = (1, 24)  # 24 bits is the widest converter made
MIN_STEPS_PER_CONSTRAINT = 2.0  # MuJoCo's soft constraints need a time constant ≥ 2 steps


def check_seed(seed: object, where: str) -> int:
    """``seed`` if it is a random seed (a whole number in [0, MAX_SEED]), else ConfigError."""
    if isinstance(seed, bool) or not (isinstance(seed, int) and 0 <= seed <= MAX_SEED):
        raise ConfigError(where, "seed", f"must be a whole number in [0, 2^63 - 1], not {seed!r}")
    return seed


def check_params(params: RobotParams, file: str = "parameters") -> RobotParams:
    """``params`` if it can be simulated, else ConfigError naming ``file`` and the key."""
    sim = params.sim
    ratio = 1.0 / (sim.physics_dt_s * sim.onboard_rate_hz)
    if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
        raise ConfigError(
            file,
            "sim.physics_dt_s",
            f"{sim.physics_dt_s:g} s must divide the onboard tick of "
            f"{1.0 / sim.onboard_rate_hz:g} s into whole steps",
        )
    stiffest_s = min(params.contact.wing_time_constant_s, params.contact.body_time_constant_s)
    if stiffest_s < MIN_STEPS_PER_CONSTRAINT * sim.physics_dt_s:
        raise ConfigError(
            file,
            "sim.physics_dt_s",
            f"{sim.physics_dt_s:g} s is too long for the contacts' {stiffest_s:g} s time "
            f"constant (MuJoCo needs at least {MIN_STEPS_PER_CONSTRAINT:g} steps per constant)",
        )
    contact = params.contact
    if contact.spar_tip_mass_kg <= 0.0 or contact.spar_yield_stiffness_n_per_m <= 0.0:
        raise ConfigError(
            file, "contact.spar_tip_mass_kg", "the spar tip needs a positive mass and stiffness"
        )
    tip_s = math.sqrt(contact.spar_tip_mass_kg / contact.spar_yield_stiffness_n_per_m)
    if tip_s < MIN_STEPS_PER_CONSTRAINT * sim.physics_dt_s:
        raise ConfigError(
            file,
            "contact.spar_yield_stiffness_n_per_m",
            f"the spar tip's {tip_s:g} s time constant (sqrt(mass/stiffness)) is shorter than "
            f"{MIN_STEPS_PER_CONSTRAINT:g} physics steps",
        )
    from flapnav.params import spar_tip, without  # params imports this module

    try:
        without(params.body.leading_edge, spar_tip(params))
    except ValueError as error:
        raise ConfigError(file, "contact.spar_tip_mass_kg", str(error)) from None
    if sim.flap_frequency_hz * 4.0 > sim.onboard_rate_hz:
        raise ConfigError(
            file,
            "sim.flap_frequency_hz",
            f"{sim.flap_frequency_hz:g} Hz leaves under four onboard samples per wingbeat",
        )
    if params.body.landing_ring_segments < MIN_RING_SEGMENTS:
        raise ConfigError(
            file,
            "body.landing_ring_segments",
            f"must be at least {MIN_RING_SEGMENTS} (a closed ring), "
            f"not {params.body.landing_ring_segments}",
        )
    if params.body.landing_strut_count < 1:
        raise ConfigError(file, "body.landing_strut_count", "must be at least 1")
    low, high = ADC_BITS_RANGE
    bits = params.current_sense.adc_bits
    if not low <= bits <= high:
        raise ConfigError(file, "current_sense.adc_bits", f"must lie in [{low}, {high}]: {bits}")
    if not math.isfinite(params.motor.driver_limit_v) or params.motor.driver_limit_v <= 0.0:
        raise ConfigError(file, "motor.driver_limit_v", "must be a positive voltage")
    return params


def check_stand_config(config: StandConfig, params: RobotParams, where: str = "stand") -> None:
    """ConfigError unless the stand experiment ``config`` can be run with ``params``."""
    limit_v = params.motor.driver_limit_v
    if not (math.isfinite(config.voltage_v) and 0.0 < config.voltage_v <= limit_v):
        raise ConfigError(
            where, "voltage_v", f"{config.voltage_v:g} V is outside the driver's (0, {limit_v:g}] V"
        )
    if not (isinstance(config.wingbeats, int) and config.wingbeats >= 1):
        raise ConfigError(where, "wingbeats", f"must be a whole number ≥ 1: {config.wingbeats!r}")
    if config.clearance_chords is not None and not (
        math.isfinite(config.clearance_chords) and config.clearance_chords > 0.0
    ):
        raise ConfigError(where, "clearance_chords", "must be a positive clearance, or None")
    if config.frequency_hz is not None and not (
        math.isfinite(config.frequency_hz) and config.frequency_hz > 0.0
    ):
        raise ConfigError(where, "frequency_hz", "must be a positive frequency, or None")
    if config.wall_side is not None and not (
        math.isfinite(config.wall_distance_m) and config.wall_distance_m > 0.0
    ):
        raise ConfigError(where, "wall_distance_m", "must be a positive distance with a wall")
