"""``motionscope batch INPUTS... --out DIR``: detect on many inputs in parallel, resumably."""

from __future__ import annotations

import argparse

from ..errors import write_stderr
from ..pipeline import OutputOptions
from .common import add_frame_range_options, add_pipeline_options, output_path, settings_from_args


def register(sub) -> None:
    p = sub.add_parser(
        "batch",
        help="run detect on many inputs in parallel (process pool or Ray), resumable",
        description=(
            "Run 'motionscope detect' on every input, one results folder DIR/<input-stem>/ each, and keep "
            "DIR/manifest.json (status, frames, error per input) up to date. Inputs already done in DIR "
            "are skipped, unfinished ones are redone; a done input made with other settings (profile, "
            "--set, frame range, ...) is an error, not mixed in. See docs/batch.md."
        ),
    )
    p.add_argument(
        "inputs",
        nargs="+",
        metavar="INPUT",
        help="video files, image folders or glob patterns (a quoted pattern of videos or folders is "
        "one input per match; one of image files is one image sequence)",
    )
    p.add_argument("--out", required=True, type=output_path, metavar="DIR", help="batch output folder")
    p.add_argument("--workers", type=int, default=1, metavar="N", help="parallel workers (default 1)")
    p.add_argument("--engine", choices=["local", "ray"], default="local", help="process pool or Ray tasks")
    p.add_argument("--address", metavar="ADDR", help="Ray cluster address (default: start Ray here)")
    p.add_argument(
        "--max-retries", type=int, default=2, metavar="N", help="retries after a worker dies (default 2)"
    )
    add_frame_range_options(p, "frame range (every input)")
    add_pipeline_options(p)
    o = p.add_argument_group("outputs (per input)")
    o.add_argument("--masks", action="store_true", help="write <stem>/masks/<frame>.png")
    o.add_argument("--video", action="store_true", help="write <stem>/annotated.mp4")
    o.add_argument("--scene-maps", action="store_true", help="write <stem>/scene/<frame>.png")
    o.add_argument(
        "--quiet",
        action="store_true",
        help="no line per finished input, and no closing line unless an input failed",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..batch import BatchItem, BatchOptions, expand_inputs, run_batch

    options = BatchOptions(
        settings=settings_from_args(args),
        outputs=OutputOptions(
            masks=args.masks, video=args.video, scene_maps=args.scene_maps, progress="quiet"
        ),
        start=args.start,
        end=args.end,
        step=args.step,
    )
    finished = 0

    def report(item: BatchItem) -> None:
        nonlocal finished
        finished += 1
        if args.quiet:
            return
        what = f"{item.frames} frames" + (f", {item.fps:.1f} fps" if item.fps else "")
        if item.status != "done":
            what = f"{item.status}: {item.error or 'no error message'}"
        write_stderr(f"[{finished}] {item.folder}: {what}\n")

    result = run_batch(
        expand_inputs(args.inputs),
        args.out,
        options,
        workers=args.workers,
        engine=args.engine,
        address=args.address,
        max_retries=args.max_retries,
        on_done=report,
    )
    skipped = sum(1 for i in result.items if i.skipped)
    rate = result.throughput()
    if not args.quiet or result.failed:  # (a failure is never silent: exit 1 alone says nothing)
        line = f"{len(result.processed)} done, {skipped} already done, {len(result.failed)} failed"
        if rate["videos_per_min"]:
            line += f" ({rate['videos_per_min']:.1f} videos/min, {rate['frames_per_s']:.1f} frames/s)"
        write_stderr(f"{line} -> {args.out}/manifest.json\n")
    return 1 if result.failed else 0
