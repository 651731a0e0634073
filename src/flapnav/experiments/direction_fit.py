"""`flapnav calibrate direction`: fit the collision events' direction classifier on flights.

Every recording (a flight's ``log.parquet`` or a real robot's CSV) has a label file
(docs/recorded-data.md): one row per touch, ``t_start_s``, ``t_end_s`` (the first and last
contact of a run of contacts) and ``direction`` (the six words of ``map.json``). A real
robot's is ``touches.csv`` beside its recording; a simulated flight's is written from its
log's truth (:func:`write_touch_labels`) into the output folder. The recording is replayed
through the flight software's perception (no direction model), and each collision event it
confirms is labelled with the touch under its first counted wingbeat (from
``LABEL_BEFORE_WINGBEATS`` before that wingbeat's end to one after), or ``none``. Without
recordings given, the command flies its own: the dev split's wall, clutter and corridor
worlds (:func:`flapnav.benchmark.run.benchmark`) and the strike battery
(:func:`flapnav.experiments.strikes.run_battery`: every direction, carrying 0, 3, 6 and 9 g,
so about 11-14 V of drive), all with randomised robots.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from flapnav import __version__
from flapnav.benchmark.score import read_truth, touch_episodes
from flapnav.config import WHOLE_FILE, ConfigError
from flapnav.experiments.executor import Task, run_tasks
from flapnav.experiments.perception_fit import confusion_figure, rated
from flapnav.flight.calibration import GroundCalibration, WallBounds
from flapnav.flight.direction import CLASSES, FEATURES, NONE, DirectionModel
from flapnav.flight.events import CollisionEvent, Direction
from flapnav.logs import write_json_atomic
from flapnav.rundir import claim_output_dir

LABEL_FILE = "touches.csv"
LABEL_COLUMNS = ("t_start_s", "t_end_s", "direction")
# a touch labels an event when it overlaps the event's first counted wingbeat or the ones
# just before (a graze at a wingbeat's end loads the next) or after it
LABEL_BEFORE_WINGBEATS = 3
LABEL_AFTER_WINGBEATS = 1
KINDS = ("wall", "clutter", "corridor")  # the generated worlds with walls to strike
FOLDS = 5  # cross-validation by flight: how the held-out report is made
DIRECTIONS = tuple(d.value for d in Direction)
BATTERY_PAYLOADS_G = (0.0, 3.0, 6.0, 9.0)  # the strike battery's: hover at about 10.9 to 13.6 V
BATTERY_SEED = 1000  # the battery's base seed (its flights draw from it)
BATTERY_SEEDS = 25  # flights per direction and payload: 600 in all


def write_touch_labels(log_path: Path, out_path: Path) -> Path:
    """The label file of a simulated flight, from its log's truth."""
    rows = [
        (f"{e.touch.t_s:.4f}", f"{e.end_t_s:.4f}", e.touch.direction)
        for e in touch_episodes(read_truth(log_path))
    ]
    with out_path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(LABEL_COLUMNS)
        writer.writerows(rows)
    return out_path


