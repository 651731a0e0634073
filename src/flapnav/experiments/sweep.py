"""``flapnav sweep``: Monte Carlo flights of one world with domain randomisation.

Each trial is one :func:`~flapnav.experiments.flight.fly` of a randomised robot
(:mod:`flapnav.sim.randomize`) in ``DIR/trial-NNNN/``, its seed the trial's child of the base
seed (independent of workers and backend). Trials run on the executor's process pool or as Ray
tasks; a trial that raises or kills its worker is recorded as ``error``; a stop request ends the
sweep with the unfinished trials ``interrupted`` or ``not_run``, and running it again redoes
exactly those. docs/cli.md (``flapnav sweep``) gives the folder's layout and the options.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import multiprocessing
import os
import signal
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

import flapnav
from flapnav.config import ConfigError
from flapnav.experiments.executor import Task, TaskError, run_tasks, task_seeds, worker_context
from flapnav.experiments.flight import FlightOptions, Status, fly
from flapnav.logs import read_json_if_any, write_json_atomic
from flapnav.params import RobotParams
from flapnav.rundir import check_output_dir, claim_output_dir
from flapnav.stopping import StopSignals
from flapnav.world import World, load_world

BACKENDS = ("local", "ray")
ERROR_STATUS = "error"
NOT_RUN_STATUS = "not_run"  # a sweep stopped before this trial began
SUCCESS_STATUS = "reached_goal"
INCOMPLETE_STATUSES = frozenset({"interrupted"})
SUMMARY_METRICS = ("terrain_rmse_m", "obstacle_error_median_m", "flight_time_s")
CONFIG_FILE = "sweep.json"
SUMMARY_FILE = "summary.json"
ERROR_FILE = "error.json"
STARTED_FILE = ".started"


class RayUnavailableError(RuntimeError):
    """The ``ray`` backend was asked for but Ray cannot be imported."""


@dataclass(frozen=True)
class TrialSpec:
    """Everything one trial needs (picklable: it travels to the worker)."""

    index: int
    seed: int
    world: World
    run_dir: Path
    options: FlightOptions
    params: RobotParams | None = None

    @property
    def name(self) -> str:
        return trial_dir_name(self.index)


@dataclass(frozen=True)
class TrialOutcome:
    """How one trial ended: its status (a flight status or ``"error"``), its metrics
    (None for an error), the failure's reason, and whether it was kept from an earlier run."""

    index: int
    seed: int
    status: str
    run_dir: Path
    metrics: dict[str, Any] | None = None
    error: str | None = None
    resumed: bool = False


@dataclass(frozen=True)
class SweepResult:
    """A finished sweep: every trial's outcome (in trial order) and the summary."""

    out_dir: Path
    world: str
    backend: str
    trials: list[TrialOutcome]
    summary: dict[str, Any]
    wall_time_s: float
    figures: list[Path] = field(default_factory=list)

    @property
    def success_rate(self) -> float:
        return self.summary["success_rate"]

    @property
    def ran(self) -> int:
        """Trials run by this call (the others were complete already)."""
        return sum(1 for t in self.trials if not t.resumed)


TrialFn = Callable[[TrialSpec], dict[str, Any]]


def trial_dir_name(index: int) -> str:
    return f"trial-{index:04d}"


def run_trial(spec: TrialSpec) -> dict[str, Any]:
    """Fly one trial into its run folder; ``{"status": ..., "metrics": {...}}``. A flight
    stopped by a signal (its folder complete, ``interrupted``) stops the sweep."""
    result = fly(spec.world, spec.run_dir, spec.options, spec.params)
    if result.status == Status.INTERRUPTED and "error" not in result.metrics:
        raise KeyboardInterrupt(f"trial {spec.index} stopped")
    return {"status": result.metrics["status"], "metrics": result.metrics}


def _error_record(spec: TrialSpec, reason: str, detail: str = "") -> dict[str, Any]:
    record = {
        "status": ERROR_STATUS,
        "error": reason,
        "trial": spec.index,
        "seed": spec.seed,
        "world": spec.world.name,
        "detail": detail,
    }
    spec.run_dir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(spec.run_dir / ERROR_FILE, record)
    return record


