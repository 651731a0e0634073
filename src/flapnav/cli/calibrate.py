"""``flapnav calibrate ground|wall|flight|ground-effect``: the calibrations' command lines."""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from flapnav.argtypes import drive_voltage_v, in_range, positive, seed
from flapnav.config import WHOLE_FILE, ConfigError
from flapnav.experiments.calibration import (
    CALIBRATION_VOLTAGES_V,
    calibrate_ground,
    calibrate_wall,
)
from flapnav.experiments.direction_fit import BATTERY_SEEDS
from flapnav.experiments.inflight import calibrate_flight
from flapnav.flight.inflight import PAIRS
from flapnav.logs import write_json_atomic
from flapnav.params import load_params
from flapnav.recorded import read_recording
from flapnav.rundir import claim_output_dir
from flapnav.sim.ground_fit import fit_ground_effect, write_fit


def _two_voltages(voltages: Sequence[float] | None) -> None:
    """A calibration interpolates between voltages: the command line must give two or more."""
    if voltages is not None and len(set(voltages)) < 2:
        raise ConfigError(
            "command line", "--voltages", f"needs at least two voltages, got {list(voltages)}"
        )


@contextlib.contextmanager
def marked_if_stopped(out: Path, kind: str) -> Iterator[None]:
    """A calibration is one piece: its folder is claimed before the work, and a stop request
    leaves ``status.json`` saying ``interrupted`` there (running it again does it whole)."""
    claim_output_dir(out, kind)
    try:
        yield
    except KeyboardInterrupt:
        write_json_atomic(out / "status.json", {"status": "interrupted", "kind": kind})
        raise


def _cmd_ground(args: argparse.Namespace) -> int:
    _two_voltages(args.voltages)
    params = load_params(args.params)
    with marked_if_stopped(args.out, "ground calibration"):
        sweep = calibrate_ground(
            args.out, args.workers, args.seed, voltages_v=args.voltages, params=params
        )
    cal = sweep.calibration
    print(
        f"ground sweep: {len(sweep.points)} points in {sweep.wall_time_s:.1f} s; at 12 V the "
        f"3.3 c̄ fit gives {cal.left(12.0):.3f} A left, {cal.right(12.0):.3f} A right "
        "(paper 0.242, 0.205)"
    )
    for v in sorted(sweep.lift_peak_chords):
        print(
            f"  {v:4g} V: lift peak {sweep.lift_peak_chords[v]:.2f} c̄, drag minimum "
            f"{sweep.drag_minimum_chords[v]:.2f} c̄"
        )
    print(f"wrote {args.out}/ground_sweep.csv, ground_fit.json, ground_calibration.json, *.png")
    return 0


def _cmd_wall(args: argparse.Namespace) -> int:
    _two_voltages(args.voltages)
    params = load_params(args.params)
    with marked_if_stopped(args.out, "wall calibration"):
        wall = calibrate_wall(
            args.out, args.workers, args.seed, voltages_v=args.voltages, params=params
        )
    rises = [100.0 * (r[4] / r[3] - 1.0) for r in wall.rows]
    print(
        f"wall calibration: {len(wall.rows)} rows in {wall.wall_time_s:.1f} s; strikes raise "
        f"the loaded half-stroke by {min(rises):.1f}-{max(rises):.1f} %"
    )
    print(f"wrote {args.out}/wall_calibration.csv, wall_bounds.json, wall_calibration.png")
    return 0


def _cmd_ground_effect(args: argparse.Namespace) -> int:
    command = f"flapnav calibrate ground-effect --targets {args.targets.name}"
    fit = fit_ground_effect(args.targets, command)
    write_fit(fit, args.out)
    print(
        f"ground-effect fit of {args.targets}: normal factor peaks at "
        f"{fit['normal_peak_chords']:.2f} c̄ ({fit['normal_peak_factor']:.3f}), tangential "
        f"minimum at {fit['tangential_minimum_chords']:.2f} c̄ "
        f"({fit['tangential_minimum_factor']:.3f}), rms residual {fit['rms_residual']:.4f}"
    )
    print(f"wrote {args.out}")
    return 0


