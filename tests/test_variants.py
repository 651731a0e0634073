"""Variant worlds (examples/variants): the built-ins changed one thing at a time."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from flapnav.experiments.flight import FlightOptions, Status, fly
from flapnav.world import load_world

VARIANTS = Path(__file__).parents[1] / "examples" / "variants"


def _generator():
    spec = importlib.util.spec_from_file_location("make_variants", VARIANTS / "make_variants.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_variant_files_are_what_their_generator_writes_and_they_load() -> None:
    variants = _generator().VARIANTS
    assert len(variants) >= 9
    for name, text in variants.items():
        assert (VARIANTS / name).read_text() == text, name
        load_world(VARIANTS / name)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["corridor-right", "corridor-narrow"])
def test_corridor_variants_are_flown_without_touching(tmp_path, name) -> None:
    result = fly(load_world(VARIANTS / f"{name}.toml"), tmp_path, FlightOptions(seed=0, sense=True))
    assert result.status == Status.REACHED_GOAL
    assert result.metrics["collisions_true"] == 0
    assert result.metrics["terrain_rmse_m"] < 0.005


@pytest.mark.slow
def test_an_offset_wall_is_felt_and_gone_round(tmp_path) -> None:
    world = load_world(VARIANTS / "wall-offset-left.toml")
    result = fly(world, tmp_path, FlightOptions(seed=0, sense=True))
    assert result.status == Status.REACHED_GOAL
    assert result.metrics["collisions_detected"] >= 1
    xs = np.array([o["x"] for o in json.loads((tmp_path / "map.json").read_text())["obstacles"]])
    # most points on the wall's face; a false strike off the wall may add one or two
    assert np.median(xs) < 0.02 and np.mean(xs < 0.02) >= 0.7