_WORKER_STOP: StopSignals | None = None  # a worker process's stop signals, for its lifetime


def _worker_stop() -> StopSignals | None:
    """In a worker process, its stop-signal guard (installed on first use); else None."""
    global _WORKER_STOP
    if multiprocessing.parent_process() is None:
        return None
    if _WORKER_STOP is None:
        _WORKER_STOP = StopSignals().__enter__()
    return _WORKER_STOP


def guarded_trial(trial_fn: TrialFn, spec: TrialSpec) -> dict[str, Any]:
    """Run ``trial_fn(spec)``; an exception becomes an ``"error"`` record (also written to the
    trial's ``error.json``) instead of propagating. Runs in the worker; a worker that was
    asked to stop starts no further trial."""
    stop = _worker_stop()
    if stop is not None and stop.signum is not None:
        raise KeyboardInterrupt(f"trial {spec.index} not started: the worker was stopped")
    spec.run_dir.mkdir(parents=True, exist_ok=True)
    (spec.run_dir / ERROR_FILE).unlink(missing_ok=True)
    started = spec.run_dir / STARTED_FILE
    started.write_text(f"{os.getpid()}\n")
    try:
        return trial_fn(spec)
    except Exception as err:
        return _error_record(spec, f"{type(err).__name__}: {err}", traceback.format_exc())
    finally:
        started.unlink(missing_ok=True)


def complete_metrics(run_dir: Path, seed: int | None = None) -> dict[str, Any] | None:
    """The trial's metrics if ``run_dir`` holds a complete ``metrics.json`` (a JSON object
    with a status that is not "interrupted", and of ``seed`` when given), else None."""
    metrics = read_json_if_any(run_dir / "metrics.json")
    if not isinstance(metrics, dict) or not isinstance(metrics.get("status"), str):
        return None
    if metrics["status"] in INCOMPLETE_STATUSES:
        return None
    if seed is not None and metrics.get("seed") != seed:
        return None
    return metrics


def outcome_on_disk(spec: TrialSpec) -> dict[str, Any] | None:
    """What the trial left behind: its metrics, or its error record; None if neither."""
    metrics = complete_metrics(spec.run_dir, spec.seed)
    if metrics is not None:
        return {"status": metrics["status"], "metrics": metrics}
    record = read_json_if_any(spec.run_dir / ERROR_FILE)
    if isinstance(record, dict) and record.get("status") == ERROR_STATUS:
        return record
    return None


def _exit_reason(exitcode: int | None) -> str:
    if exitcode is None:
        return "worker process did not exit"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"worker process died ({name})"
    return f"worker process died (exit code {exitcode})"


def _quiet_trial(trial_fn: TrialFn, spec: TrialSpec) -> None:
    """A trial in a process of its own; its outcome is read back from its folder, and a stop
    request ends it quietly (its folder is complete, marked ``interrupted``)."""
    with contextlib.suppress(KeyboardInterrupt):
        guarded_trial(trial_fn, spec)


def _isolated(trial_fn: TrialFn, spec: TrialSpec) -> dict[str, Any]:
    """Run one trial in a process of its own; its death is then its own failure."""
    process = worker_context().Process(target=_quiet_trial, args=(trial_fn, spec), name=spec.name)
    process.start()
    try:
        process.join()
    except KeyboardInterrupt:
        process.terminate()  # the trial completes its folder as interrupted, then exits
        process.join()
        raise
    outcome = outcome_on_disk(spec)
    if outcome is not None:
        return outcome
    if process.exitcode == 0:
        return _error_record(spec, "the trial left no metrics.json")
    return _error_record(spec, _exit_reason(process.exitcode))


def _progress_bar(progress: bool) -> Progress:
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=Console(stderr=True),
        disable=not progress,
    )


