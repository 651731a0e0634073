"""``flapnav bench``: what it reports and how it is asked (no timing is asserted).

What they prove: the bench reports the bare step, the step with contacts off and with all
constraints off, the plant, the closed-loop hover and the sensing flight, each with its
real-time factor, and their ratios to the bare step; the sweep
throughput reports, under a prefix per workload, flights per minute, the speed-up and the
real-time factors that follow from its times; bad bench options exit 2 with one line.
"""

from __future__ import annotations

import json

import pytest

from flapnav.cli import main
from flapnav.experiments.bench import SweepThroughput

EXIT_BAD_INPUT = 2


def test_bench_reports_the_step_with_contacts_and_constraints_off(capsys) -> None:
    argv = ["bench", "--world", "corridor", "--seconds", "0.02", "--repeats", "1"]
    assert main([*argv, "--sweep-trials", "0"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["world"] == "corridor"
    for name in ("bare", "contacts_off", "constraints_off", "plant", "closed_loop", "sensing"):
        us = report[f"{name}_us_per_step"]
        assert us > 0.0
        assert report[f"{name}_real_time_factor"] == pytest.approx(1e6 / (us * 1e4))
    for name in ("closed_loop", "sensing"):  # the flights against the bare step
        ratio = report[f"{name}_us_per_step"] / report["bare_us_per_step"]
        assert report[f"{name}_over_bare"] == pytest.approx(ratio)
    for name in ("contacts_off", "constraints_off"):
        ratio = report["bare_us_per_step"] / report[f"{name}_us_per_step"]
        assert report[f"bare_over_{name}"] == pytest.approx(ratio)
    assert not any(key.startswith("sweep") for key in report)


def test_sweep_throughput_keys_follow_from_its_times() -> None:
    run = SweepThroughput(
        "corridor",
        trials=8,
        workers=2,
        hover_s=None,
        pool_start_s=5.0,
        one_worker_s=48.0,
        all_workers_s=25.0,
        flight_time_s=176.0,
    )
    report = run.as_dict("sweep_long_")
    assert all(key.startswith("sweep_long_") for key in report)
    assert report["sweep_long_speedup"] == pytest.approx(48.0 / 25.0)
    assert report["sweep_long_one_worker_flights_per_min"] == pytest.approx(10.0)
    assert report["sweep_long_all_workers_flights_per_min"] == pytest.approx(8 * 60 / 25.0)
    assert report["sweep_long_one_worker_real_time_factor"] == pytest.approx(176.0 / 48.0)
    assert report["sweep_long_all_workers_real_time_factor"] == pytest.approx(176.0 / 25.0)
    assert report["sweep_long_mean_flight_time_s"] == pytest.approx(22.0)
    assert report["sweep_long_hover_s"] is None and report["sweep_long_pool_start_s"] == 5.0


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--sweep-workers", "0"], "--sweep-workers"),
        (["--repeats", "0"], "--repeats"),
        (["--world", "no-such-world"], "no-such-world"),
    ],
)
def test_bad_bench_options_exit_2_with_one_line(capsys, argv, says) -> None:
    assert main(["bench", "--seconds", "0.02", "--sweep-trials", "0", *argv]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err and len(err.strip().splitlines()) <= 2
