"""Shared fixtures of the simulator tests: cached stand runs and small worlds built in code.

A stand run of 40 wingbeats costs a fraction of a second; several test modules need the same
runs (the far-field 12 V baseline, the 3.3 c̄ baseline), so they are computed once per test
session, keyed by the (frozen, hashable) experiment configuration and parameters.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from flapnav.params import RobotParams
from flapnav.sim.rig import StandConfig, StandResult, run_stand
from flapnav.world import World, parse_world

SEED = 0

StandRunner = Callable[..., StandResult]


@pytest.fixture(scope="session")
def stand_run() -> StandRunner:
    """``stand_run(config, params=None)``: the :class:`StandResult`, seed 0, cached."""
    cache: dict[tuple[StandConfig, RobotParams], StandResult] = {}

    def run(config: StandConfig, params: RobotParams | None = None) -> StandResult:
        key = (config, params or RobotParams())
        if key not in cache:
            cache[key] = run_stand(config, key[1], rng=np.random.default_rng(SEED))
        return cache[key]

    return run


def _make_world(body: str, name: str = "test") -> World:
    text = f'name = "{name}"\n{body}\n'
    if "[mission]" not in body:
        text += "[mission]\nstart = [0.0, 0.0]\ngoal = [0.0, 0.0]\n"
    return parse_world(text, f"{name}.toml")


@pytest.fixture(scope="session")
def make_world() -> Callable[..., World]:
    """``make_world(body, name="test")``: a world parsed from the TOML ``body`` (boxes,
    dropouts, gusts...), with a mission at the origin unless ``body`` has a ``[mission]``."""
    return _make_world
