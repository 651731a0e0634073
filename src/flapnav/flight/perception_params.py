"""What perception is tuned by: every hand-set number of the pipeline and its detectors.

:class:`PerceptionParams` holds one table per part (``pipeline``, ``wingbeats``,
``strike_shape``, ``strikes``, ``ground``, ``gusts``, ``direction``, ``reference``). Each
field is named with its unit (``_v``, ``_s``, ``_hz``, ``_a``, ``_wingbeats``; ``_rise`` is
ρ, the fraction of the way from the calibrated free current to the strike bound) or is a
dimensionless ratio; the comment above it gives the unit (or what the ratio is to) and the
physical reason for the value. What was measured or fitted lives in the calibration and
model files instead (``flapnav/data/``).

A TOML file overrides any subset (``flapnav fly --perception FILE``), its tables mirroring
the dataclasses; every run folder holds the values it ran with as ``perception.toml``
(:func:`write_perception`), which reads back the same. The ``direction`` windows shape the
fitted direction model's inputs: changing them calls for refitting that model.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from flapnav.config import ConfigError, override_dataclass, read_toml
from flapnav.logs import write_text_atomic

PERCEPTION_FILE = "perception.toml"  # in every run folder


@dataclass(frozen=True)
class PipelineParams:
    """Which wingbeats reach the detectors, and how long the body's response is kept."""

    # wingbeats skipped after the motors start: the stroke rings up from rest
    settle_wingbeats: int = 4
    # V: how far beyond the calibrated amplitudes and biases their quadratics are trusted
    range_margin_v: float = 0.25
    # σ, dimensionless: the calibrations had equal half-strokes; a split moves current across
    max_split: float = 0.03
    # ρ: strike-shaped wingbeats this far to the bound stay out of the ground's average
    strike_like_rise: float = 0.5
    # s: gyro and motion capture kept after an impact: the strike window's 40 wingbeats at 21 Hz
    confirm_after_impact_s: float = 1.9
    # s: gyro and motion capture kept before an impact: the features' 6 wingbeats at 20 Hz
    lookback_s: float = 0.3
    # wingbeats of rises kept: confirm_after_impact_s at wingbeats of up to 42 Hz
    rise_history_wingbeats: int = 80


@dataclass(frozen=True)
class WingbeatParams:
    """How a wingbeat is cut from the drive voltage and its currents filtered (the stand's
    calibrations were measured with these)."""

    # Hz: the currents' low-pass (paper): passes the half-strokes' harmonics, not the ripple
    cutoff_hz: float = 200.0
    # Butterworth order: its lag, about 1 ms at 200 Hz, is small against a 15 ms half-stroke
    filter_order: int = 2
    # ratio to the drive amplitude: a crossing counts this far past the bias: noise splits none
    hysteresis_fraction: float = 0.05
    # V: a smaller drive is a motor idling, not a wing flapping
    min_amplitude_v: float = 0.5
    # s: a shorter cycle (above 100 Hz) is a glitch: the wings resonate near 34 Hz
    min_period_s: float = 0.01
    # s: a longer cycle (below 10 Hz) is a stopped motor
    max_period_s: float = 0.1


@dataclass(frozen=True)
class StrikeShapeParams:
    """A strike's shape in one wing's half-stroke rises, as ratios to the level judged."""

    # ratio to the level: the loaded half rises this far above the other: a touch loads one half
    lopsided: float = 0.2
    # ratio to the level: the lowest the other half falls on the stand, where the body is held
    other_rise: float = -0.5
    # ratio to the loaded half's rise, in free flight: the recoil, so the other half's fall, grows
    recoil_rise: float = -0.7
    # ratio to the level: the other wing's larger rise stays above: a side gust unloads both halves
    other_wing_floor: float = -0.2


@dataclass(frozen=True)
class StrikeParams:
    """The strike detector: when hits confirm an event, and the free current's baseline."""

    # wingbeats: a touch lasts milliseconds; the window spans the bounce back to the wall
    window_wingbeats: int = 40
    # hits in the window: the robot bounces back to a wall and meets it again; noise does not
    confirm_wingbeats: int = 2
    # wingbeats from the first hit to the last: hits in a row can be one touch and its recoil
    min_span_wingbeats: int = 2
    # wingbeats free before the wings raise a new event: the body's recoil settles
    clear_wingbeats: int = 6
    # wingbeats the baseline averages: drift (heat, clearance) takes seconds, a touch a wingbeat
    baseline_wingbeats: float = 100.0
    # ratio to the free current: the baseline's largest offset, beyond any drift
    baseline_limit: float = 0.15
    # ρ: a wing this strike-shaped teaches the baseline nothing: a touch is not the free current
    freeze_rise: float = 0.5
    # V: wings steadily driven further apart are not judged: the stand drove both alike
    max_differential_v: float = 0.9
    # wingbeats of the median a rise jumps from: a gust's plateau fills it, a touch does not
    plateau_wingbeats: int = 6
    # ρ: a touch lifts the loaded half this far above that median at once; a gust climbs
    min_jump: float = 0.3
    # ρ: above this a rise counts, plateau or not: no gust loads a half-stroke this far
    sustained_rise: float = 1.5


