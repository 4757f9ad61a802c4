"""``motionscope demo``: make a synthetic panning-camera clip, run ``detect`` on it, and score it."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from ..boxes import pairwise_iou
from ..engine import EngineSettings
from ..errors import OptionError, OutputError
from ..jsonio import read_run_summary
from ..outputs.writers import ensure_dir
from ..pipeline import OutputOptions, detect_to_folder, run_lock
from ..results import read_jsonl
from ..synthetic import MOTIONS, SyntheticObject, make_sequence, write_video
from .common import output_path


def register(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="run detect on a synthetic moving-camera clip made on the spot",
        description="Write DIR/demo.avi (a synthetic clip with two moving objects and a moving "
        "camera), run detect on it into DIR/results and compare with the known truth.",
    )
    p.add_argument(
        "--out",
        type=output_path,
        default=Path("motionscope-demo"),
        help="output folder (default ./motionscope-demo)",
    )
    p.add_argument("--motion", choices=MOTIONS, default="pan", help="camera motion of the clip (default pan)")
    p.add_argument("--frames", type=int, default=40, help="clip length, 3 to 600 (default 40)")
    p.add_argument("--profile", default="default", help="profile to run (default: default)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


#: Longest demo clip (24 s at 25 fps, about 230 MB of frames and masks while it is made).
MAX_DEMO_FRAMES = 600


def demo_objects(width: int, height: int) -> list[SyntheticObject]:
    """Two objects that move against the panning background (one moving with it would be invisible)."""
    return [
        SyntheticObject(
            centre=(width * 0.2, height * 0.62), size=(width * 0.10, height * 0.28), velocity=(4.0, 0.0)
        ),
        SyntheticObject(
            centre=(width * 0.6, height * 0.3),
            size=(width * 0.16, height * 0.12),
            velocity=(2.0, 0.8),
            shape="rect",
        ),
    ]


def run(args: argparse.Namespace) -> int:
    if args.frames < 3:
        raise OptionError(
            f"--frames must be >= 3 (a clip the tracker can confirm objects in), got {args.frames}"
        )
    if args.frames > MAX_DEMO_FRAMES:
        # The clip is made in memory before it is written: 10^8 frames grew past 2.4 GB in 45 s.
        raise OptionError(
            f"--frames must be at most {MAX_DEMO_FRAMES} (the clip is made in memory first), got {args.frames}"
        )
    out = ensure_dir(args.out)
    # Held while the clip is written and read: a second demo into this folder rewrote demo.avi
    # under the first one (which then read half a clip).
    with run_lock(out, f"another demo is running in {out}: wait for it to end, or give another --out"):
        clip = out / "demo.avi"
        earlier = read_run_summary(out / "results") or {}
        recorded = earlier.get("input_path")  # absolute (``input`` is as typed, from another folder)
        ours = (isinstance(recorded, str) and os.path.realpath(recorded) == os.path.realpath(clip)) or (
            not earlier and (out / "results" / "detections.jsonl").is_file()  # a demo stopped mid-run
        )
        if clip.exists() and not ours:
            # (a file of that name no demo wrote was overwritten without a word)
            raise OutputError(
                f"{clip} is in the way: it is no earlier demo's clip; move it or choose another --out"
            )
        width, height = 480, 270
        seq = make_sequence(
            args.frames,
            size=(width, height),
            motion=args.motion,
            objects=demo_objects(width, height),
            seed=7,
        )
        write_video(str(clip), seq.frames)
        summary = detect_to_folder(
            str(clip),
            out / "results",
            EngineSettings(profile=args.profile),
            OutputOptions(masks=True, video=True, progress="quiet" if args.quiet else "bar"),
        )
    results = read_jsonl(out / "results" / "detections.jsonl")
    ious = []
    for res in results[2:]:
        for gt in seq.boxes[res.frame_index]:
            best = float(pairwise_iou([gt], [d.box for d in res.detections]).max(initial=0.0))
            ious.append(best)
    mean_iou = float(np.mean(ious)) if ious else 0.0
    found = float(np.mean([v >= 0.5 for v in ious])) if ious else 0.0
    print(
        f"demo: {summary['frames']} frames, {summary['median_ms_per_frame']} ms/frame median; "
        f"objects found (IoU>=0.5) in {found:.0%} of cases, mean best IoU {mean_iou:.2f}",
        file=sys.stdout,
    )
    # what this run wrote (not a file of the user's beside it)
    written = [
        n
        for n in ("annotated.mp4", "detections.jsonl", "masks/", "summary.json")
        if (out / "results" / n).exists()
    ]
    print(f"demo: clip {clip}, results in {out / 'results'} ({', '.join(written)})", file=sys.stdout)
    return 0
