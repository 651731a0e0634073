"""The executor's workers: forked warm from the fork server, clean, and the parent's flapnav.

What they prove: a pool worker starts with the plant's tick already compiled (the server's
warm-up flight compiled it, so no worker compiles it again), with the same flapnav package
as the process that started it, on the main thread only, with no MuJoCo callback installed
and no plant registered; a sweep's trials give the same metrics on one worker (in this
process) and on two (forked workers); and a stop request that reaches the pool still ends
the sweep with its unfinished trials marked, for a resume to redo.
"""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

import mujoco
import pytest

import flapnav
from flapnav.experiments.executor import Task, run_tasks, start_workers
from flapnav.experiments.sweep import TrialSpec, run_trial, sweep

SHORT = {"hover_s": 1.0, "time_limit_s": 1.0, "sense": False, "figures": False}
WALL_CLOCK_KEYS = {"sim_wall_time_s", "real_time_factor"}


def _worker_state() -> dict:
    """What a worker holds before it has run anything of its own."""
    from flapnav.sim import aero, kernel

    return {
        "pid": os.getpid(),
        "flapnav": flapnav.__file__,
        "plant_tick_compiled": len(kernel.plant_tick.signatures) > 0,
        "threads": threading.active_count(),
        "passive_callback": mujoco.get_mjcb_passive() is not None,
        "plants_registered": int((aero._REGISTRY[:, 0] != 0).sum()),
    }


def test_pool_workers_start_warm_clean_and_with_this_flapnav() -> None:
    start_workers()
    states = run_tasks([Task(_worker_state)] * 2, workers=2, seed_arg=None, progress=False)
    for state in states:
        assert state["pid"] != os.getpid()
        assert state["flapnav"] == flapnav.__file__
        assert state["plant_tick_compiled"]
        assert state["threads"] == 1
        assert not state["passive_callback"] and state["plants_registered"] == 0


def test_start_workers_is_idempotent() -> None:
    start_workers()
    assert start_workers() >= 0.0  # a running server is reused: no error, no new warm-up


def _metrics(run_dir: Path) -> dict:
    metrics = json.loads((run_dir / "metrics.json").read_text())
    return {k: v for k, v in metrics.items() if k not in WALL_CLOCK_KEYS}


def test_one_worker_and_two_fly_the_same_trials(tmp_path: Path) -> None:
    one = sweep("hover", 2, workers=1, out_dir=tmp_path / "one", progress=False, **SHORT)
    two = sweep("hover", 2, workers=2, out_dir=tmp_path / "two", progress=False, **SHORT)
    for a, b in zip(one.trials, two.trials, strict=True):
        assert _metrics(a.run_dir) == _metrics(b.run_dir)


def _stopping_trial(spec: TrialSpec) -> dict:
    """Trial 1 is stopped as a signal would stop it; the others fly."""
    if spec.index == 1:
        raise KeyboardInterrupt(f"trial {spec.index} stopped")
    return run_trial(spec)


def test_a_stop_inside_a_pool_worker_stops_the_sweep_and_resume_redoes_it(
    tmp_path: Path,
) -> None:
    with pytest.raises(KeyboardInterrupt):
        sweep(
            "hover",
            3,
            workers=2,
            out_dir=tmp_path,
            progress=False,
            trial_fn=_stopping_trial,
            **SHORT,
        )
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["interrupted"] is True
    statuses = [t["status"] for t in summary["per_trial"]]
    assert statuses[1] == "not_run" and set(statuses) <= {"no_takeoff", "interrupted", "not_run"}
    resumed = sweep("hover", 3, workers=2, out_dir=tmp_path, progress=False, **SHORT)
    assert [t.status for t in resumed.trials] == ["no_takeoff"] * 3
    assert resumed.summary["interrupted"] is False
    assert resumed.ran == sum(s != "no_takeoff" for s in statuses)