@dataclass(frozen=True)
class GroundParams:
    """The ground detector: the clearance state and estimate from the cycle-mean currents."""

    # wingbeats per reading: the clearance changes over many, the current scatters beat to beat
    smoothing_wingbeats: int = 4
    # readings in a row for a new clearance state: one noisy reading does not move the robot
    confirm_wingbeats: int = 3
    # ratio: one wingbeat's cycle-mean current scatter to its value, the estimate's uncertainty
    relative_scatter: float = 0.0015
    # ratio to the far field's drop: a current nearer the far one reads no clearance: flat there
    ceiling_fraction: float = 0.05


@dataclass(frozen=True)
class GustParams:
    """The gust detector: a sustained, smooth shift of both wings' loading."""

    # wingbeats averaged: a gust lasts many, the scatter from beat to beat averages out
    smoothing_wingbeats: int = 5
    # wingbeats in a row over the threshold: a gust is sustained, a touch lasts one or two
    confirm_wingbeats: int = 4
    # calm wingbeats that end an episode: a gust fades over several
    clear_wingbeats: int = 10
    # ratio to the mean free current: a head or tail wind's forward-minus-backward shift
    axial_threshold: float = 0.004
    # ratio to the mean free current: a side wind's shift between the two wings
    side_threshold: float = 0.006
    # A: the least axial shift judged, above the smoothed half-stroke means' noise
    axial_floor_a: float = 0.0006
    # A: the least side shift judged, above the smoothed half-stroke means' noise
    side_floor_a: float = 0.0009
    # ρ: a strike-shaped rise this far to the bound is an impact, not a gust: the average restarts
    strike_rise: float = 0.75
    # wingbeats the gust baseline averages: it follows the free current's drift within a second
    baseline_wingbeats: float = 20.0
    # ratio to the free current: the gust baseline's largest offset, beyond any drift
    baseline_limit: float = 0.15
    # wingbeats learnt before anything is judged: the baseline's offsets settle first
    warmup_wingbeats: int = 10
    # wingbeats a calm one waits to be learnt: a gust's onset shows before it is learnt
    learn_delay_wingbeats: int = 6
    # ratio to the threshold, each wing, one sign: a head or tail wind loads both wings alike
    axial_agreement: float = 0.5
    # ratio of the wings' opposite shifts, smaller to larger: a side wind raises one, lowers one
    side_balance: float = 0.2
    # ratio to the threshold: below it a wingbeat is calm: learnt, and counted to an episode's end
    calm_fraction: float = 0.5


@dataclass(frozen=True)
class DirectionParams:
    """The windows of the direction classifier's features around the impact, in wingbeats
    (the package's direction model was fitted with these)."""

    # wingbeats after the impact whose largest rises count: the recoil's
    after_wingbeats: int = 3
    # wingbeats before the impact's: the body's motion before the touch
    baseline_wingbeats: int = 3
    # wingbeats from the impact to the velocity after's start: motion capture lags about one
    velocity_after_start_wingbeats: int = 1
    # wingbeats from the impact to the velocity after's end: the wall's push back has shown
    velocity_after_end_wingbeats: int = 4


@dataclass(frozen=True)
class ReferenceParams:
    """The in-flight reference's fit of a current scale and a ground-effect depth k."""

    # wingbeats at 3.3 c̄ the prior k = 1 weighs: a reference far from the ground keeps k = 1
    prior_wingbeats: float = 1.0
    # ratio k: a smaller fitted depth amplifies noise, not depth
    min_depth_gain: float = 0.5
    # ratio k: a larger fitted depth amplifies noise, not depth
    max_depth_gain: float = 2.0
    # a recording without marks references itself over the floor it took off from (pad_marks)
    # m: that floor's reach, as far as a hover drifts
    pad_radius_m: float = 0.15
    # s: a height held this long is a hover, not the climb or the descent
    pad_steady_s: float = 0.3
    # m: held within this, a tenth of a chord
    pad_steady_m: float = 0.003
    # the protocol descends about 2 c̄ (4 cm) to its lower hover; a hover holds within 3 mm
    # m: a steady hover this much below an earlier one is the reference's lower hover
    pad_descent_m: float = 0.01
    # V: below this drive the motors are off and the robot rests on its gear
    pad_drive_off_v: float = 0.5


