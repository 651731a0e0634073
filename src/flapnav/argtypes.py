"""Command-line argument types shared by the ``flapnav`` subcommands.

Each rejects a bad value with one line naming the value and the reason (argparse then exits
with status 2).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

from flapnav.params import MotorParams
from flapnav.params_check import MAX_SEED

MAX_SIM_S = 3600.0
"""Longest simulated flight: an hour is far beyond a 12 g robot's battery, and its log at
2 kHz is already 7.2 million rows."""


def _number(text: str, kind: type) -> int | float:
    try:
        value = kind(text)
    except ValueError:
        what = "a whole number" if kind is int else "a number"
        raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} must be finite")
    return value


def positive(kind: type) -> Callable[[str], int | float]:
    """An argparse type: a finite number of ``kind`` (int or float) above 0."""

    def parse(text: str):
        value = _number(text, kind)
        if not value > 0:
            raise argparse.ArgumentTypeError(f"{text!r} must be a positive finite number")
        return value

    return parse


def in_range(kind: type, low: float, high: float, unit: str = "") -> Callable[[str], int | float]:
    """An argparse type: a number of ``kind`` in (``low``, ``high``] (``unit`` in messages)."""
    suffix = f" {unit}" if unit else ""

    def parse(text: str):
        value = _number(text, kind)
        if not low < value <= high:
            raise argparse.ArgumentTypeError(f"{text!r} must lie in ({low:g}, {high:g}]{suffix}")
        return value

    return parse


def seed(text: str) -> int:
    """An argparse type: a random seed, a whole number in [0, 2^63 − 1]."""
    value = _number(text, int)
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"{text!r} must be a whole number in [0, 2^63 - 1]")
    return value


duration_s = in_range(float, 0.0, MAX_SIM_S, "s")
"""An argparse type: a simulated duration in (0, MAX_SIM_S] seconds."""

drive_voltage_v = in_range(float, 0.0, MotorParams().driver_limit_v, "V (the driver's limit)")
"""An argparse type: a drive amplitude within the motor driver's limit, V."""
