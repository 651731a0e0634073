"""``flapnav worlds generate`` and ``flapnav benchmark``: the benchmark's commands.

Bad input (an unknown kind, a per-kind count out of range, an output path that cannot be
written, both or neither of --kinds and --suite) ends with one line on stderr naming the
input and the reason, exit status 2, and nothing written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from flapnav.argtypes import in_range, positive, seed
from flapnav.benchmark.generate import WorldKind, generate_world
from flapnav.benchmark.run import (
    PAPER_SUITE,
    SPLIT_SIZE,
    SUMMARY_FILE,
    TEST_SPLIT_REMINDER,
    Split,
    benchmark,
)
from flapnav.config import ConfigError
from flapnav.experiments.sweep import BACKENDS, RayUnavailableError
from flapnav.rundir import check_output_file


def kind_list(text: str) -> list[WorldKind]:
    """An argparse type: comma-separated world kinds (``terrain,wall``), each known, none
    twice."""
    names = [name.strip() for name in text.split(",")]
    known = ", ".join(k.value for k in WorldKind)
    kinds = []
    for name in names:
        if name not in {k.value for k in WorldKind}:
            raise argparse.ArgumentTypeError(f"unknown kind {name!r} (kinds: {known})")
        if WorldKind(name) in kinds:
            raise argparse.ArgumentTypeError(f"kind {name!r} named twice")
        kinds.append(WorldKind(name))
    return kinds


def _cmd_generate(args: argparse.Namespace) -> int:
    out = check_output_file(args.out)
    figure = check_output_file(args.figure, what="--figure") if args.figure else None
    world = generate_world(args.kind, args.seed)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(world.source_text, encoding="utf-8")
    tmp.replace(out)
    message = f"wrote {out} ({world.name}: {world.description}"
    if figure is not None:
        from flapnav.benchmark.figures import world_figure

        world_figure(world, figure)
        message += f"; figure {figure}"
    print(message + ")")
    return 0


def _cmd_benchmark(args: argparse.Namespace) -> int:
    if (args.kinds is None) == (args.suite is None):
        raise ConfigError("command line", "--kinds", "give either --kinds or --suite paper")
    if args.split == Split.TEST.value:
        print(TEST_SPLIT_REMINDER, file=sys.stderr)
    try:
        result = benchmark(
            args.kinds or [],
            args.per_kind,
            args.split,
            args.out,
            suite=args.suite,
            randomize=args.randomize,
            workers=args.workers,
            backend=args.backend,
            figures=not args.no_figures,
        )
    except RayUnavailableError as err:
        print(f"flapnav: error: {err}", file=sys.stderr)
        return 2
    s = result.summary
    low, high = s["success_ci95"]
    print(
        f"benchmark {args.split}: {s['flights']} flights ({result.ran} flown, "
        f"{s['resumed']} resumed) in {result.wall_time_s:.0f} s: success "
        f"{100 * s['success_rate']:.0f} % [{100 * low:.0f}, {100 * high:.0f}], crashes "
        f"{100 * s['crash_rate']:.0f} %; summary {result.out_dir / SUMMARY_FILE}"
    )
    return 0


def add_benchmark_parsers(sub: argparse._SubParsersAction) -> None:
    """Register ``flapnav worlds generate KIND --seed N --out FILE.toml`` and
    ``flapnav benchmark --kinds K1,K2 --per-kind N --split dev|test ... --out DIR``."""
    worlds = sub.add_parser("worlds", help="generated benchmark worlds")
    actions = worlds.add_subparsers(dest="worlds_command", required=True, parser_class=type(worlds))
    p = actions.add_parser("generate", help="write one generated world file")
    p.add_argument("kind", choices=[k.value for k in WorldKind], help="the kind of world")
    p.add_argument("--seed", type=seed, required=True, help="the world's seed")
    p.add_argument("--out", type=Path, required=True, help="the world file to write (TOML)")
    p.add_argument("--figure", type=Path, default=None, help="also a top and side view (PNG)")
    p.set_defaults(run=_cmd_generate)

    p = sub.add_parser("benchmark", help="fly and score a split of generated worlds")
    p.add_argument("--kinds", type=kind_list, default=None, help="comma-separated world kinds")
    p.add_argument(
        "--suite", choices=[PAPER_SUITE], default=None, help="the paper's three built-in worlds"
    )
    p.add_argument(
        "--per-kind",
        type=in_range(int, 0, SPLIT_SIZE),
        required=True,
        help="worlds per kind (paper suite: flights per world)",
    )
    p.add_argument(
        "--split",
        choices=[s.value for s in Split],
        required=True,
        help="dev (to choose on) or test (to report)",
    )
    p.add_argument("--randomize", action="store_true", help="randomise the robot per flight")
    p.add_argument(
        "--workers", type=positive(int), default=None, help="processes (default: all cores)"
    )
    p.add_argument(
        "--backend", choices=BACKENDS, default="local", help="local process pool, or a Ray cluster"
    )
    p.add_argument("--no-figures", action="store_true", help="no per-flight figures")
    p.add_argument("--out", type=Path, required=True, help="benchmark folder (resumed if present)")
    p.set_defaults(run=_cmd_benchmark)