def run_local(
    specs: Sequence[TrialSpec], workers: int, trial_fn: TrialFn, label: str, progress: bool
) -> dict[int, dict[str, Any]]:
    """Run the trials on the executor's process pool; recover from dead workers.

    A dying worker breaks the whole pool: the trials that finished are read back from their
    folders, those that were running are re-run one by one in processes of their own (so
    the one that kills its process is recorded as failed), and the pool takes the rest.
    """
    results: dict[int, dict[str, Any]] = {}
    pending = list(specs)
    while pending:
        if workers > 1 and len(pending) == 1:
            with _progress_bar(progress) as bar:
                tick = bar.add_task(label, total=1)
                results[pending[0].index] = _isolated(trial_fn, pending[0])
                bar.advance(tick)
            return results
        tasks = [Task(guarded_trial, (trial_fn, s), label=s.name) for s in pending]
        try:
            outputs = run_tasks(
                tasks, workers=workers, seed_arg=None, description=label, progress=progress
            )
        except TaskError as err:
            if not isinstance(err.__cause__, BrokenProcessPool):
                raise
        else:
            results.update({s.index: out for s, out in zip(pending, outputs, strict=True)})
            return results
        for spec in pending:
            outcome = outcome_on_disk(spec)
            if outcome is not None:
                results[spec.index] = outcome
        remaining = [s for s in pending if s.index not in results]
        suspects = [s for s in remaining if (s.run_dir / STARTED_FILE).exists()]
        for spec in suspects or remaining[:1]:
            results[spec.index] = _isolated(trial_fn, spec)
        pending = [s for s in remaining if s.index not in results]
    return results


def _ray_task(trial_fn: TrialFn, spec: TrialSpec) -> dict[str, Any]:
    return guarded_trial(trial_fn, spec)


def run_ray(
    specs: Sequence[TrialSpec],
    trial_fn: TrialFn,
    label: str,
    progress: bool,
    address: str | None,
) -> dict[int, dict[str, Any]]:
    """The same trials as Ray tasks (one CPU each, never retried)."""
    try:
        import ray
        import ray.exceptions
    except ImportError as err:
        raise RayUnavailableError(
            "the ray backend needs Ray: install the extra with `pip install 'flapnav[ray]'`"
        ) from err
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(address=address)
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(_ray_task)
        refs = {remote.remote(trial_fn, spec): spec for spec in specs}
        results: dict[int, dict[str, Any]] = {}
        waiting = list(refs)
        with _progress_bar(progress) as bar:
            tick = bar.add_task(label, total=len(waiting))
            while waiting:
                done, waiting = ray.wait(waiting, num_returns=1)
                for ref in done:
                    spec = refs[ref]
                    try:
                        results[spec.index] = ray.get(ref)
                    except ray.exceptions.RayError as err:
                        reason = f"{type(err).__name__}: {str(err).splitlines()[0]}"
                        results[spec.index] = _error_record(spec, reason, str(err))
                    bar.advance(tick)
        return results
    finally:
        if started_here:
            ray.shutdown()


def _distribution(values: Sequence[float]) -> dict[str, float | int | None]:
    finite = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if finite.size == 0:
        return {"n": 0, "mean": None, "median": None, "p90": None, "min": None, "max": None}
    return {
        "n": int(finite.size),
        "mean": float(finite.mean()),
        "median": float(np.median(finite)),
        "p90": float(np.percentile(finite, 90)),
        "min": float(finite.min()),
        "max": float(finite.max()),
    }


def summarize(
    trials: Sequence[TrialOutcome], config: dict[str, Any], wall_time_s: float
) -> dict[str, Any]:
    """The ``summary.json`` object of a set of trial outcomes; the success rate is over the
    trials that finished (not those a stop left ``interrupted`` or ``not_run``)."""
    counts: dict[str, int] = {}
    for trial in trials:
        counts[trial.status] = counts.get(trial.status, 0) + 1
    n = len(trials)
    finished = n - sum(counts.get(s, 0) for s in (*INCOMPLETE_STATUSES, NOT_RUN_STATUS))
    distributions = {
        name: _distribution([(t.metrics or {}).get(name) for t in trials])
        for name in SUMMARY_METRICS
    }
    table = [
        {
            "trial": t.index,
            "dir": trial_dir_name(t.index),
            "seed": t.seed,
            "status": t.status,
            **{name: (t.metrics or {}).get(name) for name in SUMMARY_METRICS},
            "collisions_detected": (t.metrics or {}).get("collisions_detected"),
            "error": t.error,
            "resumed": t.resumed,
        }
        for t in trials
    ]
    return {
        **config,
        "version": flapnav.__version__,
        "trials": n,
        "success_rate": counts.get(SUCCESS_STATUS, 0) / finished if finished else None,
        "finished": finished,
        "status_counts": dict(sorted(counts.items())),
        "errors": counts.get(ERROR_STATUS, 0),
        "distributions": distributions,
        "ran": sum(1 for t in trials if not t.resumed),
        "resumed": sum(1 for t in trials if t.resumed),
        "wall_time_s": wall_time_s,
        "per_trial": table,
    }


