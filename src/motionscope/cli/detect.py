"""``motionscope detect INPUT --out DIR``: find moving objects and write result files."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..errors import OptionError, write_stderr
from ..pipeline import OutputOptions, detect_to_folder
from .common import (
    add_frame_range_options,
    add_partial_images_option,
    add_pipeline_options,
    output_path,
    settings_from_args,
)


def register(sub) -> None:
    p = sub.add_parser(
        "detect",
        help="detect moving objects in a video, image folder, glob, camera or stream",
        description="Detect moving objects and write DIR/detections.jsonl and DIR/summary.json.",
    )
    p.add_argument("input", nargs="?", help="video file, image folder, glob pattern, camera:N or stream URL")
    p.add_argument("--camera", type=int, metavar="N", help="read from camera number N instead of INPUT")
    p.add_argument("--out", required=True, type=output_path, metavar="DIR", help="output folder")
    add_frame_range_options(p)
    add_partial_images_option(p)
    add_pipeline_options(p)
    o = p.add_argument_group("outputs")
    o.add_argument("--masks", action="store_true", help="write DIR/masks/<frame>.png (255 = moving)")
    o.add_argument("--video", action="store_true", help="write DIR/annotated.mp4")
    o.add_argument(
        "--figures", type=output_path, metavar="FIGDIR", help="write the method's figure panels per frame"
    )
    o.add_argument("--scene-maps", action="store_true", help="write DIR/scene/<frame>.png scene-part maps")
    q = o.add_mutually_exclusive_group()
    q.add_argument("--quiet", action="store_true", help="no progress output")
    q.add_argument(
        "--json-progress",
        action="store_true",
        help="progress, warnings and the closing error or interrupt as JSON lines on stderr",
    )
    p.set_defaults(func=run)


def closing_line(summary: dict, out: Path) -> str:
    """The line ``detect`` ends with: where the results are, and both speeds, each saying what it counts.

    The wall-clock rate is what the progress bar showed (everything, decoding and writing included); the
    processing rate is ``summary.json``'s ``fps`` (1000 / median ms of one frame's processing).
    """
    text = f"{summary['frames']} frames -> {out}/detections.jsonl, {out}/summary.json"
    if summary["frames"] and summary.get("wall_s"):
        text += f"; {summary['frames'] / summary['wall_s']:.1f} frames/s wall clock (all included)"
    if summary["median_ms_per_frame"]:
        text += (
            f"; processing {summary['median_ms_per_frame']:.1f} ms/frame median = {summary['fps']:.1f} fps "
            "(decoding and writing excluded)"
        )
    return text


def run(args: argparse.Namespace) -> int:
    if args.camera is not None and args.input:
        raise OptionError("give INPUT or --camera, not both")
    if args.camera is None and not args.input:
        raise OptionError("missing INPUT (a video, folder, glob, camera:N or URL)")
    spec = f"camera:{args.camera}" if args.camera is not None else args.input
    settings = settings_from_args(args)
    outputs = OutputOptions(
        masks=args.masks,
        video=args.video,
        figures_dir=args.figures,
        scene_maps=args.scene_maps,
        progress="quiet" if args.quiet else "json" if args.json_progress else "bar",
    )
    summary = detect_to_folder(
        spec,
        args.out,
        settings,
        outputs,
        start=args.start,
        end=args.end,
        step=args.step,
        partial_images=args.partial_images,
    )
    if not args.quiet and not args.json_progress:
        write_stderr(closing_line(summary, args.out) + "\n")
    elif args.json_progress:
        event = {"event": "summary", **{k: summary[k] for k in ("frames", "median_ms_per_frame", "fps")}}
        write_stderr(json.dumps(event) + "\n")
    return 0
