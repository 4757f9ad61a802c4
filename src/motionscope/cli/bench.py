"""``motionscope bench``: speed of a profile next to a reference measured in the same run.

``motionscope bench --data ROOT [--profile P]`` times a profile over a dataset (DIS ULTRAFAST as the
reference); ``motionscope bench thesis --data ROOT`` reproduces the thesis's comparison tables 3-1 to 3-3.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import cv2

from ..bench.speed import bench_profile, format_report
from ..errors import OptionError
from .common import add_pipeline_options, given_pipeline_options, settings_from_args


def default_data_root() -> Path:
    env = os.environ.get("MOTIONSCOPE_DATA")
    return Path(env) / "davis2016-train" if env else Path("../shared/data/davis2016-train")


def register(sub) -> None:
    p = sub.add_parser(
        "bench",
        help="time a profile against OpenCV DIS flow, or reproduce the thesis tables",
        description=__doc__.replace("``", "'"),  # reST literals read as plain quotes in a terminal
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "what",
        nargs="?",
        default="profile",
        choices=["profile", "thesis"],
        help="'profile' (default): time a profile; 'thesis': the thesis's Tables 3-1..3-3",
    )
    p.add_argument(
        "--data",
        type=Path,
        default=None,
        help="dataset root (default $MOTIONSCOPE_DATA/davis2016-train, else "
        "../shared/data/davis2016-train from the current folder)",
    )
    p.add_argument("--sequences", help="profile: comma-separated sequence names (default all)")
    p.add_argument("--max-frames", type=int, help="frames per sequence (default all)")
    p.add_argument("--pairs", type=int, default=10, help="thesis tables: frame pairs to use (default 10)")
    p.add_argument(
        "--heavy-pairs",
        type=int,
        default=2,
        help="thesis tables: pairs for the slow full-search flow methods of Table 3-3 (default 2)",
    )
    p.add_argument(
        "--speed",
        action="store_true",
        help="with 'thesis': also time the whole thesis profile per 640x360 pair (window and full search)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_pipeline_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    root = args.data or default_data_root()
    if args.max_frames is not None and args.max_frames < 3:
        raise OptionError("--max-frames must be >= 3")
    if args.what == "thesis" and args.sequences:
        raise OptionError("--sequences chooses the profile bench's sequences; 'thesis' uses --pairs")
    ignored = given_pipeline_options(args) + (["--max-frames"] if args.max_frames is not None else [])
    if args.what == "thesis" and ignored:
        # the tables run the thesis's stages with its own settings, on --pairs frame pairs
        raise OptionError(
            f"{', '.join(ignored)}: options of the profile bench; 'bench thesis' takes --pairs, --heavy-pairs, --speed"
        )
    if args.what != "thesis" and args.speed:
        raise OptionError("--speed times the thesis profile: use it with 'bench thesis'")
    if args.what == "thesis":
        from ..bench.thesis_tables import (
            check_speed_sequences,
            format_speed,
            format_tables,
            thesis_profile_speed,
            thesis_tables,
        )

        if args.pairs < 1 or args.heavy_pairs < 1:
            raise OptionError("--pairs and --heavy-pairs must be >= 1")
        cv2.setNumThreads(1)
        if args.speed:
            check_speed_sequences(root)
        tables = thesis_tables(root, pairs=args.pairs, heavy_pairs=min(args.heavy_pairs, args.pairs))
        speed = thesis_profile_speed(root) if args.speed else None
        if args.json:
            print(json.dumps({"tables": tables, "speed": speed}, indent=2))
        else:
            print(format_tables(tables))
            if speed is not None:
                print()
                print(format_speed(speed))
        return 0
    settings = settings_from_args(args)
    seqs = [s.strip() for s in args.sequences.split(",") if s.strip()] if args.sequences is not None else None
    if seqs == []:  # (',' ran every sequence)
        raise OptionError(f"--sequences: no sequence name in {args.sequences!r}")
    report = bench_profile(root, settings, sequences=seqs, max_frames=args.max_frames)
    print(json.dumps(report, indent=2) if args.json else format_report(report))
    return 0