@dataclass(frozen=True)
class PerceptionParams:
    """Every hand-set number of perception, one table per part (module docstring)."""

    pipeline: PipelineParams = field(default_factory=PipelineParams)
    wingbeats: WingbeatParams = field(default_factory=WingbeatParams)
    strike_shape: StrikeShapeParams = field(default_factory=StrikeShapeParams)
    strikes: StrikeParams = field(default_factory=StrikeParams)
    ground: GroundParams = field(default_factory=GroundParams)
    gusts: GustParams = field(default_factory=GustParams)
    direction: DirectionParams = field(default_factory=DirectionParams)
    reference: ReferenceParams = field(default_factory=ReferenceParams)


# the checks beyond type and sign: every number must be > 0 (a count, a length of time, a
# level, a margin), except those that may be 0 and those of either sign
MAY_BE_ZERO = frozenset(
    {
        "pipeline.settle_wingbeats",
        "pipeline.range_margin_v",
        "pipeline.max_split",
        "strike_shape.lopsided",
        "strikes.min_span_wingbeats",
        "strikes.clear_wingbeats",
        "gusts.warmup_wingbeats",
        "gusts.learn_delay_wingbeats",
        "gusts.side_balance",
        "gusts.axial_agreement",
        "direction.after_wingbeats",
        "direction.velocity_after_start_wingbeats",
    }
)
ANY_SIGN = frozenset(
    {
        "strike_shape.other_rise",
        "strike_shape.recoil_rise",
        "strike_shape.other_wing_floor",
        "strikes.min_jump",
    }
)
BELOW_ONE = frozenset(  # fractions of a whole
    {
        "wingbeats.hysteresis_fraction",
        "ground.ceiling_fraction",
        "strikes.baseline_limit",
        "gusts.baseline_limit",
        "gusts.calm_fraction",
    }
)
ORDERED = (  # (smaller, larger): strictly
    ("wingbeats.min_period_s", "wingbeats.max_period_s"),
    ("reference.min_depth_gain", "reference.max_depth_gain"),
    ("direction.velocity_after_start_wingbeats", "direction.velocity_after_end_wingbeats"),
)


def _leaves(params: PerceptionParams) -> dict[str, Any]:
    """Every number of ``params`` by its dotted key (``strikes.window_wingbeats``)."""
    return {
        f"{table.name}.{f.name}": getattr(getattr(params, table.name), f.name)
        for table in fields(params)
        for f in fields(getattr(params, table.name))
    }


def check_perception(params: PerceptionParams, file: str = "perception") -> PerceptionParams:
    """``params`` if every number lies in its range, else ConfigError naming ``file`` and the
    key."""
    values = _leaves(params)
    for key, value in values.items():
        if key in ANY_SIGN:
            continue
        if value < 0 or (value == 0 and key not in MAY_BE_ZERO):
            bound = ">= 0" if key in MAY_BE_ZERO else "> 0"
            raise ConfigError(file, key, f"must be {bound}, got {value}")
        if key in BELOW_ONE and value >= 1:
            raise ConfigError(file, key, f"must be below 1 (a fraction of a whole), got {value}")
    for low, high in ORDERED:
        if not values[low] < values[high]:
            raise ConfigError(file, high, f"must exceed {low} ({values[low]}), got {values[high]}")
    return params


def load_perception(path: str | Path | None = None) -> PerceptionParams:
    """The defaults, overridden by the TOML file at ``path`` if given (checked)."""
    params = PerceptionParams()
    if path is None:
        return params
    file = str(path)
    return check_perception(override_dataclass(params, read_toml(path), file), file)


def _toml_value(value: int | float) -> str:
    """A number as TOML text that reads back to the same value."""
    return str(value) if isinstance(value, int) else repr(float(value))


def perception_toml(params: PerceptionParams) -> str:
    """The TOML text of every value of ``params`` (:func:`load_perception` reads it back)."""
    lines = [
        "# The perception parameters of this run: units and reasons in",
        "# flapnav/flight/perception_params.py; `--perception FILE` reads this file.",
    ]
    for table in fields(params):
        part = getattr(params, table.name)
        lines += ["", f"[{table.name}]"]
        lines += [f"{f.name} = {_toml_value(getattr(part, f.name))}" for f in fields(part)]
    return "\n".join(lines) + "\n"


def write_perception(params: PerceptionParams, path: str | Path) -> None:
    """Write ``params`` as ``perception.toml`` text at ``path`` (atomically)."""
    write_text_atomic(path, perception_toml(params))
