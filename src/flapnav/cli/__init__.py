"""The ``flapnav`` command line.

Exit status: 0 done (a flight: reached its goal); 1 a flight that ended otherwise (crashed,
time limit, diverged, ...; its run folder is complete); 2 bad input (one line on stderr naming
the file or argument and the reason, nothing written); 128 + N stopped by signal N (SIGINT
130, SIGTERM 143, SIGHUP 129), with every finished piece on disk and the unfinished one marked
``interrupted``.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from collections.abc import Sequence
from pathlib import Path

import flapnav
from flapnav.argtypes import drive_voltage_v, duration_s, in_range, positive, seed
from flapnav.benchmark.cli import add_benchmark_parsers
from flapnav.cli.calibrate import add_calibrate_parser
from flapnav.cli.perceive import add_perception_option, add_sense_parser, add_strikes_parser
from flapnav.cli.runs import add_report_parser, add_sweep_parser, add_video_parser
from flapnav.config import ConfigError
from flapnav.stopping import StopSignals, exit_code

EXIT_FLIGHT_FAILED = 1
EXIT_BAD_INPUT = 2


class HelpFormatter(argparse.HelpFormatter):
    """Help text that ends with the option's default, where it has a meaningful one."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "%(default)" not in text
            and "(default" not in text
            and action.option_strings
            and not any(default is no for no in (None, False, argparse.SUPPRESS))
            and not isinstance(default, list)
        ):
            text += " (default %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def add_out_dir(parser: argparse.ArgumentParser, what: str, **kwargs) -> None:
    """``--out DIR``: the command's output folder (checked before any work starts)."""
    kwargs.setdefault("required", True)
    parser.add_argument("--out", type=Path, metavar="DIR", help=what, **kwargs)


def _add_params(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--params",
        type=Path,
        metavar="FILE",
        help="TOML file overriding robot parameters (tables mirror flapnav/params.py)",
    )
    parser.add_argument("--seed", type=seed, default=0, help="random seed")


def _cmd_stand(args: argparse.Namespace) -> int:
    from flapnav.experiments.stand import stand, summary_text
    from flapnav.params import load_params
    from flapnav.sim.rig import StandConfig

    params = load_params(args.params)
    if args.wall_side is not None and args.wall_distance_m is None:
        raise ConfigError("command line", "--wall-distance-m", "required with --wall-side")
    clearance = None if args.far else args.clearance_chords
    config = StandConfig(
        voltage_v=args.voltage,
        clearance_chords=clearance,
        wingbeats=args.wingbeats,
        wall_side=args.wall_side,
        wall_distance_m=args.wall_distance_m or 0.0,
        frequency_hz=args.frequency_hz,
    )
    result = stand(config, args.out, params, seed=args.seed, compare_clean=args.compare_clean)
    print(summary_text(result))
    print(f"wrote {args.out}/stand.csv, summary.json, stand_wingbeat.png, stand_spectrum.png")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from flapnav.params import load_params
    from flapnav.rundir import check_output_file
    from flapnav.sim.model import build_mjcf
    from flapnav.world import load_world

    params = load_params(args.params)
    world = load_world(args.world)
    out = check_output_file(args.out)
    xml = build_mjcf(params, world)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(xml)
    tmp.replace(out)
    print(f"wrote {args.out} ({world.name}, physics step {params.sim.physics_dt_s:g} s)")
    return 0


def _cmd_fly(args: argparse.Namespace) -> int:
    from flapnav.experiments.flight import FlightOptions, Status, fly
    from flapnav.flight.perception_params import load_perception
    from flapnav.params import load_params
    from flapnav.rundir import check_output_dir
    from flapnav.world import load_world

    params = load_params(args.params)
    perception = load_perception(args.perception)
    if args.world == "hover" or args.duration is not None:
        world = load_world("hover" if args.world == "hover" else args.world)
        hover = args.duration if args.duration is not None else 20.0
    else:
        world = load_world(args.world)
        hover = None
    out = args.out or Path("runs") / f"{world.name}-seed{args.seed}"
    check_output_dir(out, "flights" if args.flights > 1 else "flight")
    options = FlightOptions(
        seed=args.seed,
        hover_s=hover,
        randomize=args.randomize,
        sense=not args.no_sensing,
        progress=sys.stderr.isatty(),
        perception=perception,
    )
    if args.flights > 1:
        from flapnav.experiments.flight import fly_many

        results = fly_many(world, out, args.flights, options, params)
        statuses = ", ".join(r.status.value for r in results)
        print(f"{world.name}: {args.flights} flights ({statuses}); merged map in {out}")
        for k, r in enumerate(results):
            strikes = r.metrics.get("collisions_detected")
            print(f"  flight {k}: {r.metrics['flight_time_s']:.1f} s, {strikes} strikes")
        done = all(r.status == Status.REACHED_GOAL for r in results)
        return 0 if done else EXIT_FLIGHT_FAILED
    result = fly(world, out, options, params)
    m = result.metrics
    print(
        f"{world.name}: {m['status']} after {m['flight_time_s']:.1f} s "
        f"({m['real_time_factor']:.1f}x real time); run folder {out}"
    )
    if result.status == Status.INTERRUPTED:
        return EXIT_FLIGHT_FAILED
    if args.video:
        from flapnav.experiments.video import render_video

        video = render_video(out, None, progress=True)
        print(
            f"wrote {video.path}: {video.frames} frames, {video.width}x{video.height} "
            f"({video.backend})"
        )
    return 0 if result.status == Status.REACHED_GOAL else EXIT_FLIGHT_FAILED


