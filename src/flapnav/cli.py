"""The ``flapnav`` command line.

Bad input (world or parameter files, CLI arguments) ends with one line on stderr naming the
file, the key and the reason, exit status 2, and nothing written.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from flapnav.argtypes import positive
from flapnav.config import ConfigError

EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def _add_params(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--params", type=Path, help="TOML file overriding robot parameters (see params.py)"
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")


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
    result = stand(config, args.out, params, seed=args.seed)
    print(summary_text(result))
    print(f"wrote {args.out}/stand.csv, summary.json, stand_wingbeat.png")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from flapnav.params import load_params
    from flapnav.sim.model import build_mjcf
    from flapnav.world import load_world

    params = load_params(args.params)
    world = load_world(args.world)
    xml = build_mjcf(params, world)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(args.out.name + ".tmp")
    tmp.write_text(xml)
    tmp.replace(args.out)
    print(f"wrote {args.out} ({world.name}, physics step {params.sim.physics_dt_s:g} s)")
    return 0


def _cmd_fly(args: argparse.Namespace) -> int:
    from flapnav.experiments.flight import FlightOptions, fly
    from flapnav.params import load_params
    from flapnav.world import load_world

    params = load_params(args.params)
    if args.world == "hover" or args.duration is not None:
        world = load_world("hover" if args.world == "hover" else args.world)
        hover = args.duration if args.duration is not None else 20.0
    else:
        world = load_world(args.world)
        hover = None
    out = args.out or Path("runs") / f"{world.name}-seed{args.seed}"
    options = FlightOptions(
        seed=args.seed, hover_s=hover, randomize=args.randomize, sense=not args.no_sensing
    )
    if args.flights > 1:
        from flapnav.experiments.flight import fly_many

        results = fly_many(world, out, args.flights, options, params)
        statuses = ", ".join(r.status.value for r in results)
        print(f"{world.name}: {args.flights} flights ({statuses}); merged map in {out}")
        return 0
    result = fly(world, out, options, params)
    m = result.metrics
    print(
        f"{world.name}: {m['status']} after {m['flight_time_s']:.1f} s "
        f"({m['real_time_factor']:.1f}x real time); run folder {out}"
    )
    if args.video:
        from flapnav.experiments.video import render_video

        video = render_video(out, None, progress=True)
        print(
            f"wrote {video.path}: {video.frames} frames, {video.width}x{video.height} "
            f"({video.backend})"
        )
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from flapnav.experiments.bench import run_bench, run_sweep_throughput
    from flapnav.params import load_params

    params = load_params(args.params)
    result = run_bench(args.world, args.seconds, args.repeats, params, seed=args.seed)
    report = result.as_dict()
    if args.sweep_trials != 0:
        sweep = run_sweep_throughput(args.world, args.sweep_trials or None, seed=args.seed)
        report |= sweep.as_dict()
    print(json.dumps(report, indent=2))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="flapnav", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    from flapnav.sim.rig import WALL_SIDES

    p = sub.add_parser("stand", help="the robot on the force/torque test stand")
    p.add_argument("--clearance-chords", type=positive(float), default=3.3)
    p.add_argument("--far", action="store_true", help="no ground at all (far field)")
    p.add_argument("--voltage", type=positive(float), default=12.0, help="drive amplitude, V")
    p.add_argument("--wingbeats", type=positive(int), default=60)
    p.add_argument("--frequency-hz", type=positive(float), default=None)
    p.add_argument("--wall-side", choices=WALL_SIDES, default=None)
    p.add_argument("--wall-distance-m", type=positive(float), default=None)
    p.add_argument("--out", type=Path, required=True)
    _add_params(p)
    p.set_defaults(run=_cmd_stand)

    p = sub.add_parser("export-mjcf", help="write the MuJoCo model a flight in WORLD uses")
    p.add_argument("world", help="built-in scenario name or world TOML path")
    p.add_argument("--out", type=Path, required=True)
    _add_params(p)
    p.set_defaults(run=_cmd_export)

    p = sub.add_parser("fly", help="fly a world and leave its run folder")
    p.add_argument("world", help="built-in scenario (hover, terrain, ...) or a world TOML path")
    p.add_argument("--duration", type=positive(float), default=None, help="hover for S seconds")
    p.add_argument("--randomize", action="store_true", help="randomise the robot (masses, ...)")
    p.add_argument("--flights", type=positive(int), default=1, help="flights merged in one map")
    p.add_argument(
        "--no-sensing",
        action="store_true",
        help="route following only: altitude from the start height, no wall avoidance",
    )
    p.add_argument("--out", type=Path, default=None, help="run folder (default runs/NAME-seedN)")
    p.add_argument(
        "--video", action="store_true", help="render the flight to RUN_DIR/flight.mp4 afterwards"
    )
    _add_params(p)
    p.set_defaults(run=_cmd_fly)

    p = sub.add_parser("bench", help="simulation cost against bare MuJoCo stepping")
    p.add_argument("--world", default="hover")
    p.add_argument("--seconds", type=positive(float), default=10.0, help="simulated time")
    p.add_argument("--repeats", type=positive(int), default=3)
    p.add_argument(
        "--sweep-trials",
        type=int,
        default=None,
        help="trials of the sweep-throughput run (default 4 per core; 0 skips it)",
    )
    _add_params(p)
    p.set_defaults(run=_cmd_bench)

    from flapnav.experiments.calibration import add_calibrate_parser
    from flapnav.experiments.sense import add_sense_parser

    add_calibrate_parser(sub)
    add_sense_parser(sub)

    from flapnav.experiments.report import add_report_parser
    from flapnav.experiments.strikes import add_strikes_parser
    from flapnav.experiments.sweep import add_sweep_parser
    from flapnav.experiments.video import add_video_parser

    add_sweep_parser(sub)
    add_strikes_parser(sub)
    add_video_parser(sub)
    add_report_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:  # argparse: --help (0) or a bad argument (2)
        return int(stop.code or 0)
    try:
        return args.run(args)
    except ConfigError as err:
        print(f"flapnav: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("flapnav: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
