"""Monte Carlo sweeps: per-trial seeds, resume, failures recorded, backends agree.

Every flight here is cut short (1-1.5 s of simulated time: the rest calibration and the
start of the take-off), which is all these properties need.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from flapnav.config import ConfigError
from flapnav.experiments.executor import task_seeds
from flapnav.experiments.sweep import (
    RayUnavailableError,
    TrialSpec,
    complete_metrics,
    run_trial,
    sweep,
)
from flapnav.logs import read_log

# one second on the pad: each trial ends out of time before lift-off (no_takeoff)
SHORT = {"hover_s": 1.0, "time_limit_s": 1.0, "sense": False, "figures": False}
WALL_CLOCK_KEYS = {"sim_wall_time_s", "real_time_factor"}


def _failing_trial(spec: TrialSpec) -> dict:
    """Trial 1 raises, trial 2 kills its worker process; the others fly."""
    if spec.index == 1:
        raise RuntimeError("injected failure")
    if spec.index == 2:
        os._exit(7)
    return run_trial(spec)


def _metrics(path: Path) -> dict:
    metrics = json.loads((path / "metrics.json").read_text())
    return {k: v for k, v in metrics.items() if k not in WALL_CLOCK_KEYS}


def test_trials_get_the_executor_seeds_and_write_summary(tmp_path: Path) -> None:
    result = sweep("hover", 2, workers=1, out_dir=tmp_path, progress=False, **SHORT)
    seeds = task_seeds(0, 2)
    assert [t.seed for t in result.trials] == seeds
    for k, trial in enumerate(result.trials):
        assert trial.run_dir == tmp_path / f"trial-{k:04d}"
        assert _metrics(trial.run_dir)["seed"] == seeds[k]
        assert _metrics(trial.run_dir)["randomized"] is True
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status_counts"] == {"no_takeoff": 2}
    assert summary["success_rate"] == 0.0
    flight_time = summary["distributions"]["flight_time_s"]
    assert flight_time["n"] == 2
    assert flight_time["mean"] == pytest.approx(1.0)
    assert set(flight_time) >= {"mean", "median", "p90"}
    assert summary["distributions"]["terrain_rmse_m"]["n"] == 0
    assert [row["dir"] for row in summary["per_trial"]] == ["trial-0000", "trial-0001"]
    assert (tmp_path / "sweep_status.png").stat().st_size > 0
    assert (tmp_path / "sweep_metrics.png").stat().st_size > 0


def test_resume_runs_only_the_incomplete_trial(tmp_path: Path) -> None:
    first = sweep("hover", 2, workers=1, out_dir=tmp_path, progress=False, **SHORT)
    assert first.ran == 2
    kept = tmp_path / "trial-0000" / "metrics.json"
    kept_stamp = kept.stat().st_mtime_ns
    before = _metrics(tmp_path / "trial-0001")
    (tmp_path / "trial-0001" / "metrics.json").unlink()

    second = sweep("hover", 2, workers=1, out_dir=tmp_path, progress=False, **SHORT)
    assert [t.resumed for t in second.trials] == [True, False]
    assert second.ran == 1
    assert kept.stat().st_mtime_ns == kept_stamp
    assert _metrics(tmp_path / "trial-0001") == before  # the same seed flies the same
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert (summary["ran"], summary["resumed"]) == (1, 1)


def test_an_interrupted_trial_is_not_complete(tmp_path: Path) -> None:
    (tmp_path / "metrics.json").write_text(json.dumps({"status": "interrupted", "seed": 3}))
    assert complete_metrics(tmp_path) is None
    (tmp_path / "metrics.json").write_text(json.dumps({"status": "crashed", "seed": 3}))
    assert complete_metrics(tmp_path, seed=3) == {"status": "crashed", "seed": 3}
    assert complete_metrics(tmp_path, seed=4) is None
    (tmp_path / "metrics.json").write_text('{"status": "cra')
    assert complete_metrics(tmp_path) is None


def test_resuming_with_another_configuration_is_refused(tmp_path: Path) -> None:
    sweep("hover", 1, workers=1, out_dir=tmp_path, progress=False, **SHORT)
    with pytest.raises(ConfigError, match="base_seed"):
        sweep("hover", 1, workers=1, out_dir=tmp_path, base_seed=5, progress=False, **SHORT)


def test_failing_trials_are_recorded_and_the_others_fly(tmp_path: Path) -> None:
    result = sweep(
        "hover", 4, workers=2, out_dir=tmp_path, progress=False, trial_fn=_failing_trial, **SHORT
    )
    statuses = [t.status for t in result.trials]
    assert statuses == ["no_takeoff", "error", "error", "no_takeoff"]
    assert result.trials[1].error == "RuntimeError: injected failure"
    assert result.trials[2].error == "worker process died (exit code 7)"
    for k in (1, 2):
        record = json.loads((tmp_path / f"trial-{k:04d}" / "error.json").read_text())
        assert record["status"] == "error"
        assert record["seed"] == result.trials[k].seed
    assert "Traceback" in json.loads((tmp_path / "trial-0001" / "error.json").read_text())["detail"]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status_counts"] == {"error": 2, "no_takeoff": 2}
    assert summary["per_trial"][2]["error"] == "worker process died (exit code 7)"


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="backend"):
        sweep("hover", 1, backend="slurm")
    with pytest.raises(ValueError, match="trials"):
        sweep("hover", 0)
    with pytest.raises(ConfigError, match="no such file"):
        sweep("no-such-world.toml", 1)


@pytest.fixture(scope="module")
def ray_cluster():
    ray = pytest.importorskip(
        "ray", reason="Ray is not installed (optional extra: pip install 'flapnav[ray]')"
    )
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_local_and_ray_backends_fly_the_same_trials(tmp_path: Path, ray_cluster) -> None:
    options = {**SHORT, "time_limit_s": 1.5}
    local = sweep("hover", 2, workers=1, out_dir=tmp_path / "local", progress=False, **options)
    remote = sweep("hover", 2, backend="ray", out_dir=tmp_path / "ray", progress=False, **options)
    assert remote.backend == "ray"
    for a, b in zip(local.trials, remote.trials, strict=True):
        assert (a.seed, a.status) == (b.seed, b.status)
        assert _metrics(a.run_dir) == _metrics(b.run_dir)
        log_a, log_b = read_log(a.run_dir / "log.parquet"), read_log(b.run_dir / "log.parquet")
        assert log_a.keys() == log_b.keys()
        for name in log_a:
            np.testing.assert_array_equal(log_a[name], log_b[name], err_msg=name)


def test_ray_backend_without_ray_says_how_to_install_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now fails
    with pytest.raises(RayUnavailableError, match=r"flapnav\[ray\]"):
        sweep("hover", 1, backend="ray", out_dir=tmp_path, progress=False, **SHORT)
