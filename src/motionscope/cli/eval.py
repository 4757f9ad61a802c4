"""``motionscope eval``: score a results folder against ground truth (figures defined in
:mod:`motionscope.evaluate.score`)."""

from __future__ import annotations

import json

from ..errors import OptionError, warn
from .common import given_options


def register(sub):
    p = sub.add_parser(
        "eval",
        help="score results (detections.jsonl and/or masks/*.png per sequence) against ground truth",
        description=(
            "Score a results folder DIR/<seq>/{detections.jsonl,masks/*.png} (or one folder that detect "
            "wrote) against DAVIS-layout masks (ROOT/Annotations/480p/<seq>) or box files "
            "(ROOT/<seq>/groundtruth.txt, x,y,w,h; ROOT/<clip>/gt.txt, x1,y1,x2,y2, one target per clip): "
            "J (mask IoU), box recall/precision/F1 at IoU >= 0.5 and class accuracy. Results folders are "
            "matched to sequences by the input named in their summary.json, else by folder name."
        ),
    )
    p.add_argument("--gt", required=True, metavar="ROOT", help="ground-truth root folder")
    p.add_argument(
        "--pred",
        required=True,
        metavar="DIR",
        help="results folder: one sub-folder per sequence (batch), or one detect output folder",
    )
    add_box_scoring_options(p)
    p.add_argument(
        "--scene",
        action="store_true",
        help="score scene-part maps instead: ROOT = a scene-parts folder (images/, labels/, index.json), "
        "DIR = the output of 'motionscope scene' (scene/<name>.png, scene.jsonl)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.set_defaults(func=run)


def add_box_scoring_options(p) -> None:
    """The options of the box and mask scoring (not of ``--scene``)."""
    p.add_argument("--labels", metavar="FILE", help="labels.json (default: ROOT/labels.json if present)")
    p.add_argument(
        "--close",
        type=int,
        default=0,
        metavar="PX",
        help="close predicted masks with a PX-px ellipse before taking region boxes (default 0 = off)",
    )
    p.add_argument(
        "--min-area",
        type=float,
        default=0.0,
        metavar="FRAC",
        help="drop mask regions smaller than FRAC of the frame area (default 0)",
    )
    p.add_argument(
        "--warmup",
        type=int,
        default=2,
        metavar="N",
        help="frames 0..N-1 of each sequence are not scored (detector warm-up; default 2)",
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="count ground-truth sequences without predictions (J 0, all boxes missed)",
    )


def run_scene(args) -> int:
    from pathlib import Path

    from ..evaluate.scene_parts import evaluate_scene_parts

    given = given_options(args, add_box_scoring_options)
    if given:  # (they were accepted and did nothing)
        raise OptionError(f"{', '.join(given)}: options of the box and mask scoring, not of --scene")
    pred = Path(args.pred)
    report = evaluate_scene_parts(args.gt, pred / "scene" if (pred / "scene").is_dir() else pred)
    if args.json:
        print(json.dumps(report, indent=1))
        return 0
    missing = len(report["missing"])
    scored = (
        f"{report['images']} of {report['images'] + missing} images"
        if missing
        else f"{report['images']} images"
    )
    print(f"motionscope eval --scene: {scored}, gt {args.gt}, pred {args.pred}")
    if missing:
        print(f"  ({missing} image(s) have no predicted map and are not scored; --json lists them)")
    for part, iou in report["iou"].items():
        print(f"  {part:<10} IoU {'-' if iou is None else f'{iou:.3f}'}")
    mean = report["mean_iou"]
    parts = report["mean_iou_parts"]
    print(f"  mean IoU of {len(parts)} parts ({', '.join(parts)}) {'-' if mean is None else f'{mean:.3f}'}")
    setting = report.get("setting") or {}
    if setting.get("balanced_accuracy") is not None:
        recalls = ", ".join(f"{k} recall {v:.3f}" for k, v in setting["recall"].items())
        print(f"  setting balanced accuracy {setting['balanced_accuracy']:.3f} ({recalls})")
    return 0


def run(args) -> int:
    if args.scene:
        return run_scene(args)
    from ..evaluate.score import evaluate_run, format_report, report_warnings

    report = evaluate_run(
        args.gt,
        args.pred,
        labels=args.labels,
        close_px=args.close,
        min_area=args.min_area,
        warmup=args.warmup,
        strict=args.strict,
    )
    if args.json:
        print(json.dumps(report.to_dict(), indent=1))
        for message in report_warnings(report):
            warn(message)
    else:
        print(format_report(report))
    return 0
