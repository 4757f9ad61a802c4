"""``motionscope export DIR --to mot|coco|csv [--out FILE]``: convert results for other tools."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError, MotionscopeError, warn, write_stderr
from ..jsonio import read_run_summary, unfinished_run_note
from ..outputs.export import EXPORT_FORMATS, export_results
from ..results import read_jsonl, results_by_frame
from ..sources import ImageFilesSource, open_source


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


def image_file_names(results_path: Path) -> dict[str, str]:
    """Frame name -> image file name, from the input named in the run's ``summary.json``.

    Empty when there is no summary, the input was not images (a video, a stream) or is gone.
    """
    summary = read_run_summary(results_path.parent) or {}
    try:
        # The absolute path, where the summary has it: "input" is as typed, relative to that run's folder.
        source = open_source(summary.get("input_path") or summary["input"])
    except (OSError, ValueError, KeyError, TypeError, MotionscopeError):
        return {}
    source.close()
    if not isinstance(source, ImageFilesSource):
        return {}
    return {path.stem: path.name for path in source.files}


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
    results_by_frame(results, source)  # one frame twice: two COCO images with one id, two MOT rows
    # (a results file given alone, a copy, may have no summary beside it: nothing to say then)
    unfinished = unfinished_run_note(source.parent)
    if unfinished is not None and (args.dir.is_dir() or (source.parent / "summary.json").exists()):
        warn(unfinished)
    if not results:
        warn(f"{source} holds no frames: the export is empty")
    out = args.out if args.out is not None else source.parent / EXPORT_FORMATS[args.to]
    file_names = image_file_names(source) if args.to == "coco" else {}
    reads = (source, source.parent / "summary.json")
    written = export_results(results, args.to, out, file_names, reads=reads)
    if written is not None:
        n = sum(len(r.detections) for r in results)
        write_stderr(f"{n} detections in {len(results)} frames -> {written}\n")
    return 0
