"""``flapnav benchmark``: fly a split of generated worlds and score every flight.

World ``k`` of a kind in split ``s`` is generated with seed ``SPLIT_SEEDS[s].start + k``
(:func:`~flapnav.benchmark.generate.generate_world`) and flown once with that seed, with
wing-loading sensing, through the sweep's executor (resumable, progress bar, local process
pool or Ray). Each flight is then scored by :mod:`flapnav.benchmark.score` and the flights
are summarised per kind (:mod:`flapnav.benchmark.summary`). The ``paper`` suite flies the
built-in worlds of the paper's three experiments instead, ``per_kind`` times each.

Layout of ``out_dir``::

    benchmark.json      the configuration (checked when a benchmark is resumed)
    summary.json        overall and per-kind results, the per-flight table
    benchmark_*.png     success and crash rates, sensing errors, per kind with intervals
    worlds_<kind>.png   the first worlds of each kind, from above
    worlds/<name>.toml  every world flown
    flights/<name>/     each flight's run folder (shared/spec/run-output.md)

THE RULE (``docs/benchmark.md``): thresholds, gains and fitted models are chosen on ``dev``
only; ``test`` is run to report, never to choose.
"""

from __future__ import annotations

import enum
import hashlib
import importlib.util
import json
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import flapnav
from flapnav.benchmark import summary as summaries
from flapnav.benchmark.generate import WorldKind, generate_world
from flapnav.benchmark.score import FlightScore, score_flight
from flapnav.config import ConfigError
from flapnav.experiments.flight import FlightOptions
from flapnav.experiments.sweep import (
    BACKENDS,
    RayUnavailableError,
    TrialFn,
    TrialSpec,
    complete_metrics,
    outcome_on_disk,
    run_local,
    run_ray,
    run_trial,
)
from flapnav.logs import read_json_if_any, write_json_atomic
from flapnav.rundir import check_output_dir, claim_output_dir
from flapnav.world import World, load_world

CONFIG_FILE = "benchmark.json"
SUMMARY_FILE = "summary.json"
RUN_KIND = "benchmark"  # the output folder's marker (flapnav.rundir)
SPLIT_SIZE = 1_000_000  # seeds per split: the most worlds of one kind a split holds
PAPER_SUITE = "paper"
# the paper's three experiments (built-ins), and its corridor given only the goal
PAPER_WORLDS = ("terrain", "wall", "corridor", "corridor-goal")


class Split(enum.StrEnum):
    """The benchmark's two splits: choose on ``dev``, report ``test``."""

    DEV = "dev"
    TEST = "test"


SPLIT_SEEDS = {
    Split.DEV: range(0, SPLIT_SIZE),
    Split.TEST: range(SPLIT_SIZE, 2 * SPLIT_SIZE),
}
TEST_SPLIT_REMINDER = "test split: run to report, never to choose thresholds, gains or models"


@dataclass(frozen=True)
class Entry:
    """One flight of the benchmark: its group (a kind, or ``paper-<world>``), seed, world."""

    group: str
    seed: int
    world: World
    name: str


@dataclass(frozen=True)
class BenchmarkResult:
    out_dir: Path
    entries: list[Entry]
    scores: list[FlightScore]
    summary: dict[str, Any]
    ran: int
    wall_time_s: float


def entries_for(
    kinds: Sequence[WorldKind | str], per_kind: int, split: Split | str, suite: str | None = None
) -> list[Entry]:
    """The flights of a benchmark: ``per_kind`` worlds of each kind from the split's seeds,
    or with ``suite="paper"`` the paper's built-in worlds, ``per_kind`` flights each."""
    seeds = SPLIT_SEEDS[Split(split)]
    if not 1 <= per_kind <= len(seeds):
        raise ConfigError("benchmark()", "per_kind", f"must lie in [1, {len(seeds)}]")
    entries = []
    if suite == PAPER_SUITE:
        for name in PAPER_WORLDS:
            world = load_world(name)
            for k in range(per_kind):
                seed = seeds[k]
                entries.append(Entry(f"paper-{name}", seed, world, f"paper-{name}-{seed}"))
        return entries
    if suite is not None:
        raise ConfigError("benchmark()", "suite", f"must be {PAPER_SUITE!r} or None")
    for kind in kinds:
        kind = WorldKind(kind)
        for k in range(per_kind):
            world = generate_world(kind, seeds[k])
            entries.append(Entry(kind.value, seeds[k], world, world.name))
    return entries


def _config(
    entries: Sequence[Entry],
    kinds: Sequence[str],
    per_kind: int,
    split: Split,
    suite: str | None,
    randomize: bool,
) -> dict[str, Any]:
    """What a resumed benchmark must share with the one that wrote the folder."""
    digest = hashlib.sha256()
    for entry in entries:
        digest.update(entry.name.encode())
        digest.update(entry.world.source_text.encode("utf-8"))
    seeds = SPLIT_SEEDS[split]
    return {
        "benchmark": True,
        "suite": suite or "generated",
        "kinds": list(kinds),
        "per_kind": per_kind,
        "split": split.value,
        "split_seeds": [seeds.start, seeds.stop - 1],
        "randomize": randomize,
        "worlds_sha256": digest.hexdigest(),
    }