def _print_rates(how: str, report: dict, rates: Sequence[tuple[str, str]]) -> None:
    """One line per (key, text) of ``rates``: the report's rate, its 95 % interval and n."""
    for key, text in rates:
        r = report[key]
        low, high = r["ci95"] or (float("nan"), float("nan"))
        print(
            f"{how}: {text} {100 * r['rate']:.1f} % [{100 * low:.1f}, {100 * high:.1f}] of {r['n']}"
        )


def _cmd_perception(args: argparse.Namespace) -> int:
    from flapnav.experiments.perception_fit import calibrate_perception

    with marked_if_stopped(args.out, "perception calibration"):
        model = calibrate_perception(args.out, args.trials, args.held_out, args.workers, args.seed)
    rates = (
        ("struck_detected", "struck wingbeats detected"),
        ("struck_right", "struck wingbeats classified right"),
        ("free_flagged", "free wingbeats flagged"),
    )
    _print_rates("held out", model.report or {}, rates)
    print(f"wrote {args.out}/strike_model.json, perception_report.json, perception_confusion.png")
    return 0


def _cmd_direction(args: argparse.Namespace) -> int:
    from flapnav.experiments.direction_fit import (
        LABEL_FILE,
        calibrate_directions,
        read_touch_labels,
    )

    for path in args.logs or ():
        read_recording(path)  # every recording and label file checked before the folder
        read_touch_labels(path.parent / LABEL_FILE)
    for folder in args.flights or ():
        if not any(folder.glob("**/log.parquet")):
            raise ConfigError(str(folder), WHOLE_FILE, "holds no flight (no log.parquet)")
    with marked_if_stopped(args.out, "direction calibration"):
        try:
            model = calibrate_directions(
                args.out,
                flights=args.flights or (),
                logs=args.logs or (),
                per_kind=args.flights_per_kind,
                battery_seeds=args.battery_seeds,
                hidden=args.hidden_units,
                workers=args.workers,
            )
        except ValueError as err:
            print(f"flapnav calibrate direction: {err}", file=sys.stderr)
            return 1
    rates = (
        ("wall_right", "events of a wall classified right"),
        ("first_wall_right", "flights' first events classified right"),
        ("false_found", "events of no wall found false"),
        ("wall_dropped", "events of a wall dropped"),
    )
    _print_rates("cross-validated by flight", model.report or {}, rates)
    print(f"wrote {args.out}/direction_model.json, direction_report.json, direction_confusion.png")
    return 0