def sweep_figures(summary: dict[str, Any], out_dir: Path) -> list[Path]:
    """``sweep_status.png`` (trials per status) and ``sweep_metrics.png`` (histograms)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flapnav.plots import DPI

    paths = []
    counts = summary["status_counts"]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    names = list(counts)
    colours = [
        "tab:green" if s == SUCCESS_STATUS else "tab:red" if s == ERROR_STATUS else "tab:gray"
        for s in names
    ]
    ax.bar(names, [counts[s] for s in names], color=colours)
    ax.set_ylabel("trials")
    rate = summary["success_rate"]
    ax.set_title(
        f"{summary['world']}: {summary['trials']} trials, success "
        + (f"{100 * rate:.0f} %" if rate is not None else "n/a")
    )
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    paths.append(out_dir / "sweep_status.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)

    fig, axes = plt.subplots(1, len(SUMMARY_METRICS), figsize=(4 * len(SUMMARY_METRICS), 3.5))
    for ax, name in zip(axes, SUMMARY_METRICS, strict=True):
        values = [row[name] for row in summary["per_trial"] if row[name] is not None]
        if values:
            ax.hist(values, bins=min(20, max(3, len(values))), color="tab:blue", alpha=0.8)
            dist = summary["distributions"][name]
            ax.axvline(dist["median"], color="k", lw=1, label="median")
            ax.axvline(dist["p90"], color="tab:red", lw=1, ls="--", label="p90")
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, "no values", ha="center", va="center", transform=ax.transAxes)
        ax.set_xlabel(name)
        ax.set_ylabel("trials")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    paths.append(out_dir / "sweep_metrics.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)
    return paths


def _config(
    world: World, base_seed: int, options: FlightOptions, params: RobotParams | None
) -> dict[str, Any]:
    """What a resumed sweep must share with the one that wrote ``out_dir``."""
    return {
        "world": world.name,
        "world_sha256": hashlib.sha256(world.source_text.encode("utf-8")).hexdigest(),
        "base_seed": base_seed,
        "sense": options.sense,
        "hover_s": options.hover_s,
        "time_limit_s": options.time_limit_s,
        "randomize": options.randomize,
        "params_sha256": hashlib.sha256(repr(params or RobotParams()).encode()).hexdigest(),
    }


def _check_config(out_dir: Path, config: dict[str, Any]) -> None:
    path = out_dir / CONFIG_FILE
    previous = read_json_if_any(path)
    if previous is None:
        return
    for key, value in config.items():
        if previous.get(key) != value:
            raise ConfigError(
                str(path),
                key,
                f"this folder holds a sweep with {key} = {previous.get(key)!r}, not {value!r};"
                " choose another --out to start a new sweep",
            )


def sweep(
    world_name_or_path: str | Path | World,
    trials: int,
    workers: int | None = None,
    backend: str = "local",
    out_dir: str | Path = Path("runs/sweep"),
    base_seed: int = 0,
    sense: bool = True,
    *,
    hover_s: float | None = None,
    time_limit_s: float | None = None,
    figures: bool = True,
    params: RobotParams | None = None,
    progress: bool = True,
    ray_address: str | None = None,
    trial_fn: TrialFn = run_trial,
) -> SweepResult:
    """Fly ``trials`` randomised flights of a world and summarise them (module docstring).

    Args:
        world_name_or_path: a built-in world name, a world TOML path, or a loaded World.
        trials: number of trials (trial folders ``trial-0000`` ...).
        workers: local processes (default ``os.cpu_count()``); unused by the ray backend.
        backend: ``"local"`` (process pool) or ``"ray"``.
        out_dir: the sweep folder.
        base_seed: the seed the per-trial seeds derive from.
        sense: fly with the wing-loading perception (ground and wall sensing).
        hover_s: fly a hover mission of that length instead of the world's route.
        time_limit_s: each flight's limit (default: the world's / the hover mission's).
        figures: write each trial's figures (the summary figures are always written).
        params: nominal robot parameters (each trial randomises around them).
        progress: show a progress bar on stderr.
        ray_address: the Ray cluster (default: Ray's own settings, e.g. ``RAY_ADDRESS``).
        trial_fn: the function run per trial (a module-level function, for tests and
            extensions); it must leave ``metrics.json`` in ``spec.run_dir`` or raise.
    """
    if not (isinstance(trials, int) and trials >= 1):
        raise ConfigError("sweep()", "trials", f"must be a whole number ≥ 1, not {trials!r}")
    if backend not in BACKENDS:
        raise ConfigError("sweep()", "backend", f"must be one of {', '.join(BACKENDS)}")
    if workers is not None and not (isinstance(workers, int) and workers >= 1):
        raise ConfigError("sweep()", "workers", f"must be a whole number ≥ 1, not {workers!r}")
    workers = workers or os.cpu_count() or 1
    world = (
        world_name_or_path
        if isinstance(world_name_or_path, World)
        else load_world(world_name_or_path)
    )
    out = check_output_dir(out_dir, "sweep")
    options = FlightOptions(
        seed=0,
        hover_s=hover_s,
        randomize=True,
        sense=sense,
        time_limit_s=time_limit_s,
        figures=figures,
    )
    config = _config(world, base_seed, options, params)
    _check_config(out, config)
    claim_output_dir(out, "sweep", resume=True)
    write_json_atomic(out / CONFIG_FILE, config)
    start = time.perf_counter()
    seeds = task_seeds(base_seed, trials)
    specs = [
        TrialSpec(
            k,
            seeds[k],
            world,
            out / trial_dir_name(k),
            FlightOptions(
                seed=seeds[k],
                hover_s=hover_s,
                randomize=True,
                sense=sense,
                time_limit_s=time_limit_s,
                figures=figures,
            ),
            params,
        )
        for k in range(trials)
    ]
    kept = {s.index: m for s in specs if (m := complete_metrics(s.run_dir, s.seed)) is not None}
    todo = [s for s in specs if s.index not in kept]
    for spec in todo:
        (spec.run_dir / STARTED_FILE).unlink(missing_ok=True)
    label = f"sweep {world.name}"
    results: dict[int, dict[str, Any]] = {}
    stopped: KeyboardInterrupt | None = None
    try:
        if todo and backend == "local":
            results = run_local(todo, workers, trial_fn, label, progress)
        elif todo:
            results = run_ray(todo, trial_fn, label, progress, ray_address)
    except KeyboardInterrupt as stop:  # the summary of what is on disk, then stop
        stopped = stop
        results = {s.index: o for s in todo if (o := outcome_on_disk(s)) is not None}
        for spec in todo:
            if spec.index not in results:
                interrupted = read_json_if_any(spec.run_dir / "metrics.json")
                status = "interrupted" if isinstance(interrupted, dict) else NOT_RUN_STATUS
                results[spec.index] = {"status": status, "metrics": interrupted}
    outcomes = []
    for spec in specs:
        if spec.index in kept:
            metrics = kept[spec.index]
            outcome = TrialOutcome(
                spec.index, spec.seed, metrics["status"], spec.run_dir, metrics, resumed=True
            )
            outcomes.append(outcome)
            continue
        record = results.get(spec.index) or outcome_on_disk(spec) or {}
        status = record.get("status", ERROR_STATUS)
        outcomes.append(
            TrialOutcome(
                spec.index,
                spec.seed,
                status,
                spec.run_dir,
                record.get("metrics") if status != ERROR_STATUS else None,
                record.get("error", "no result") if status == ERROR_STATUS else None,
            )
        )
    wall = time.perf_counter() - start
    run_config = {**config, "backend": backend, "workers": workers if backend == "local" else None}
    summary = summarize(outcomes, run_config, wall)
    summary["interrupted"] = stopped is not None
    paths = sweep_figures(summary, out)
    write_json_atomic(out / SUMMARY_FILE, summary)
    if stopped is not None:
        raise stopped
    return SweepResult(out, world.name, backend, outcomes, summary, wall, paths)
