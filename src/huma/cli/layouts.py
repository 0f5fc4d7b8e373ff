"""``huma layouts``: generate procedural layouts, print their sizes and draw a gallery."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from huma.errors import InputError
from huma.sim.procgen import generate_layout, plot_gallery, resolve_kind


def cmd_layouts(args: argparse.Namespace) -> int:
    try:
        for seed in args.seeds:  # a bad kind fails before anything is printed
            resolve_kind(seed, args.kind)
        layouts = []
        print(f"{'kind':<12}{'seed':>6}{'area m2':>9}{'rooms':>7}{'doors':>7}{'boxes':>7}{'ms':>8}")
        for seed in args.seeds:
            start = time.perf_counter()
            layout = generate_layout(seed, args.kind)
            ms = (time.perf_counter() - start) * 1e3
            layouts.append(layout)
            print(f"{layout.kind:<12}{seed:>6}{layout.area:>9.1f}{len(layout.rooms):>7}{len(layout.doors):>7}{len(layout.boxes):>7}{ms:>8.1f}")
        if args.out is not None:
            plot_gallery(layouts, args.out)
            print(f"wrote {args.out}")
    except (InputError, OSError) as error:
        print(f"huma layouts: {error}", file=sys.stderr)
        return 2
    return 0


def _seed(text: str) -> int:
    if not text.isdigit():
        raise argparse.ArgumentTypeError(f"a seed is an integer >= 0, got {text!r}")
    return int(text)


def _add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--kind", default="mixed", help="home, office, open_office or mixed (default: mixed)")
    parser.add_argument("--seeds", type=_seed, nargs="+", default=[0, 1, 2, 3, 5, 9], help="layout seeds")
    parser.add_argument("--out", type=Path, default=None, help="write a PNG gallery of the layouts here")
    parser.set_defaults(func=cmd_layouts)


def register(subparsers) -> None:
    """Add ``huma layouts``: generate procedural layouts, print their sizes, draw a gallery."""
    _add_arguments(subparsers.add_parser("layouts", help="generate procedural indoor layouts and draw a gallery"))
