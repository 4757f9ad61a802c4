"""Offline: what fusing a run's motion boxes with FastestDet's boxes would score (docs/recognition.md).

FastestDet is run on every frame of every sequence of a finished ``motionscope batch`` run: on the whole
frame and on the square crop around each motion box (``object_crop``, as the crop looks do). Each
policy below rewrites the motion boxes of a frame from those learned boxes, and is scored against the
ground truth as ``motionscope eval`` scores boxes (one-to-one at IoU >= 0.5, the first two frames left
out). The detector's boxes are cached (``--cache``), so trying a policy again costs seconds.

    python scripts/box_fusion.py --gt ../shared/data/davis2016-train-more --pred RUN/dm --cache dm.pkl

Policies (learned boxes of a moving class, score >= 0.4, from the crops unless ``--source``):

- ``motion``: the motion boxes as they are;
- ``grow``: a motion box held by a learned box (>= 0.8 of it inside, IoU >= 0.3) becomes that box;
- ``grow-carried``: the same, with the learned box taken only every 8th frame (the looks) and carried
  to the frames between as its union with the motion box, moved with the motion box's centre;
- ``tighten``: a learned box inside a motion box (>= 0.85 inside, IoU >= 0.3) replaces it;
- ``split``: two or more disjoint learned boxes inside a motion box replace it;
- ``add-small``: every learned box inside a motion box and under 0.3 of its area is added.
"""

from __future__ import annotations

import argparse
import json
import pickle
from pathlib import Path

import cv2

from motionscope.boxes import iou_and_inside
from motionscope.evaluate.groundtruth import load_ground_truth
from motionscope.evaluate.metrics import mask_bbox, match_boxes
from motionscope.recognition.learned import (
    FastestDetector,
    LearnedBox,
    learned_extent,
    object_crop,
    shift_boxes,
)
from motionscope.recognition.motion_cue import MOVING_LABELS

LOOK_EVERY = 8


def frames_of(spec: str):
    path = Path(spec)
    if path.is_dir():
        for f in sorted(path.glob("*.jpg")):
            yield cv2.imread(str(f))
        return
    cap = cv2.VideoCapture(str(path))
    while True:
        ok, frame = cap.read()
        if not ok:
            return
        yield frame


def collect(gt_root: str, pred_root: str, cache: Path | None) -> dict:
    """Per sequence, per frame: ground-truth box, motion boxes, learned boxes (whole frame, crops)."""
    store = pickle.loads(cache.read_bytes()) if cache and cache.exists() else {}
    model = FastestDetector(threads=2)
    for name, gt in load_ground_truth(gt_root).items():
        folder = Path(pred_root) / name
        if name in store or not (folder / "detections.jsonl").exists():
            continue
        records = [json.loads(line) for line in (folder / "detections.jsonl").open()]
        source = json.loads((folder / "summary.json").read_text())["input"]
        rows = []
        for k, frame in enumerate(frames_of(source)):
            if k >= len(records) or k >= len(gt):
                break
            if gt.kind == "mask":
                box = mask_bbox(gt.mask(k, frame.shape[:2]))
                truth = [] if box is None else [list(box)]
            else:
                truth = [] if gt.boxes[k] is None else [list(gt.boxes[k])]
            motion = [d["box"] for d in records[k]["detections"]]
            h, w = frame.shape[:2]
            crops = []
            for m in motion:
                x1, y1, x2, y2 = object_crop((w, h), m)
                crops += shift_boxes(model.detect(frame[y1:y2, x1:x2]), x1, y1)
            whole = model.detect(frame)
            rows.append(
                {
                    "gt": truth,
                    "motion": motion,
                    "whole": [(b.box, b.label, b.score) for b in whole],
                    "crops": [(b.box, b.label, b.score) for b in crops],
                }
            )
        store[name] = rows
        if cache:
            cache.write_bytes(pickle.dumps(store))
    return store


def area(b) -> float:
    return max(b[2] - b[0], 0.0) * max(b[3] - b[1], 0.0)


