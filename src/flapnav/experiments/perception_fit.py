"""`flapnav calibrate perception`: fit the strike classifier on labelled stand wingbeats.

Each trial mounts a randomised robot (``flapnav.sim.randomize``) on the stand at a drive of
10-15 V (the drives it flies at), a clearance of 2.5, 3.3 or 4.5 c̄ or none, and either a wall
on one of the six strike sides 54-64 mm from the body axis (the reach of the stroke at those
drives), no wall, or a 1 m/s gust from one side (negatives). The flight software's own
detector computes each wingbeat's strike features; the plant's truth labels it
(:func:`~flapnav.experiments.trials.run_stand_trial`). Trials of the ``dev`` seeds are fitted
(multinomial logistic regression, scikit-learn), trials of the held-out seeds are reported:
per-wingbeat rates with Wilson 95 % intervals and the confusion matrix.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from flapnav import __version__
from flapnav.benchmark.summary import wilson_interval
from flapnav.experiments.executor import Task, run_tasks
from flapnav.experiments.trials import StandTrial, TrialResult, run_stand_trial
from flapnav.flight.events import Direction
from flapnav.flight.strike_model import CLASSES, FREE, StrikeModel
from flapnav.logs import write_json_atomic
from flapnav.params import RobotParams
from flapnav.rundir import claim_output_dir
from flapnav.sim.randomize import randomize

DRIVE_V = (10.0, 15.0)  # the drives the robot flies at (hover ~11 V, payloads to 15 V)
CLEARANCES_CHORDS = (2.5, 3.3, 4.5, None)
WALL_DISTANCE_M = (0.054, 0.064)  # from grazing the wall to the stroke cut by a quarter
WINDS = ("front", "back", "left", "right")
KINDS = (*(d.value for d in Direction), None, None, *(f"wind-{w}" for w in WINDS))
HELD_OUT_SEED_OFFSET = 1_000_000  # the held-out trials' seeds, apart from the fitted ones
WINGBEATS = 30


def perception_trials(count: int, rng: np.random.Generator) -> list[StandTrial]:
    """``count`` trials cycling through the kinds, drive, clearance and wall distance drawn."""
    trials = []
    for i in range(count):
        kind = KINDS[i % len(KINDS)]
        voltage = float(rng.uniform(*DRIVE_V))
        clearance = CLEARANCES_CHORDS[int(rng.integers(len(CLEARANCES_CHORDS)))]
        distance = float(rng.uniform(*WALL_DISTANCE_M))
        wall = kind if kind is not None and not kind.startswith("wind-") else None
        wind = kind[5:] if kind is not None and kind.startswith("wind-") else None
        trials.append(
            StandTrial(
                voltage,
                clearance,
                WINGBEATS,
                wall_side=wall,
                wall_distance_m=distance,
                wind_from=wind,
                wind_start_s=0.3,
                wind_duration_s=0.4,
            )
        )
    return trials


def _labelled_trial(trial: StandTrial, seed: int) -> TrialResult:
    """One trial on a robot randomised from ``seed``."""
    rng = np.random.default_rng(seed)
    params = randomize(RobotParams(), rng)
    return run_stand_trial(trial, params=params, labels=True, seed=int(rng.integers(2**31)))


def labelled_wingbeats(
    trials: Sequence[StandTrial], seed: int, workers: int | None, progress: bool, what: str
) -> tuple[np.ndarray, np.ndarray]:
    """The trials' wingbeats: strike features (wingbeats × features) and labels."""
    tasks = [Task(_labelled_trial, (t,), {}, label=f"{what} {k}") for k, t in enumerate(trials)]
    results = run_tasks(tasks, workers=workers, seed=seed, progress=progress, description=what)
    features = np.concatenate([r.features for r in results])
    labels = np.array([name for r in results for name in r.labels])
    return features, labels


def fit_strike_model(features: np.ndarray, labels: np.ndarray, source: str) -> StrikeModel:
    """Standardise and fit a multinomial logistic regression (L2, scikit-learn's default
    strength) to every class of ``CLASSES``; ValueError if a class has no wingbeat."""
    from sklearn.linear_model import LogisticRegression

    missing = sorted(set(CLASSES) - set(labels.tolist()))
    if missing:
        raise ValueError(f"no labelled wingbeat of {', '.join(missing)}: run more trials")
    mean = features.mean(axis=0)
    scale = features.std(axis=0)
    scale[scale <= 0.0] = 1.0
    fit = LogisticRegression(max_iter=5000).fit((features - mean) / scale, labels)
    order = [list(fit.classes_).index(c) for c in CLASSES]
    return StrikeModel(mean, scale, fit.coef_[order], fit.intercept_[order], source)


