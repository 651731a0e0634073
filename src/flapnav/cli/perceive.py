"""``flapnav sense`` and ``flapnav strikes``: perception on recordings, the strike battery."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from flapnav.argtypes import positive, seed
from flapnav.benchmark.run import TEST_SPLIT_REMINDER, Split
from flapnav.experiments.sense import sense
from flapnav.experiments.strikes import MAX_PAYLOAD_G, run_battery
from flapnav.flight.calibration import GroundCalibration, WallBounds
from flapnav.flight.perception_params import load_perception
from flapnav.rundir import check_output_dir


def add_perception_option(parser: argparse.ArgumentParser) -> None:
    """``--perception FILE``: a TOML file overriding the perception parameters."""
    parser.add_argument(
        "--perception",
        type=Path,
        metavar="FILE",
        help="TOML file overriding perception parameters (tables mirror "
        "flapnav/flight/perception_params.py; a run folder's perception.toml is one)",
    )


def _cmd_sense(args: argparse.Namespace) -> int:
    params = load_perception(args.perception)
    check_output_dir(args.out, "sense")
    ground = GroundCalibration.load(args.ground_calibration) if args.ground_calibration else None
    bounds = WallBounds.load(args.wall_bounds) if args.wall_bounds else None
    result = sense(
        args.file, args.out, ground=ground, bounds=bounds, mounted=args.mounted, params=params
    )
    kinds: dict[str, int] = {}
    for event in result.events:
        kinds[event.kind.value] = kinds.get(event.kind.value, 0) + 1
    counts = ", ".join(f"{n} {k}" for k, n in sorted(kinds.items())) or "no events"
    print(
        f"{result.samples} samples at {result.rate_hz:.0f} Hz, {len(result.records)} wingbeats "
        f"({result.skipped_wingbeats} outside the calibrated range): {counts}"
    )
    print(f"wrote {', '.join(str(f) for f in result.files)}")
    return 0


def add_sense_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``flapnav sense FILE --out DIR``."""
    p = sub.add_parser("sense", help="perception on a recorded CSV or a flight's log.parquet")
    p.add_argument("file", type=Path, help="recorded CSV (see flapnav.recorded) or log.parquet")
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="DIR",
        help="output folder: events.json, perception.toml, figures",
    )
    p.add_argument(
        "--ground-calibration", type=Path, default=None, help="ground_calibration.json to use"
    )
    p.add_argument("--wall-bounds", type=Path, default=None, help="wall_bounds.json to use")
    p.add_argument(
        "--mounted",
        action="store_true",
        help="recorded on a test stand: strikes judged by the fitted strike classifier",
    )
    add_perception_option(p)
    p.set_defaults(run=_cmd_sense)


def _cmd_strikes(args: argparse.Namespace) -> int:
    check_output_dir(args.out, "strikes")
    if args.split == Split.TEST.value:
        print(TEST_SPLIT_REMINDER, file=sys.stderr)
    battery = run_battery(
        args.out,
        args.seeds,
        workers=args.workers,
        base_seed=args.seed,
        randomize=args.randomize,
        payloads_g=args.payload_g,
        split=args.split,
    )
    overall = battery.summary["overall"]
    print(
        f"strike battery: {overall['right']}/{overall['flights']} first strikes sensed from the "
        f"right direction ({overall['sensed']} sensed at all); {_by_touch(overall)}; "
        f"{args.out / 'summary.json'}"
    )
    if len(args.payload_g) > 1:
        for g, part in battery.summary["per_payload"].items():
            print(
                f"  {g} g payload (drive {part['drive_v']:.1f} V): {part['right']}/"
                f"{part['flights']} right, {part['sensed']} sensed; {_by_touch(part)}"
            )
    return 0


def _by_touch(rates: dict) -> str:
    """The benchmark's judgement of a battery's first strikes, with its interval."""
    interval = rates["right_by_touch_ci95"]
    ci = "" if interval is None else f" [{100 * interval[0]:.1f}, {100 * interval[1]:.1f}] %"
    return f"{rates['right_by_touch']}/{rates['judged_by_touch']} right by their touch{ci}"


def _payload(text: str) -> float:
    """A payload in grams: at least 0, at most 9 (more and hover nears the 18 V limit)."""
    try:
        grams = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0.0 <= grams <= MAX_PAYLOAD_G:
        raise argparse.ArgumentTypeError(f"must lie in [0, {MAX_PAYLOAD_G:g}] g, not {text}")
    return grams


def add_strikes_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``flapnav strikes --seeds N --out DIR [--workers K] [--randomize]``."""
    p = sub.add_parser("strikes", help="free-flight strike battery: walls from six directions")
    p.add_argument(
        "--out", type=Path, required=True, metavar="DIR", help="output folder of the battery"
    )
    p.add_argument("--seeds", type=positive(int), default=5, help="flights per direction")
    p.add_argument(
        "--workers", type=positive(int), default=None, help="processes (default: all cores)"
    )
    p.add_argument("--seed", type=seed, default=0, help="base seed of the flights (default 0)")
    p.add_argument("--randomize", action="store_true", help="domain-randomised robots")
    p.add_argument(
        "--split",
        choices=[s.value for s in Split],
        default=None,
        help="draw the flights from the benchmark's dev or test seeds (--seed counts into it)",
    )
    p.add_argument(
        "--payload-g",
        type=_payload,
        nargs="+",
        default=[0.0],
        help="grams carried in the torso, one battery each (default 0; 4 g: about 11 V)",
    )
    p.set_defaults(run=_cmd_strikes)