def _cmd_bench(args: argparse.Namespace) -> int:
    from flapnav.experiments.bench import LONG_SWEEP_WORLD, run_bench, run_sweep_throughput
    from flapnav.params import load_params

    params = load_params(args.params)
    result = run_bench(args.world, args.seconds, args.repeats, params, seed=args.seed)
    report = result.as_dict()
    if args.sweep_trials != 0:
        common = {
            "trials": args.sweep_trials or None,
            "seed": args.seed,
            "workers": args.sweep_workers,
            "params": params,
            "repeats": args.sweep_repeats,
        }
        short = run_sweep_throughput(args.world, hover_s=2.0, **common)
        long = run_sweep_throughput(LONG_SWEEP_WORLD, hover_s=None, **common)
        report |= short.as_dict("sweep_") | long.as_dict("sweep_long_")
    print(json.dumps(report, indent=2))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="flapnav", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"flapnav {flapnav.__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    from flapnav.sim.rig import WALL_SIDES

    p = sub.add_parser("stand", help="the robot on the force/torque test stand")
    p.add_argument(
        "--clearance-chords",
        type=in_range(float, 0.0, 100.0, "mean chords"),
        default=3.3,
        help="stroke plane above the ground, in mean chords",
    )
    p.add_argument("--far", action="store_true", help="no ground at all (far field)")
    p.add_argument(
        "--voltage",
        type=drive_voltage_v,
        default=12.0,
        help="drive amplitude, V",
    )
    p.add_argument(
        "--wingbeats", type=in_range(int, 1, 100_000), default=60, help="wingbeats to record"
    )
    p.add_argument(
        "--frequency-hz",
        type=in_range(float, 0.0, 200.0, "Hz"),
        default=None,
        help="flapping frequency, Hz (default: the robot's nominal)",
    )
    p.add_argument("--wall-side", choices=WALL_SIDES, default=None, help="put a wall on this side")
    p.add_argument(
        "--wall-distance-m",
        type=in_range(float, 0.0, 1.0, "m"),
        default=None,
        help="distance from the stroke axis to the wall, m (with --wall-side)",
    )
    p.add_argument(
        "--compare-clean",
        action="store_true",
        help="also run it with the current's disturbances off and draw both spectra",
    )
    add_out_dir(p, "output folder: stand.csv, summary.json, stand_wingbeat.png, stand_spectrum.png")
    _add_params(p)
    p.set_defaults(run=_cmd_stand)

    p = sub.add_parser("export-mjcf", help="write the MuJoCo model a flight in WORLD uses")
    p.add_argument("world", help="built-in scenario name or world TOML path")
    p.add_argument("--out", type=Path, required=True, metavar="FILE", help="MJCF file to write")
    _add_params(p)
    p.set_defaults(run=_cmd_export)

    p = sub.add_parser("fly", help="fly a world and leave its run folder")
    p.add_argument("world", help="built-in scenario (hover, terrain, ...) or a world TOML path")
    p.add_argument(
        "--duration", type=duration_s, default=None, help="hover mission of S seconds at the start"
    )
    p.add_argument("--randomize", action="store_true", help="randomise the robot (masses, ...)")
    p.add_argument(
        "--flights",
        type=in_range(int, 0, 100),
        default=1,
        help="flights in one world (seeds N, N+1, ...), merged in one map",
    )
    p.add_argument(
        "--no-sensing",
        action="store_true",
        help="route following only: altitude from the start height, no wall avoidance",
    )
    add_out_dir(p, "run folder (default runs/NAME-seedN)", default=None, required=False)
    p.add_argument(
        "--video", action="store_true", help="render the flight to RUN_DIR/flight.mp4 afterwards"
    )
    add_perception_option(p)
    _add_params(p)
    p.set_defaults(run=_cmd_fly)

    p = sub.add_parser("bench", help="simulation cost against bare MuJoCo stepping")
    p.add_argument("--world", default="hover", help="built-in scenario or world TOML path")
    p.add_argument(
        "--seconds", type=in_range(float, 0.0, 600.0, "s"), default=30.0, help="simulated time, s"
    )
    p.add_argument(
        "--repeats", type=in_range(int, 0, 100), default=3, help="timed runs (the median counts)"
    )
    p.add_argument(
        "--sweep-trials",
        type=in_range(int, -1, 1000),
        default=None,
        help="trials of each sweep-throughput run (default 4 per worker; 0 skips them)",
    )
    p.add_argument(
        "--sweep-workers",
        type=positive(int),
        default=None,
        help="workers of the sweep-throughput runs, against one (default: all cores)",
    )
    p.add_argument(
        "--sweep-repeats",
        type=in_range(int, 0, 100),
        default=1,
        help="alternating runs of each sweep measurement (the median counts)",
    )
    _add_params(p)
    p.set_defaults(run=_cmd_bench)

    add_calibrate_parser(sub)
    add_sense_parser(sub)
    add_sweep_parser(sub)
    add_strikes_parser(sub)
    add_video_parser(sub)
    add_report_parser(sub)
    add_benchmark_parsers(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:  # argparse: --help (0) or a bad argument (2)
        return int(stop.code or 0)
    with StopSignals() as stop:
        try:
            code = args.run(args)
        except ConfigError as err:
            print(f"flapnav: error: {err}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except KeyboardInterrupt:
            stop.signum = stop.signum or signal.SIGINT
    if stop.signum is not None:
        print(f"flapnav: stopped by {signal.Signals(stop.signum).name}", file=sys.stderr)
        return exit_code(stop.signum)
    return code


if __name__ == "__main__":
    sys.exit(main())
