"""A generic parallel map over tasks: a process pool, a progress bar, results in task order.

A :class:`Task` is a picklable callable (a module-level function) with its arguments. Each
task is given its own seed, derived deterministically from a base seed and the task's
position (:func:`task_seeds`, NumPy ``SeedSequence.spawn``), as the keyword argument named by
``seed_arg`` (``"seed"``; None passes none): the results do not depend on the number of
workers or on the order in which tasks finish.

``workers`` defaults to ``os.cpu_count()``; with one worker (or one task) everything runs
in this process, which is also the way to debug a task. The pool's workers stay up for all
the tasks of a call and start warm (:func:`worker_context`): they are forked from a fork
server, a fresh process started once per calling process (no inherited threads, MuJoCo
callbacks or open files), which has imported flapnav and compiled its kernels once. The
first failing task cancels the rest and its exception is raised again here, naming the task.
A stop request (``KeyboardInterrupt``, here or in a worker) cancels the rest, asks the
running workers to stop, waits for them, and is raised again.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.context
import multiprocessing.forkserver
import os
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn


@dataclass(frozen=True)
class Task:
    """One unit of work: ``fn(*args, **kwargs, seed=...)``; ``label`` names it in errors."""

    fn: Callable[..., Any]
    args: tuple[Any, ...] = ()
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    label: str = ""


class TaskError(RuntimeError):
    """A task raised; the original exception is the ``__cause__``."""


def task_seeds(base_seed: int, count: int) -> list[int]:
    """``count`` independent 63-bit seeds derived from ``base_seed`` (stable across runs)."""
    children = np.random.SeedSequence(base_seed).spawn(count)
    return [int(c.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1)) for c in children]


WARM_UP_MODULE = "flapnav.experiments.warmup"  # what the fork server imports, see its docstring
_SERVER_LOCK = threading.Lock()


def worker_context() -> multiprocessing.context.BaseContext:
    """The start method of every worker process: the warm fork server where the platform has
    one (Linux, macOS), else ``spawn``.

    The server is started on first use (and again should it have died). With this process's
    import path, so that a worker runs the same flapnav as its parent, it imports ``__main__``
    (as ``spawn`` would in each worker) and :mod:`flapnav.experiments.warmup`, which compiles
    what numba cannot cache on disk (the plant tick and the aerodynamics callback: about 3 s
    per process). A forked worker then starts in milliseconds instead of re-importing and
    re-compiling (about 6 s per process here). Workers inherit the server's environment
    variables: this process's as they were when the server started.
    """
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    with _SERVER_LOCK:
        multiprocessing.forkserver.set_forkserver_preload(["__main__", WARM_UP_MODULE])
        previous = os.environ.get("PYTHONPATH")
        os.environ["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
        try:
            multiprocessing.forkserver.ensure_running()  # a no-op while it runs
        finally:
            if previous is None:
                del os.environ["PYTHONPATH"]
            else:
                os.environ["PYTHONPATH"] = previous
    return multiprocessing.get_context("forkserver")


def start_workers() -> float:
    """Start the fork server and wait until a worker forked from it answers; the seconds
    that took (a few hundredths if the server was up already).

    Pools start it by themselves; call this to keep its one-off cost out of a measurement.
    """
    start = time.perf_counter()
    with ProcessPoolExecutor(1, mp_context=worker_context()) as pool:
        pool.submit(os.getpid).result()
    return time.perf_counter() - start


def stop_workers() -> None:
    """Ask every worker process of this process to stop (SIGTERM): a task that handles stop
    signals (:class:`flapnav.stopping.StopSignals`) completes its unfinished piece first."""
    for child in multiprocessing.active_children():
        child.terminate()


def _call(fn: Callable[..., Any], args: tuple, kwargs: Mapping[str, Any]) -> Any:
    return fn(*args, **kwargs)


def _kwargs(task: Task, seed: int, seed_arg: str | None) -> dict[str, Any]:
    kwargs = dict(task.kwargs)
    if seed_arg is not None:
        kwargs[seed_arg] = seed
    return kwargs


def run_tasks(
    tasks: Sequence[Task],
    *,
    workers: int | None = None,
    seed: int = 0,
    seed_arg: str | None = "seed",
    description: str = "tasks",
    progress: bool = True,
    console: Console | None = None,
) -> list[Any]:
    """Run every task; their results, in task order (see the module docstring).

    Args:
        workers: processes to use (default ``os.cpu_count()``; at most one per task).
        seed: base seed of the per-task seeds.
        seed_arg: keyword under which each task receives its seed (None: none passed).
        description: the progress bar's label.
        progress: show a progress bar (on stderr).
    """
    tasks = list(tasks)
    if workers is None:
        workers = os.cpu_count() or 1
    if workers < 1:
        raise ValueError(f"workers must be at least 1, not {workers}")
    seeds = task_seeds(seed, len(tasks))
    results: list[Any] = [None] * len(tasks)
    bar = Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console or Console(stderr=True),
        disable=not progress,
        transient=False,
    )
    with bar:
        tick = bar.add_task(description, total=len(tasks))
        if workers == 1 or len(tasks) <= 1:
            for k, task in enumerate(tasks):
                try:
                    results[k] = _call(task.fn, task.args, _kwargs(task, seeds[k], seed_arg))
                except Exception as err:  # a stop request (KeyboardInterrupt) passes through
                    raise TaskError(f"task {task.label or k} failed: {err}") from err
                bar.advance(tick)
            return results
        with ProcessPoolExecutor(min(workers, len(tasks)), mp_context=worker_context()) as pool:
            futures: dict[Future, int] = {
                pool.submit(_call, t.fn, t.args, _kwargs(t, seeds[k], seed_arg)): k
                for k, t in enumerate(tasks)
            }
            pending = set(futures)
            try:
                while pending:
                    done, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for future in done:
                        k = futures[future]
                        err = future.exception()
                        if isinstance(err, KeyboardInterrupt):
                            raise err  # a worker was stopped: the whole run stops
                        if err is not None:
                            label = tasks[k].label or k
                            raise TaskError(f"task {label} failed: {err}") from err
                        results[k] = future.result()
                        bar.advance(tick)
            except BaseException as err:
                for future in pending:
                    future.cancel()
                if isinstance(err, KeyboardInterrupt):
                    stop_workers()
                pool.shutdown(wait=True, cancel_futures=True)
                raise
    return results