def _check_config(out: Path, config: dict[str, Any]) -> None:
    try:
        previous = json.loads((out / CONFIG_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return
    for key, value in config.items():
        if previous.get(key) != value:
            raise ConfigError(
                str(out / CONFIG_FILE),
                key,
                f"this folder holds a benchmark with {key} = {previous.get(key)!r}, not "
                f"{value!r}; choose another --out to start a new one",
            )


def benchmark(
    kinds: Sequence[WorldKind | str],
    per_kind: int,
    split: Split | str,
    out_dir: str | Path,
    *,
    suite: str | None = None,
    randomize: bool = False,
    workers: int | None = None,
    backend: str = "local",
    figures: bool = True,
    progress: bool = True,
    ray_address: str | None = None,
    trial_fn: TrialFn = run_trial,
) -> BenchmarkResult:
    """Generate, fly, score and summarise a benchmark (module docstring).

    Args:
        kinds: the generated kinds (ignored by the paper suite).
        per_kind: worlds per kind (paper suite: flights per built-in world).
        split: ``"dev"`` or ``"test"``: which seed range the worlds and flights come from.
        out_dir: the benchmark folder (resumed when it holds this same benchmark).
        suite: None (generated worlds) or ``"paper"``.
        randomize: randomise the robot in every flight (the sweep's domain randomisation).
        workers: local processes (default: all cores); unused by Ray.
        backend: ``"local"`` or ``"ray"``.
        figures: write each flight's figures (the summary figures are always written).
        trial_fn: the function that flies one flight (the sweep's; tests swap it).
    """
    split = Split(split)
    if backend not in BACKENDS:
        raise ConfigError("benchmark()", "backend", f"must be one of {', '.join(BACKENDS)}")
    if workers is not None and not (isinstance(workers, int) and workers >= 1):
        raise ConfigError("benchmark()", "workers", f"must be a whole number >= 1, not {workers!r}")
    kind_names = [WorldKind(k).value for k in kinds] if suite is None else []
    if suite is None and not kind_names:
        raise ConfigError("benchmark()", "kinds", "name at least one kind")
    if backend == "ray" and importlib.util.find_spec("ray") is None:
        raise RayUnavailableError(
            "the ray backend needs Ray: install the extra with `pip install 'flapnav[ray]'`"
        )
    out = check_output_dir(out_dir, RUN_KIND)
    entries = entries_for(kind_names, per_kind, split, suite)
    config = _config(entries, kind_names, per_kind, split, suite, randomize)
    _check_config(out, config)
    claim_output_dir(out, RUN_KIND, resume=True)
    write_json_atomic(out / CONFIG_FILE, {**config, "version": flapnav.__version__})
    for entry in entries:
        if entry.group.startswith("paper-"):
            continue
        path = out / "worlds" / f"{entry.name}.toml"
        if not path.exists():
            entry.world.write_copy(path)
    start = time.perf_counter()
    specs = [
        TrialSpec(
            k,
            entry.seed,
            entry.world,
            out / "flights" / entry.name,
            FlightOptions(seed=entry.seed, randomize=randomize, sense=True, figures=figures),
        )
        for k, entry in enumerate(entries)
    ]
    todo = [s for s in specs if complete_metrics(s.run_dir, s.seed) is None]
    label = f"benchmark {split.value}"
    stopped: KeyboardInterrupt | None = None
    try:
        if todo and backend == "local":
            run_local(todo, workers or os.cpu_count() or 1, trial_fn, label, progress)
        elif todo:
            run_ray(todo, trial_fn, label, progress, ray_address)
    except KeyboardInterrupt as stop:  # summarise what is on disk, then stop
        stopped = stop
    scores = [score_flight(spec.run_dir, spec.world) for spec in specs]
    statuses = [(outcome_on_disk(spec) or {}).get("status", "not_run") for spec in specs]
    wall = time.perf_counter() - start
    run_config = {
        **config,
        "backend": backend,
        "workers": workers if backend == "local" else None,
        "version": flapnav.__version__,
        "ran": len(todo),
        "resumed": len(specs) - len(todo),
        "wall_time_s": wall,
        "interrupted": stopped is not None,
    }
    summary = summaries.summarize(
        [e.group for e in entries], [e.name for e in entries], scores, statuses, run_config
    )
    write_json_atomic(out / SUMMARY_FILE, summary)
    summaries.benchmark_figures(
        summary, [e.world for e in entries], [e.group for e in entries], out
    )
    if stopped is not None:
        raise stopped
    return BenchmarkResult(out, entries, scores, summary, len(todo), wall)


def rescore(out_dir: str | Path) -> dict[str, Any]:
    """Score a benchmark folder's flights again, with the worlds they flew (their
    ``world.toml``), and rewrite its summary and figures; nothing is flown. For a folder
    whose worlds a later generator no longer draws, or after a change to the scorer."""
    out = Path(out_dir)
    try:
        config = json.loads((out / CONFIG_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise ConfigError(str(out / CONFIG_FILE), "-", f"no benchmark here: {err}") from None
    kinds = list(config.get("kinds") or [])

    def place(folder: Path) -> tuple[int, str]:
        group = folder.name.rsplit("-", 1)[0]
        return (kinds.index(group) if group in kinds else len(kinds), folder.name)

    folders = sorted(
        (p for p in (out / "flights").iterdir() if (p / "world.toml").exists()), key=place
    )
    worlds = [load_world(p / "world.toml") for p in folders]
    groups = [p.name.rsplit("-", 1)[0] for p in folders]
    scores = [score_flight(p, w) for p, w in zip(folders, worlds, strict=True)]
    statuses = [_read_status(p) for p in folders]
    summary = summaries.summarize(
        groups, [p.name for p in folders], scores, statuses, {**config, "rescored": True}
    )
    write_json_atomic(out / SUMMARY_FILE, summary)
    summaries.benchmark_figures(summary, worlds, groups, out)
    return summary


def _read_status(run_dir: Path) -> str:
    metrics = read_json_if_any(run_dir / "metrics.json")
    return str(metrics.get("status", "not_run")) if isinstance(metrics, dict) else "not_run"
