"""``motionscope report DIR``: write ``DIR/report.html``, one self-contained page about a results folder."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import OptionError, warn, write_stderr
from .common import output_path


def register(sub) -> None:
    p = sub.add_parser(
        "report",
        help="write DIR/report.html: summary, timings, timeline, key frames, scene, accuracy",
        description=(
            "Write one self-contained HTML page (images inlined, no network) about a 'motionscope detect' "
            "results folder. Key frames need images: give --source INPUT (the input that was detected) or "
            "detect with --masks. Plots need matplotlib (pip install 'motionscope[report]')."
        ),
    )
    p.add_argument("dir", type=Path, metavar="DIR", help="results folder of 'motionscope detect'")
    p.add_argument("--source", metavar="INPUT", help="the detected input, re-read for the key frames")
    p.add_argument("--eval", type=Path, metavar="FILE", help="output of 'motionscope eval --json' to include")
    p.add_argument(
        "--baseline-eval",
        type=Path,
        metavar="FILE",
        help="'motionscope eval --json' of the baseline's outputs, for per-sequence baseline rows",
    )
    p.add_argument("--frames", type=int, default=6, metavar="N", help="key frames to show (default 6)")
    p.add_argument(
        "--out", type=output_path, metavar="FILE", help="where to write the page (default DIR/report.html)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..outputs.report import have_matplotlib, load_report_data, write_report

    if args.frames < 0:
        raise OptionError(f"--frames must be >= 0, got {args.frames}")
    data = load_report_data(
        args.dir,
        source=args.source,
        eval_json=args.eval,
        baseline_eval_json=args.baseline_eval,
        key_frames=args.frames,
    )
    reads = (
        args.dir / "detections.jsonl",
        args.dir / "summary.json",
        *filter(None, (args.eval, args.baseline_eval)),
    )
    out = write_report(data, args.out or args.dir / "report.html", reads=reads)
    if not have_matplotlib():
        warn("matplotlib is not installed, plots left out (pip install 'motionscope[report]')")
    write_stderr(f"report -> {out}\n")
    return 0
