"""``motionscope export DIR --to mot|coco|csv [--out FILE]``: convert results for other tools."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import InputError
from ..outputs.export import EXPORT_FORMATS, export_results
from ..results import read_jsonl


def results_file(target: Path) -> Path:
    """``DIR/detections.jsonl`` for a results folder, or ``target`` itself when it is a file."""
    if target.is_dir():
        path = target / "detections.jsonl"
        if not path.is_file():
            raise InputError(
                f"{target} has no detections.jsonl (run 'motionscope detect ... --out {target}')"
            )
        return path
    if not target.exists():
        raise InputError(f"results not found: {target}")
    return target


def register(sub) -> None:
    p = sub.add_parser(
        "export",
        help="convert DIR/detections.jsonl to MOTChallenge, COCO or CSV",
        description=(
            "Convert the results of 'motionscope detect' for other tools. mot: MOTChallenge "
            "frame,id,x,y,w,h,conf,-1,-1,-1 lines (frame and x,y 1-based; untracked detections get "
            "unique ids); "
            "coco: COCO detection JSON (images, annotations, categories); csv: one row per detection."
        ),
    )
    p.add_argument("dir", type=Path, metavar="DIR", help="results folder (or a detections.jsonl file)")
    p.add_argument("--to", required=True, choices=list(EXPORT_FORMATS), help="output format")
    p.add_argument(
        "--out",
        metavar="FILE",
        help="file to write ('-' = standard output; default: DIR/"
        + ", DIR/".join(f"{name} for {fmt}" for fmt, name in EXPORT_FORMATS.items())
        + ")",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    source = results_file(args.dir)
    results = read_jsonl(source)
    out = args.out if args.out is not None else source.parent / EXPORT_FORMATS[args.to]
    written = export_results(results, args.to, out)
    if written is not None:
        n = sum(len(r.detections) for r in results)
        print(f"{n} detections in {len(results)} frames -> {written}", file=sys.stderr)
    return 0