def add_calibrate_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``flapnav calibrate ground|wall|flight --out DIR [--workers K] [--seed N]``."""
    p = sub.add_parser(
        "calibrate", help="the paper's calibrations on the simulated stand, and in flight"
    )
    which = p.add_subparsers(dest="experiment", required=True)
    for name, run, text in (
        ("ground", _cmd_ground, "ground-effect sweep: clearance 15 → 1.5 c̄"),
        ("wall", _cmd_wall, "wall strikes: four single-wing scenarios at 3.3 c̄"),
    ):
        q = which.add_parser(name, help=text)
        q.add_argument(
            "--out", type=Path, required=True, metavar="DIR", help="output folder of the fit"
        )
        q.add_argument(
            "--workers", type=positive(int), default=None, help="processes (default: all cores)"
        )
        q.add_argument("--seed", type=seed, default=0, help="base random seed (default 0)")
        q.add_argument(
            "--voltages",
            type=drive_voltage_v,
            nargs="+",
            default=list(CALIBRATION_VOLTAGES_V),
            help="drive amplitudes, V (default: the paper's 10-15 V in 1 V steps)",
        )
        q.add_argument(
            "--params", type=Path, help="TOML file overriding robot parameters (see params.py)"
        )
        q.set_defaults(run=run)
    q = which.add_parser("perception", help="fit the strike classifier on labelled wingbeats")
    q.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    q.add_argument(
        "--trials", type=in_range(int, 20, 100_000), default=360, help="stand trials to fit"
    )
    q.add_argument(
        "--held-out", type=in_range(int, 10, 100_000), default=120, help="stand trials to report"
    )
    q.add_argument(
        "--workers", type=positive(int), default=None, help="processes (default: all cores)"
    )
    q.add_argument("--seed", type=seed, default=0, help="base random seed (default 0)")
    q.set_defaults(run=_cmd_perception)
    q = which.add_parser(
        "direction", help="fit the collision events' direction classifier on labelled flights"
    )
    q.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    q.add_argument(
        "--flights-per-kind",
        type=positive(int),
        default=12,
        help="dev wall, clutter and corridor worlds flown, each (default 12)",
    )
    q.add_argument(
        "--battery-seeds",
        type=positive(int),
        default=BATTERY_SEEDS,
        help=f"strike-battery flights per direction and payload (default {BATTERY_SEEDS})",
    )
    q.add_argument(
        "--flights",
        type=Path,
        nargs="+",
        metavar="DIR",
        help="fit on the simulated flights in these folders instead (labelled from their truth)",
    )
    q.add_argument(
        "--logs",
        type=Path,
        nargs="+",
        metavar="FILE",
        help="fit on these recordings instead (a touches.csv beside each)",
    )
    q.add_argument(
        "--hidden-units",
        type=in_range(int, -1, 1024),
        default=32,
        help="hidden units (0: a logistic model; default 32)",
    )
    q.add_argument(
        "--workers", type=positive(int), default=None, help="processes (default: all cores)"
    )
    q.set_defaults(run=_cmd_direction)
    data = Path(__file__).resolve().parent.parent / "data"
    q = which.add_parser(
        "ground-effect", help="fit the ground-effect factors to their tabulated targets"
    )
    q.add_argument(
        "--targets",
        type=Path,
        default=data / "ground_effect_targets.csv",
        help="target table (default: the shipped flapnav/data/ground_effect_targets.csv)",
    )
    q.add_argument(
        "--out",
        type=Path,
        default=data / "ground_effect_fit.json",
        help="fit file (default: the shipped flapnav/data/ground_effect_fit.json)",
    )
    q.set_defaults(run=_cmd_ground_effect)
    add_flight_parser(which)


def _cmd_flight(args: argparse.Namespace) -> int:
    for path in args.logs or ():
        read_recording(path)  # every recording checked before the folder is made
    with marked_if_stopped(args.out, "flight calibration"):
        fit = calibrate_flight(
            args.out, args.flights, logs=args.logs, workers=args.workers, base_seed=args.seed
        )
    model = fit.model
    before = np.mean([model.free_rise[p] for p in PAIRS])
    after = np.mean([model.residual_rise[p] for p in PAIRS])
    print(
        f"in-flight current model: {model.wingbeats} free wingbeats from {len(fit.recordings)} "
        f"recordings; rms rise {before:.3f} → {after:.3f}; wrote {args.out}/flight_model.json, "
        "flight_model.png"
    )
    return 0


def add_flight_parser(which: argparse._SubParsersAction) -> None:
    """Register ``flapnav calibrate flight --out DIR [--flights N | --logs FILE ...]``."""
    q = which.add_parser("flight", help="in-flight current model, from free flights")
    q.add_argument(
        "--out", type=Path, required=True, metavar="DIR", help="output folder of the fit"
    )
    q.add_argument("--flights", type=positive(int), default=8, help="sorties to fly (default 8)")
    q.add_argument(
        "--logs", type=Path, nargs="+", help="recorded free flights to fit instead of flying"
    )
    q.add_argument(
        "--workers", type=positive(int), default=None, help="processes (default: all cores)"
    )
    q.add_argument("--seed", type=seed, default=0, help="base seed of the sorties (default 0)")
    q.set_defaults(run=_cmd_flight)
