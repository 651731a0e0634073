"""``flapnav sweep``, ``flapnav video`` and ``flapnav report``: many flights, replays, pages."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from flapnav.argtypes import duration_s, in_range, positive, seed
from flapnav.config import ConfigError
from flapnav.experiments.report import report
from flapnav.experiments.sweep import BACKENDS, SUMMARY_FILE, RayUnavailableError, sweep
from flapnav.experiments.video import MIN_SIZE_PX, render_video
from flapnav.params import load_params
from flapnav.rundir import check_output_file


def _cmd_sweep(args: argparse.Namespace) -> int:
    params = load_params(args.params) if args.params else None
    hover = args.duration
    if args.world == "hover" and hover is None:
        hover = 20.0  # as `flapnav fly hover`
    try:
        result = sweep(
            args.world,
            args.trials,
            args.workers,
            args.backend,
            args.out,
            args.seed,
            not args.no_sensing,
            hover_s=hover,
            time_limit_s=args.time_limit_s,
            figures=not args.no_figures,
            params=params,
        )
    except RayUnavailableError as err:
        print(f"flapnav: error: {err}", file=sys.stderr)
        return 2
    s = result.summary
    counts = ", ".join(f"{n} {status}" for status, n in s["status_counts"].items())
    print(
        f"{result.world}: {s['trials']} trials ({s['ran']} run, {s['resumed']} resumed) in "
        f"{result.wall_time_s:.1f} s: success {100 * s['success_rate']:.0f} % ({counts}); "
        f"summary {result.out_dir / SUMMARY_FILE}"
    )
    return 0


def add_sweep_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``flapnav sweep WORLD --trials N --workers K [--backend local|ray] --out DIR``."""

    p = sub.add_parser("sweep", help="Monte Carlo flights of a world (domain randomisation)")
    p.add_argument("world", help="built-in scenario (hover, corridor, ...) or a world TOML path")
    p.add_argument("--trials", type=in_range(int, 0, 100_000), required=True, help="flights")
    p.add_argument(
        "--workers", type=positive(int), default=None, help="processes (default: all cores)"
    )
    p.add_argument(
        "--backend", choices=BACKENDS, default="local", help="local process pool, or a Ray cluster"
    )
    p.add_argument("--out", type=Path, required=True, help="sweep folder (resumed if present)")
    p.add_argument("--seed", type=seed, default=0, help="base seed of the trials (default 0)")
    p.add_argument(
        "--duration", type=duration_s, default=None, help="hover mission of S seconds instead"
    )
    p.add_argument(
        "--time-limit-s",
        type=duration_s,
        default=None,
        help="each flight's time limit, s (default: the world's)",
    )
    p.add_argument("--no-sensing", action="store_true", help="fly without wing-loading sensing")
    p.add_argument("--no-figures", action="store_true", help="no per-trial figures")
    p.add_argument("--params", type=Path, help="TOML file overriding robot parameters")
    p.set_defaults(run=_cmd_sweep)


def _cmd_video(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.fps) and args.fps > 0.0):
        raise ConfigError("command line", "--fps", f"must be a positive frame rate, not {args.fps}")
    for name, value in (("--width", args.width), ("--height", args.height)):
        if value < MIN_SIZE_PX:
            raise ConfigError("command line", name, f"must be at least {MIN_SIZE_PX} pixels")
    check_output_file(args.out or args.run_dir / "flight.mp4")
    result = render_video(args.run_dir, args.out, args.fps, args.width, args.height, progress=True)
    print(
        f"wrote {result.path}: {result.frames} frames at {result.fps:g} fps, "
        f"{result.width}x{result.height}, {result.render_ms_per_frame:.1f} ms/frame to render "
        f"({result.backend})"
    )
    return 0


def add_video_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``flapnav video RUN_DIR [--out FILE]``."""
    p = sub.add_parser("video", help="render a run folder's flight to an MP4 replay")
    p.add_argument("run_dir", type=Path, help="run folder (log.parquet, world.toml, map.json)")
    p.add_argument("--out", type=Path, default=None, help="MP4 file (default RUN_DIR/flight.mp4)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second")
    p.add_argument("--width", type=int, default=640, help="frame width, px")
    p.add_argument("--height", type=int, default=480, help="frame height, px")
    p.set_defaults(run=_cmd_video)


def _cmd_report(args: argparse.Namespace) -> int:
    path = report(args.run_dir)
    print(f"wrote {path}")
    return 0


def add_report_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``flapnav report RUN_DIR``."""
    p = sub.add_parser("report", help="one self-contained HTML page of a run or sweep folder")
    p.add_argument("run_dir", type=Path, help="run folder (metrics.json) or sweep folder")
    p.set_defaults(run=_cmd_report)