def rated(hits: int, n: int) -> dict[str, Any]:
    """A rate for a report: ``rate`` (None of nothing), ``n`` and its Wilson 95 % ``ci95``."""
    return {"rate": hits / n if n else None, "n": n, "ci95": wilson_interval(hits, n)}


def held_out_report(model: StrikeModel, features: np.ndarray, labels: np.ndarray) -> dict:
    """Per-wingbeat rates on held-out wingbeats: struck ones detected and classified right,
    free ones flagged; the confusion matrix (rows truth, columns prediction, ``CLASSES``)."""
    predicted = np.array([model.classify(x)[0] for x in features])
    struck = labels != FREE
    confusion = [[int(np.sum((labels == t) & (predicted == p))) for p in CLASSES] for t in CLASSES]
    return {
        "wingbeats": len(labels),
        "struck_detected": rated(int(np.sum(predicted[struck] != FREE)), int(struck.sum())),
        "struck_right": rated(int(np.sum(predicted[struck] == labels[struck])), int(struck.sum())),
        "free_flagged": rated(int(np.sum(predicted[~struck] != FREE)), int((~struck).sum())),
        "classes": list(CLASSES),
        "confusion": confusion,
    }


def confusion_figure(report: dict, path: Path, title: str | None = None) -> Path:
    """The held-out confusion matrix, row-normalised, counts written in (``title``: the
    stand's held-out struck wingbeats without)."""
    from flapnav.plots import plt, save_figure

    counts = np.array(report["confusion"], dtype=float)
    share = counts / np.maximum(counts.sum(axis=1, keepdims=True), 1.0)
    fig, ax = plt.subplots(figsize=(6.5, 5.5))
    ax.imshow(share, cmap="Blues", vmin=0.0, vmax=1.0)
    names = report["classes"]
    ax.set_xticks(range(len(names)), names, rotation=40, ha="right")
    ax.set_yticks(range(len(names)), names)
    for i in range(len(names)):
        for j in range(len(names)):
            if counts[i, j]:
                colour = "white" if share[i, j] > 0.5 else "black"
                ax.text(j, i, f"{int(counts[i, j])}", ha="center", va="center", color=colour)
    ax.set_xlabel("classified")
    ax.set_ylabel("truth")
    if title is None:
        right = report["struck_right"]
        title = (
            f"held-out wingbeats: struck classified right {100 * right['rate']:.1f} % "
            f"(n {right['n']})"
        )
    ax.set_title(title, fontsize=10)
    return save_figure(fig, path)


def calibrate_perception(
    out_dir: Path,
    trials: int = 360,
    held_out: int = 120,
    workers: int | None = None,
    seed: int = 0,
    progress: bool = True,
) -> StrikeModel:
    """Generate, fit, report; writes ``strike_model.json`` (the file the flight software
    loads, its held-out report inside), ``perception_report.json`` and
    ``perception_confusion.png``."""
    out_dir = claim_output_dir(out_dir, "perception calibration")
    rng = np.random.default_rng(seed)
    x_fit, y_fit = labelled_wingbeats(
        perception_trials(trials, rng), seed, workers, progress, "fit trials"
    )
    x_out, y_out = labelled_wingbeats(
        perception_trials(held_out, np.random.default_rng(seed + HELD_OUT_SEED_OFFSET)),
        seed + HELD_OUT_SEED_OFFSET,
        workers,
        progress,
        "held-out trials",
    )
    source = (
        f"flapnav calibrate perception --trials {trials} --held-out {held_out} --seed {seed} "
        f"(flapnav {__version__}; randomised robots on the stand, {WINGBEATS} wingbeats a trial, "
        f"{len(y_fit)} fitted wingbeats)"
    )
    model = fit_strike_model(x_fit, y_fit, source)
    report = held_out_report(model, x_out, y_out)
    model = replace(model, report=report)
    confusion_figure(report, out_dir / "perception_confusion.png")
    write_json_atomic(out_dir / "perception_report.json", {"source": source, **report})
    model.save(out_dir / "strike_model.json")
    return model