def learned(row: dict, source: str) -> list:
    found = (row["whole"] if "whole" in source else []) + (row["crops"] if "crops" in source else [])
    kept: list = []
    for box, label, score in sorted(found, key=lambda t: -t[2]):
        if label in MOVING_LABELS and score >= 0.4 and all(iou_and_inside(box, k)[0] < 0.5 for k in kept):
            kept.append(box)
    return kept


def holding(m, boxes):
    """The learned box that holds ``m`` (>= 0.8 of it inside) and agrees with it best, or None: the
    pipeline's :func:`~motionscope.recognition.learned.learned_extent` on boxes already kept."""
    return learned_extent(m, [LearnedBox(tuple(b), "", "person", 1.0) for b in boxes], 0.3, 0.8, 0.0)


def fuse(policy: str, row: dict, boxes: list, carried: list) -> list:
    motion = [list(m) for m in row["motion"]]
    if policy == "motion":
        return motion
    out, extra = [], []
    for m in motion:
        inside = [b for b in boxes if iou_and_inside(b, m)[1] >= 0.85]
        if policy == "grow":
            grown = holding(m, boxes)
            out.append(list(grown) if grown is not None else m)
        elif policy == "grow-carried":
            then = max(carried, key=lambda c: iou_and_inside(c[0], m)[0], default=None)
            if then is None or then[1] is None or iou_and_inside(then[0], m)[0] < 0.3:
                out.append(m)
                continue
            m0, g = then
            dx, dy = (m[0] + m[2] - m0[0] - m0[2]) / 2, (m[1] + m[3] - m0[1] - m0[3]) / 2
            out.append(
                [min(g[0] + dx, m[0]), min(g[1] + dy, m[1]), max(g[2] + dx, m[2]), max(g[3] + dy, m[3])]
            )
        elif policy == "tighten":
            best = max(inside, key=lambda b: iou_and_inside(b, m)[0], default=None)
            ok = best is not None and iou_and_inside(best, m)[0] >= 0.3
            out.append(list(best) if ok else m)
        elif policy == "split":
            disjoint = all(
                iou_and_inside(a, b)[0] == 0 for i, a in enumerate(inside) for b in inside[i + 1 :]
            )
            out += [list(b) for b in inside] if len(inside) >= 2 and disjoint else [m]
        elif policy == "add-small":
            out.append(m)
            extra += [list(b) for b in inside if area(b) < 0.3 * area(m)]
    return out + extra


POLICIES = ("motion", "grow", "grow-carried", "tighten", "split", "add-small")


def score(store: dict, policy: str, source: str) -> tuple[float, float, float]:
    tp = fp = fn = 0
    for rows in store.values():
        carried: list = []
        for k, row in enumerate(rows):
            boxes = learned(row, source)
            if k % LOOK_EVERY == 0:
                carried = [(m, holding(m, boxes)) for m in row["motion"]]
            if k < 2:
                continue
            match = match_boxes(row["gt"], fuse(policy, row, boxes, carried))
            tp, fp, fn = tp + match.tp, fp + match.fp, fn + match.fn
    recall, precision = tp / max(tp + fn, 1), tp / max(tp + fp, 1)
    return recall, precision, 2 * recall * precision / max(recall + precision, 1e-9)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--gt", required=True, help="ground-truth root (as for motionscope eval)")
    parser.add_argument("--pred", required=True, help="a finished motionscope batch folder")
    parser.add_argument("--cache", type=Path, help="pickle of the learned boxes (made on the first run)")
    parser.add_argument("--source", default="crops", choices=["crops", "whole", "whole+crops"])
    args = parser.parse_args()
    store = collect(args.gt, args.pred, args.cache)
    print(f"{len(store)} sequences, learned boxes from: {args.source}")
    for policy in POLICIES:
        recall, precision, f1 = score(store, policy, args.source)
        print(f"{policy:13s} recall {recall:.3f}  precision {precision:.3f}  F1 {f1:.3f}")


if __name__ == "__main__":
    main()