def read_touch_labels(path: Path) -> list[tuple[float, float, str]]:
    """The touches of a label file: (t_start_s, t_end_s, direction); ConfigError naming the
    file, row and reason for anything else."""
    file = str(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as err:
        raise ConfigError(file, WHOLE_FILE, f"cannot read file: {err.strerror or err}") from err
    lines = list(csv.reader(text.splitlines()))
    if not lines or [c.strip() for c in lines[0]] != list(LABEL_COLUMNS):
        raise ConfigError(file, WHOLE_FILE, f"the header must be {','.join(LABEL_COLUMNS)}")
    touches = []
    for row, fields in enumerate(lines[1:]):
        if not fields:
            continue
        where = f"row {row}"
        if len(fields) != len(LABEL_COLUMNS):
            raise ConfigError(file, where, f"has {len(fields)} fields, not {len(LABEL_COLUMNS)}")
        try:
            start, end = float(fields[0]), float(fields[1])
        except ValueError:
            raise ConfigError(file, where, "t_start_s and t_end_s must be numbers") from None
        direction = fields[2].strip()
        if not (np.isfinite(start) and np.isfinite(end) and start <= end):
            raise ConfigError(file, where, "needs finite times with t_start_s <= t_end_s")
        if direction not in DIRECTIONS:
            raise ConfigError(file, where, f"direction must be one of {', '.join(DIRECTIONS)}")
        touches.append((start, end, direction))
    return touches


def event_label(
    event: CollisionEvent, period_s: float, touches: Sequence[tuple[float, float, str]]
) -> str:
    """The direction of the first touch under the event's first counted wingbeat, or none."""
    lo = event.onset_t_s - LABEL_BEFORE_WINGBEATS * period_s
    hi = event.onset_t_s + LABEL_AFTER_WINGBEATS * period_s
    for start, end, direction in touches:
        if start <= hi and end >= lo:
            return direction
    return NONE


def labelled_events(
    recording_path: str, labels_path: str
) -> tuple[np.ndarray, list[str], list[str]]:
    """A recording's collision events: direction features (events × ``FEATURES``), labels
    (from its label file) and the detector's own directions."""
    from flapnav.experiments.sense import replay
    from flapnav.recorded import read_recording

    path = Path(recording_path)
    touches = read_touch_labels(Path(labels_path))
    perception = replay(read_recording(path), GroundCalibration.default(), WallBounds.default())
    events = [e for e in perception.events if isinstance(e, CollisionEvent)]
    period = float(np.median([r.stats.period_s for r in perception.history or []] or [0.0]))
    features = np.array([e.direction_features for e in events], dtype=float)
    return (
        features.reshape(len(events), len(FEATURES)),
        [event_label(e, period, touches) for e in events],
        [e.direction.value for e in events],
    )


UNSEEN_LOGIT = -30.0  # a class no fitted event had: never the answer


def fit_direction_model(
    features: np.ndarray,
    labels: Sequence[str],
    source: str,
    hidden: int,
    every_class: bool = True,
) -> DirectionModel:
    """Standardise (missing features: the mean) and fit a classifier to ``CLASSES``: a
    multinomial logistic regression, or with ``hidden`` > 0 a one-hidden-layer network of
    that many rectified units (scikit-learn, L2). ValueError if a class has no event, unless
    not ``every_class`` (a cross-validation fold): then that class is never the answer."""
    labels = np.asarray(labels)
    missing = sorted(set(CLASSES) - set(labels.tolist()))
    if missing and every_class:
        raise ValueError(f"no labelled event of {', '.join(missing)}: fly more")
    if len(set(labels.tolist())) < 2:
        raise ValueError("events of fewer than two classes: fly more")
    mean = np.nanmean(features, axis=0)
    scale = np.nanstd(features, axis=0)
    mean[~np.isfinite(mean)] = 0.0
    scale[~(scale > 0.0)] = 1.0
    z = np.nan_to_num((features - mean) / scale)
    if hidden:
        from sklearn.neural_network import MLPClassifier

        fit = MLPClassifier((hidden,), alpha=1.0, max_iter=5000, random_state=0).fit(z, labels)
        weights, intercepts = _per_class(fit.classes_, fit.coefs_[1].T, fit.intercepts_[1])
        return DirectionModel(
            mean,
            scale,
            weights,
            intercepts,
            source,
            hidden_weights=fit.coefs_[0].T,
            hidden_biases=fit.intercepts_[0],
        )
    from sklearn.linear_model import LogisticRegression

    fit = LogisticRegression(max_iter=5000).fit(z, labels)
    weights, intercepts = _per_class(fit.classes_, fit.coef_, fit.intercept_)
    return DirectionModel(mean, scale, weights, intercepts, source)


def _per_class(
    fitted: Sequence[str], weights: np.ndarray, intercepts: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The fitted classes' output weights in ``CLASSES`` order, unseen classes at
    ``UNSEEN_LOGIT`` (with two classes scikit-learn gives one logit: the second's)."""
    fitted = list(fitted)
    if len(fitted) == 2 and weights.shape[0] == 1:
        weights = np.vstack((np.zeros_like(weights), weights))
        intercepts = np.concatenate(([0.0], intercepts))
    w = np.zeros((len(CLASSES), weights.shape[1]))
    b = np.full(len(CLASSES), UNSEEN_LOGIT)
    for k, name in enumerate(CLASSES):
        if name in fitted:
            w[k], b[k] = weights[fitted.index(name)], intercepts[fitted.index(name)]
    return w, b


def direction_report(
    predicted: Sequence[str], labels: Sequence[str], first: Sequence[bool]
) -> dict[str, Any]:
    """Rates of held-out events: walls classified right (all events, and each flight's first),
    false events found false, walls dropped; the confusion matrix (``CLASSES``)."""
    p, y, f = np.asarray(predicted), np.asarray(labels), np.asarray(first, dtype=bool)
    wall = y != NONE
    confusion = [[int(np.sum((y == a) & (p == b))) for b in CLASSES] for a in CLASSES]
    return {
        "events": len(y),
        "wall_right": rated(int(np.sum(p[wall] == y[wall])), int(wall.sum())),
        "first_wall_right": rated(int(np.sum((p == y)[wall & f])), int((wall & f).sum())),
        "false_found": rated(int(np.sum(p[~wall] == NONE)), int((~wall).sum())),
        "wall_dropped": rated(int(np.sum(p[wall] == NONE)), int(wall.sum())),
        "classes": list(CLASSES),
        "confusion": confusion,
    }


def cross_validated(
    features: np.ndarray, labels: Sequence[str], groups: Sequence[str], hidden: int
) -> list[str]:
    """Each event's class from a model fitted on the other folds' flights (``FOLDS``)."""
    from sklearn.model_selection import GroupKFold

    predicted = np.empty(len(labels), dtype=object)
    y = np.asarray(labels)
    for train, test in GroupKFold(FOLDS).split(features, y, groups):
        model = fit_direction_model(features[train], y[train], "", hidden, every_class=False)
        predicted[test] = [model.classify(x)[0] for x in features[test]]
    return predicted.tolist()


def gather(
    recordings: Sequence[tuple[Path, Path]], workers: int | None, progress: bool
) -> tuple[np.ndarray, list[str], list[str], list[str], list[bool]]:
    """Features, labels, the detector's directions, flight names and first-event flags of
    every (recording, label file)'s events."""
    tasks = [Task(labelled_events, (str(r), str(lab)), label=str(r)) for r, lab in recordings]
    results = run_tasks(
        tasks, workers=workers, seed_arg=None, progress=progress, description="replays"
    )
    names = [str(r) for r, _ in recordings]
    features = np.concatenate([r[0] for r in results]) if results else np.empty((0, 0))
    labels = [y for r in results for y in r[1]]
    raw = [d for r in results for d in r[2]]
    groups = [n for n, r in zip(names, results, strict=True) for _ in r[1]]
    first = [k == 0 for r in results for k in range(len(r[1]))]
    return features, labels, raw, groups, first


def simulated_flights(
    out_dir: Path, per_kind: int, battery_seeds: int, workers: int | None, progress: bool
) -> list[Path]:
    """Fly the dev split's wall, clutter and corridor worlds and the strike battery (module
    docstring) into ``out_dir``; the two folders."""
    from flapnav.benchmark.run import benchmark
    from flapnav.experiments.strikes import run_battery

    worlds, battery = out_dir / "dev-worlds", out_dir / "strike-battery"
    benchmark(
        KINDS, per_kind, "dev", worlds, randomize=True, workers=workers, figures=False,
        progress=progress,
    )  # fmt: skip
    run_battery(
        battery, battery_seeds, workers=workers, base_seed=BATTERY_SEED, randomize=True,
        payloads_g=BATTERY_PAYLOADS_G, progress=progress,
    )  # fmt: skip
    return [worlds, battery]


def labelled_flights(folders: Sequence[Path], labels_dir: Path) -> list[tuple[Path, Path]]:
    """Every flight log under ``folders``, with its label file written from its truth into
    ``labels_dir`` (one per log, named after its path)."""
    labels_dir.mkdir(parents=True, exist_ok=True)
    pairs = []
    for k, folder in enumerate(folders):
        for log in sorted(Path(folder).glob("**/log.parquet")):
            name = "-".join(log.parent.relative_to(folder).parts) or "flight"
            pairs.append((log, write_touch_labels(log, labels_dir / f"{k}-{name}.csv")))
    return pairs


def calibrate_directions(
    out_dir: Path,
    *,
    flights: Sequence[Path] = (),
    logs: Sequence[Path] = (),
    per_kind: int = 12,
    battery_seeds: int = BATTERY_SEEDS,
    hidden: int = 32,
    workers: int | None = None,
    progress: bool = True,
) -> DirectionModel:
    """Label, cross-validate, fit on all; write ``direction_model.json`` (its report inside)
    and ``direction_report.json`` and ``direction_confusion.png`` in ``out_dir``. ``flights``:
    folders of simulated flights (labelled from their truth), ``logs``: recordings with a
    ``touches.csv`` beside each; with neither, the command's own flights."""
    out_dir = claim_output_dir(out_dir, "direction calibration")
    if not flights and not logs:
        flights = simulated_flights(out_dir, per_kind, battery_seeds, workers, progress)
        what = (
            f"the dev split's {', '.join(KINDS)} worlds, {per_kind} each, and the strike "
            f"battery, {battery_seeds} flights a direction and payload; randomised robots"
        )
    else:
        what = f"{len(flights)} flight folders, {len(logs)} recordings"
    recordings = labelled_flights(flights, out_dir / "labels")
    recordings += [(Path(log), Path(log).parent / LABEL_FILE) for log in logs]
    features, labels, raw, groups, first = gather(recordings, workers, progress)
    if len(set(groups)) < FOLDS:
        raise ValueError(f"{len(set(groups))} recordings with events: at least {FOLDS} needed")
    source = (
        f"flapnav calibrate direction (flapnav {__version__}; {what}; {len(labels)} events, "
        f"{'logistic' if not hidden else f'{hidden} hidden units'})"
    )
    report = direction_report(cross_validated(features, labels, groups, hidden), labels, first)
    report["detector_wall_right"] = direction_report(raw, labels, first)["wall_right"]
    report["folds"] = FOLDS
    model = replace(fit_direction_model(features, labels, source, hidden), report=report)
    write_json_atomic(out_dir / "direction_report.json", {"source": source, **report})
    right = report["wall_right"]
    confusion_figure(
        report,
        out_dir / "direction_confusion.png",
        f"events, cross-validated by flight: walls right {100 * right['rate']:.1f} % "
        f"(n {right['n']})",
    )
    model.save(out_dir / "direction_model.json")
    return model
