"""Perception's hand-set numbers in one place (flapnav.flight.perception_params): each with
its unit and reason, overridable from TOML, written into run folders and read back."""

from __future__ import annotations

import ast
import dataclasses
import io
import re
import tokenize
from pathlib import Path

import pytest

import flapnav.flight
from flapnav.cli import EXIT_BAD_INPUT, main
from flapnav.config import ConfigError
from flapnav.experiments import flight
from flapnav.experiments.flight import FlightOptions
from flapnav.flight.calibration import WallBounds
from flapnav.flight.collision import StrikeDetector
from flapnav.flight.perception import Perception
from flapnav.flight.perception_params import (
    PERCEPTION_FILE,
    PerceptionParams,
    StrikeParams,
    check_perception,
    load_perception,
    perception_toml,
    write_perception,
)
from flapnav.flight.wingbeat import HalfStroke, HalfStrokeStats, Wing, WingbeatStats, WingStats
from flapnav.world import load_world

FLIGHT = Path(flapnav.flight.__file__).parent
PERCEPTION_MODULES = (
    "perception.py",
    "perception_params.py",
    "wingbeat.py",
    "collision.py",
    "ground.py",
    "gust.py",
    "direction.py",
    "reference.py",
    "inflight.py",
    "calibration.py",
    "strike_model.py",
    "body.py",
    "motion.py",
    "events.py",
)


def _file(tmp_path: Path, text: str, name: str = "perception.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_params_round_trip_through_their_toml(tmp_path: Path) -> None:
    odd = PerceptionParams(
        strikes=StrikeParams(confirm_wingbeats=3, min_jump=0.1 + 0.2, baseline_limit=1e-5),
        gusts=dataclasses.replace(PerceptionParams().gusts, axial_floor_a=2.0 / 3.0 * 1e-3),
    )
    for params in (PerceptionParams(), odd):
        path = tmp_path / PERCEPTION_FILE
        write_perception(params, path)
        assert load_perception(path) == params
    assert perception_toml(odd).count("[") == len(dataclasses.fields(PerceptionParams))


def _fields_and_comments() -> list[tuple[str, str, str]]:
    """(table class, field, the comment line above it) of perception_params.py."""
    source = (FLIGHT / "perception_params.py").read_text(encoding="utf-8")
    lines = source.splitlines()
    found = []
    for node in ast.parse(source).body:
        if isinstance(node, ast.ClassDef) and node.name != "PerceptionParams":
            for item in node.body:
                if isinstance(item, ast.AnnAssign):
                    above = lines[item.lineno - 2].strip()
                    found.append((node.name, item.target.id, above))
    return found


def test_every_number_has_its_unit_and_reason() -> None:
    found = _fields_and_comments()
    defaults = PerceptionParams()
    tables = {type(getattr(defaults, f.name)).__name__ for f in dataclasses.fields(defaults)}
    assert {name for name, _, _ in found} == tables
    for table, name, comment in found:
        assert comment.startswith("# ") and ":" in comment, (table, name, comment)


def _comments_and_docstrings(path: Path) -> list[tuple[int, str]]:
    tokens = tokenize.generate_tokens(io.StringIO(path.read_text(encoding="utf-8")).readline)
    return [(t.start[0], t.string) for t in tokens if t.type in (tokenize.COMMENT, tokenize.STRING)]


JUSTIFIED_BY_DATA = re.compile(
    r"\bseeds?\b|\bbatter(y|ies)\b|\breplayed\b|\b\d+\s+(\w+\s+)?(flights|sorties)\b", re.I
)


def test_no_perception_comment_rests_on_a_seed_a_battery_or_a_count_of_flights() -> None:
    for module in PERCEPTION_MODULES:
        for line, text in _comments_and_docstrings(FLIGHT / module):
            assert not JUSTIFIED_BY_DATA.search(text), f"{module}:{line}: {text}"


def _stats(index: int, halves: dict[tuple[Wing, HalfStroke], float]) -> WingbeatStats:
    period = 1 / 34
    t0 = index * period
    wings = []
    for wing in Wing:
        f, b = halves[wing, HalfStroke.FORWARD], halves[wing, HalfStroke.BACKWARD]
        forward = HalfStrokeStats(f, 2 * f, period / 2)
        backward = HalfStrokeStats(b, 2 * b, period / 2)
        wings.append(WingStats(t0, t0 + period, 0.5 * (f + b), forward, backward, 12.0, 0.0))
    return WingbeatStats(index, t0 + period, wings[0], wings[1])


def test_an_override_changes_what_the_strike_detector_confirms(tmp_path: Path) -> None:
    """Two touches a few wingbeats apart (a wall ahead loading the backward half-strokes)
    confirm a collision with the default two hits, none when the file asks for three."""
    bounds = WallBounds.default()
    free = {(w, h): bounds.half(w, h).free_at_a(12.0) for w in Wing for h in HalfStroke}
    struck = dict(free)
    for wing in Wing:
        struck[wing, HalfStroke.BACKWARD] = 1.3 * bounds.bound_a(wing, HalfStroke.BACKWARD, 12.0)
    pattern = [free] * 3 + [struck] + [free] * 3 + [struck] + [free] * 10
    three = load_perception(_file(tmp_path, "[strikes]\nconfirm_wingbeats = 3\n"))
    assert three.strikes.confirm_wingbeats == 3 and three.ground == PerceptionParams().ground
    for params, expected in ((PerceptionParams(), 1), (three, 0)):
        perception = Perception(bounds=bounds, params=params)
        assert perception.strikes.params is params.strikes
        detector = StrikeDetector(bounds, params=params.strikes)
        events = [e for k, h in enumerate(pattern) for e in detector.update(_stats(k, h))]
        assert len(events) == expected


BAD = {
    "unknown key": ("[strikes]\nconfirm_wingbeat = 3\n", "strikes.confirm_wingbeat", "unknown"),
    "unknown table": ("[strike]\nconfirm_wingbeats = 3\n", "strike", "did you mean"),
    "a fraction of wingbeats": ("[ground]\nsmoothing_wingbeats = 2.5\n", "ground.", "integer"),
    "a word for a number": ('[gusts]\naxial_threshold = "low"\n', "gusts.axial", "number"),
    "an empty window": ("[strikes]\nwindow_wingbeats = 0\n", "strikes.window_wingbeats", "> 0"),
    "a negative margin": ("[pipeline]\nrange_margin_v = -0.1\n", "pipeline.range_margin_v", "0"),
    "more than the whole": (
        "[wingbeats]\nhysteresis_fraction = 1.5\n",
        "wingbeats.hysteresis_fraction",
        "below 1",
    ),
    "periods the wrong way round": (
        "[wingbeats]\nmax_period_s = 0.005\n",
        "wingbeats.max_period_s",
        "min_period_s",
    ),
    "bad syntax": ("[strikes\n", ": -:", "invalid TOML"),
}


@pytest.mark.parametrize("case", BAD, ids=list(BAD))
def test_a_bad_file_is_a_config_error_naming_the_key(tmp_path: Path, case: str) -> None:
    text, key, reason = BAD[case]
    path = _file(tmp_path, text, "bad.toml")
    with pytest.raises(ConfigError) as error:
        load_perception(path)
    message = str(error.value)
    assert message.startswith(str(path)) and key in message and reason in message, message


def test_the_api_checks_its_params_as_a_file_is_checked() -> None:
    bad = PerceptionParams(strikes=StrikeParams(window_wingbeats=-1))
    with pytest.raises(ConfigError, match=r"strikes\.window_wingbeats"):
        check_perception(bad)
    with pytest.raises(ConfigError, match=r"FlightOptions\.perception: strikes\.window"):
        FlightOptions(perception=bad)


@pytest.mark.parametrize("command", ["fly", "sense"])
def test_the_commands_refuse_a_bad_file_with_one_line_and_write_nothing(
    tmp_path: Path, capsys, command: str
) -> None:
    bad = _file(tmp_path, "[ground]\nconfirm_wingbeats = 0\n", "bad.toml")
    out = tmp_path / "out"
    recording = tmp_path / "no-recording.csv"
    argv = ["fly", "hover"] if command == "fly" else ["sense", str(recording)]
    assert main([*argv, "--perception", str(bad), "--out", str(out)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert str(bad) in err and "ground.confirm_wingbeats" in err
    assert not out.exists()


def test_fly_and_sense_write_the_params_they_ran_with(tmp_path: Path, capsys) -> None:
    asked = _file(tmp_path, "[gusts]\nconfirm_wingbeats = 6\n\n[direction]\nafter_wingbeats = 2\n")
    run = tmp_path / "run"
    argv = ["fly", "hover", "--duration", "0.5", "--no-sensing", "--perception", str(asked)]
    assert main([*argv, "--out", str(run)]) == 0
    assert load_perception(run / PERCEPTION_FILE) == load_perception(asked)
    sensed = tmp_path / "sensed"
    argv = ["sense", str(run / "log.parquet"), "--perception", str(run / PERCEPTION_FILE)]
    assert main([*argv, "--out", str(sensed)]) == 0
    assert load_perception(sensed / PERCEPTION_FILE) == load_perception(asked)
    capsys.readouterr()


def test_a_sensing_flight_tunes_its_perception_by_the_options(tmp_path: Path, monkeypatch) -> None:
    built: list[Perception] = []

    class Kept(Perception):
        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            built.append(self)

    monkeypatch.setattr(flight, "Perception", Kept)
    params = PerceptionParams(strikes=StrikeParams(window_wingbeats=30))
    options = FlightOptions(sense=True, time_limit_s=0.05, figures=False, perception=params)
    flight.fly(load_world("hover"), tmp_path / "run", options)
    (perception,) = built
    assert perception.params is params and perception.strikes.params.window_wingbeats == 30
    assert perception.reference.params is params.reference
    assert load_perception(tmp_path / "run" / PERCEPTION_FILE) == params
