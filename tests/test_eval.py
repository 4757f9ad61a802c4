"""Tests of ``motionscope eval``: hand-made cases with known answers, bad input, and the baseline check."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from motionscope.cli.main import main
from motionscope.errors import InputError, OptionError
from motionscope.evaluate import (
    box_iou,
    boxes_from_mask,
    close_mask,
    evaluate_run,
    fill_boxes,
    mask_bbox,
    mask_iou,
    match_boxes,
)

H, W = 40, 60
GT_BOX = (10, 10, 30, 20)  # x1, y1, x2, y2 (exclusive): a 20x10 object


# ---------------------------------------------------------------------------------------------- helpers
def rect_mask(box, h=H, w=W) -> np.ndarray:
    m = np.zeros((h, w), np.uint8)
    if box is not None:
        x1, y1, x2, y2 = box
        m[y1:y2, x1:x2] = 255
    return m


def write_png(path: Path, mask: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), mask)


def davis_gt(root: Path, seq: str, boxes, h=H, w=W) -> Path:
    """A DAVIS-layout ground truth: one rectangle (or nothing, for None) per frame."""
    for k, b in enumerate(boxes):
        write_png(root / "Annotations" / "480p" / seq / f"{k:05d}.png", rect_mask(b, h, w))
        jpg = root / "JPEGImages" / "480p" / seq / f"{k:05d}.jpg"
        jpg.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(jpg), np.zeros((h, w, 3), np.uint8))
    return root


def pred_masks(pred: Path, seq: str, boxes, h=H, w=W) -> Path:
    for k, b in enumerate(boxes):
        if b is not False:  # False = no file at all for this frame
            write_png(pred / seq / "masks" / f"{k:05d}.png", rect_mask(b, h, w))
    return pred


def frame_line(k, dets, h=H, w=W) -> str:
    return json.dumps(
        {
            "frame_index": k,
            "frame_name": f"{k:05d}.jpg",
            "width": w,
            "height": h,
            "detections": [{"box": list(b), "label": lab, "score": 0.9} for b, lab in dets],
        }
    )


def pred_jsonl(pred: Path, seq: str, frames: dict[int, list], h=H, w=W) -> Path:
    d = pred / seq
    d.mkdir(parents=True, exist_ok=True)
    (d / "detections.jsonl").write_text(
        "".join(frame_line(k, v, h, w) + "\n" for k, v in sorted(frames.items()))
    )
    return pred


def run_cli(capsys, *args):
    rc = main(["eval", *map(str, args)])
    out, err = capsys.readouterr()
    return rc, out, err


# --------------------------------------------------------------------------------------- low-level API
def test_mask_iou_and_box_iou():
    a = rect_mask((0, 0, 10, 10))
    b = rect_mask((5, 0, 15, 10))
    assert mask_iou(a, a) == 1.0
    assert mask_iou(a, b) == pytest.approx(50 / 150)
    assert mask_iou(a, np.zeros_like(a)) == 0.0
    assert mask_iou(np.zeros_like(a), np.zeros_like(a)) is None
    assert box_iou((0, 0, 10, 10), (5, 0, 15, 10)) == pytest.approx(50 / 150)
    assert box_iou((0, 0, 10, 10), (20, 20, 30, 30)) == 0.0
    assert box_iou((0, 0, 0, 0), (0, 0, 0, 0)) == 0.0
    assert mask_bbox(rect_mask(GT_BOX)).tolist() == list(GT_BOX)
    assert mask_bbox(np.zeros((4, 4))) is None
    assert (fill_boxes([(9.6, 10.2, 30.4, 19.7)], H, W) == (rect_mask(GT_BOX) > 0)).all()


def test_greedy_one_to_one_matching():
    # two predictions on one ground-truth object: one TP, one FP
    m = match_boxes([(0, 0, 10, 10)], [(0, 0, 10, 10), (1, 0, 10, 10)])
    assert (m.tp, m.fp, m.fn) == (1, 1, 0)
    assert m.pairs[0][1] == 0  # the higher-IoU prediction wins
    # highest IoU first: the prediction goes to the gt it overlaps most, the other gt is missed
    gt = [(0, 0, 10, 10), (2, 0, 12, 10)]
    m = match_boxes(gt, [(2, 0, 12, 10)])
    assert (m.tp, m.fp, m.fn) == (1, 0, 1) and m.pairs[0][:2] == (1, 0)
    # below the threshold nothing matches
    m = match_boxes([(0, 0, 10, 10)], [(5, 0, 15, 10)])  # IoU 1/3
    assert (m.tp, m.fp, m.fn) == (0, 1, 1)
    assert match_boxes([(0, 0, 10, 10)], [(5, 0, 15, 10)], thr=0.3).tp == 1
    # empty sides
    assert (match_boxes([], [(0, 0, 1, 1)]).fp, match_boxes([(0, 0, 1, 1)], []).fn) == (1, 1)


def test_close_mask_is_exactly_opencv_closing():
    rng = np.random.default_rng(1)
    for px in (0, 1, 2, 3, 4, 5, 8, 11, 16, 51):
        for density in (0.002, 0.02, 0.3):
            m = (rng.random((70, 90)) < density).astype(np.uint8)
            ref = (
                m > 0
                if px <= 1
                else cv2.morphologyEx(
                    m, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (px, px))
                )
                > 0
            )
            assert (close_mask(m, px) == ref).all(), (px, density)


def test_closing_merges_two_nearby_blobs():
    m = np.zeros((60, 80), np.uint8)
    m[20:30, 10:20] = 1
    m[20:30, 23:33] = 1  # 3-px gap
    assert len(boxes_from_mask(m)) == 2
    boxes = boxes_from_mask(m, close_px=7)
    assert boxes.tolist() == [[10, 20, 33, 30]]


def test_min_area_drops_specks():
    m = np.zeros((100, 100), np.uint8)
    m[10:30, 10:30] = 255  # 400 px
    m[70:72, 70:72] = 255  # 4 px speck
    assert len(boxes_from_mask(m)) == 2
    assert boxes_from_mask(m, min_area_frac=0.001).tolist() == [[10, 10, 30, 30]]  # 10 px threshold
    assert boxes_from_mask(m, min_area_frac=0.04).tolist() == [[10, 10, 30, 30]]  # exactly 400: kept
    assert len(boxes_from_mask(m, min_area_frac=0.0401)) == 0


# --------------------------------------------------------------------------------------- whole runs
def test_j_perfect_half_and_empty(tmp_path):
    gt = davis_gt(tmp_path / "gt", "a", [GT_BOX] * 4)
    half = (10, 10, 20, 20)  # left half of the object: IoU 0.5
    pred_masks(tmp_path / "perfect", "a", [GT_BOX] * 4)
    pred_masks(tmp_path / "half", "a", [half] * 4)
    pred_masks(tmp_path / "empty", "a", [None] * 4)
    pred_masks(tmp_path / "nofiles", "a", [GT_BOX, False, False, False])  # frames 1-3 have no mask file
    r = evaluate_run(gt, tmp_path / "perfect")
    assert r.J == 1.0 and (r.tp, r.fp, r.fn) == (2, 0, 0)
    assert (r.box_recall, r.box_precision, r.box_f1) == (1.0, 1.0, 1.0)
    r = evaluate_run(gt, tmp_path / "half")
    assert r.J == pytest.approx(0.5)
    assert (r.tp, r.fp, r.fn) == (1 * 2, 0, 0)  # box IoU 0.5 counts (>= 0.5)
    r = evaluate_run(gt, tmp_path / "empty")
    assert r.J == 0.0 and (r.tp, r.fp, r.fn) == (0, 0, 2)
    assert r.box_precision is None and r.box_recall == 0.0 and r.box_f1 == 0.0
    r = evaluate_run(gt, tmp_path / "nofiles")
    assert r.J == 0.0 and r.fn == 2


def test_j_is_mean_over_sequences_of_frame_means(tmp_path):
    gt = davis_gt(tmp_path / "gt", "a", [GT_BOX] * 4)
    davis_gt(gt, "b", [GT_BOX] * 6)
    pred = pred_masks(tmp_path / "pred", "a", [GT_BOX] * 4)  # a: J 1 over 2 frames
    pred_masks(pred, "b", [None, None, GT_BOX, None, None, None])  # b: J 0.25 over 4 frames
    r = evaluate_run(gt, pred)
    js = {s.name: s.J for s in r.sequences}
    assert js == {"a": 1.0, "b": 0.25}
    assert r.J == pytest.approx(0.625)  # not the frame-weighted 0.5
    # micro-averaged boxes: 3 TP, 3 FN
    assert (r.tp, r.fp, r.fn) == (3, 0, 3) and r.box_recall == 0.5


def test_empty_gt_frames_skipped_for_j_but_predictions_there_are_fp(tmp_path):
    gt = davis_gt(tmp_path / "gt", "a", [GT_BOX, GT_BOX, GT_BOX, None])
    pred = pred_masks(tmp_path / "pred", "a", [None, None, GT_BOX, (40, 25, 50, 35)])
    r = evaluate_run(gt, pred)
    s = r.sequences[0]
    assert s.j_frames == 1 and s.J == 1.0  # frame 3 (empty gt) not in J
    assert (s.tp, s.fp, s.fn) == (1, 1, 0)  # its prediction is a FP
    assert s.frames_scored == 2


def test_warmup_frames_not_scored(tmp_path, capsys):
    gt = davis_gt(tmp_path / "gt", "a", [GT_BOX] * 4)
    pred = pred_masks(tmp_path / "pred", "a", [None, (0, 0, 5, 5), GT_BOX, GT_BOX])
    r = evaluate_run(gt, pred)
    assert r.J == 1.0 and (r.tp, r.fp, r.fn) == (2, 0, 0)
    r = evaluate_run(gt, pred, warmup=0)
    assert r.J == pytest.approx(0.5) and (r.tp, r.fp, r.fn) == (2, 1, 2)
    r = evaluate_run(gt, pred, warmup=3)
    assert r.sequences[0].frames_scored == 1
    rc, out, err = run_cli(capsys, "--gt", gt, "--pred", pred)
    assert rc == 0 and "frames 0-1 of each sequence not scored" in out and "--warmup 2" in out


def test_mask_only_folder_with_close_and_min_area(tmp_path):
    gt = davis_gt(tmp_path / "gt", "a", [GT_BOX] * 3)
    # two halves of the object with a 2-px gap, plus a speck
    m = rect_mask((10, 10, 19, 20))
    m[10:20, 21:30] = 255
    m[35:36, 55:56] = 255
    pred = tmp_path / "pred"
    for k in range(3):
        write_png(pred / "a" / "masks" / f"{k:05d}.png", m)
    raw = evaluate_run(gt, pred)
    assert (raw.tp, raw.fp, raw.fn) == (0, 3, 1)  # two half boxes (IoU 0.45) + speck
    closed = evaluate_run(gt, pred, close_px=5, min_area=0.001)
    assert (closed.tp, closed.fp, closed.fn) == (1, 0, 0)
    assert closed.J == raw.J == pytest.approx(180 / 201)  # J uses the raw mask either way
    assert closed.class_accuracy is None and closed.sequences[0].pred_kind == "masks"


def test_jsonl_predictions_box_filled_j_and_class_accuracy(tmp_path):
    gt = davis_gt(tmp_path / "gt", "car", [GT_BOX] * 5)
    davis_gt(gt, "dog", [GT_BOX] * 3)
    (gt / "labels.json").write_text(
        json.dumps(
            {
                "car": {"label": "vehicle", "accept": ["vehicle", "person"], "setting": "outdoor"},
                "dog": {"label": "animal", "accept": ["animal"], "setting": "outdoor"},
            }
        )
    )
    pred = pred_jsonl(
        tmp_path / "pred",
        "car",
        {
            0: [(GT_BOX, "animal")],  # warm-up: ignored
            2: [
                (GT_BOX, "person"),
                ((40, 25, 50, 35), "animal"),
            ],  # TP correct (accepted), FP (label ignored)
            3: [(GT_BOX, "animal")],  # TP wrong label
            4: [((10, 10, 20, 20), "unknown")],  # TP (IoU 0.5), unknown = wrong
        },
    )
    pred_jsonl(pred, "dog", {2: [(GT_BOX, "animal")]})
    r = evaluate_run(gt, pred)
    car = {s.name: s for s in r.sequences}["car"]
    assert (car.tp, car.fp, car.fn) == (3, 1, 0)
    assert car.label_tp == 3 and car.label_correct == 1 and car.class_accuracy == pytest.approx(1 / 3)
    assert car.J == pytest.approx((200 / 300 + 1 + 0.5) / 3)  # box-filled masks (frame 2: the FP box too)
    assert r.class_accuracy == pytest.approx(2 / 4)
    # --labels overrides ROOT/labels.json
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"car": {"label": "animal", "accept": ["animal"]}}))
    r2 = evaluate_run(gt, pred, labels=other)
    assert r2.class_accuracy == pytest.approx(1 / 3)  # car: frame 3 only; dog has no entry
    # no labels at all -> null
    (gt / "labels.json").unlink()
    assert evaluate_run(gt, pred).class_accuracy is None


def test_jsonl_and_masks_together_j_from_masks_boxes_from_jsonl(tmp_path):
    gt = davis_gt(tmp_path / "gt", "a", [GT_BOX] * 3)
    pred = pred_masks(tmp_path / "pred", "a", [None, None, (10, 10, 20, 20)])
    pred_jsonl(pred, "a", {2: [(GT_BOX, "person")]})
    s = evaluate_run(gt, pred).sequences[0]
    assert s.J == pytest.approx(0.5) and s.tp == 1 and s.pred_kind == "jsonl+masks"


def test_box_file_ground_truth_with_polygon_lines(tmp_path):
    root = tmp_path / "gt"
    (root / "s1").mkdir(parents=True)
    (root / "s1" / "groundtruth.txt").write_text(
        "\n".join(
            [
                "10,10,20,10",  # frame 0 (warm-up)
                "10,10,20,10",  # frame 1 (warm-up)
                "10,10,20,10",  # frame 2: box [10,10,30,20]
                "10,10,30,10,30,20,10,20",  # frame 3: polygon -> [10,10,30,20]
                "12.0,9.0,31.0,11.0,29.0,21.0,9.0,19.0",  # frame 4: rotated polygon -> [9,9,31,21]
                "NaN,NaN,NaN,NaN",  # frame 5: no object
                "0,0,0,0",  # frame 6: no object
            ]
        )
        + "\n"
    )
    pred = pred_jsonl(
        tmp_path / "pred",
        "s1",
        {
            2: [(GT_BOX, "person")],
            3: [(GT_BOX, "person")],
            4: [((9, 9, 31, 21), "person")],
            5: [(GT_BOX, "person")],  # FP: no object
        },
    )
    r = evaluate_run(root, pred)
    s = r.sequences[0]
    assert s.gt_kind == "box" and s.frames == 7 and s.frames_scored == 5
    assert (s.tp, s.fp, s.fn) == (3, 1, 0)
    assert r.J is None and s.J is None
    # mask predictions against box files: frame names %05d
    pm = pred_masks(tmp_path / "pm", "s1", [None, None, GT_BOX, GT_BOX, None, None, None])
    r = evaluate_run(root, pm)
    assert (r.tp, r.fp, r.fn) == (2, 0, 1)


def test_strict_counts_missing_sequences(tmp_path, capsys):
    gt = davis_gt(tmp_path / "gt", "a", [GT_BOX] * 3)
    davis_gt(gt, "b", [GT_BOX] * 4)
    pred = pred_masks(tmp_path / "pred", "a", [GT_BOX] * 3)
    r = evaluate_run(gt, pred)
    assert r.missing == ["b"] and len(r.sequences) == 1 and r.J == 1.0
    r = evaluate_run(gt, pred, strict=True)
    assert len(r.sequences) == 2 and r.J == pytest.approx(0.5) and (r.tp, r.fn) == (1, 2)
    rc, out, err = run_cli(capsys, "--gt", gt, "--pred", pred)
    assert rc == 0 and "warning: 1 ground-truth sequences have no predictions" in out and "b" in out
    rc, out, err = run_cli(capsys, "--gt", gt, "--pred", pred, "--json", "--strict")
    assert rc == 0 and json.loads(out)["missing"] == ["b"] and "warning" in err


def test_hidden_files_beside_the_masks_are_not_frames(tmp_path):
    gt = davis_gt(tmp_path / "gt", "a", [GT_BOX] * 4)
    pred = pred_masks(tmp_path / "pred", "a", [GT_BOX] * 4)
    for folder in (gt / "Annotations" / "480p" / "a", pred / "a" / "masks"):  # copied from a Mac
        for k in range(4):
            (folder / f"._{k:05d}.png").write_bytes(b"\x00\x05\x16\x07 AppleDouble")
    r = evaluate_run(gt, pred)
    assert r.sequences[0].frames == 4 and r.J == 1.0


def test_results_of_part_of_a_sequence_or_an_unfinished_run_are_flagged(tmp_path, capsys):
    gt = davis_gt(tmp_path / "gt", "a", [GT_BOX] * 8)
    davis_gt(gt, "b", [GT_BOX] * 8)
    # "a": a run over frames 0-4 only (detect --end 5); "b": every frame, but the run was interrupted.
    pred = pred_jsonl(tmp_path / "pred", "a", {k: [(GT_BOX, "person")] for k in range(5)})
    pred_jsonl(pred, "b", {k: [(GT_BOX, "person")] for k in range(8)})
    (pred / "b" / "summary.json").write_text(json.dumps({"status": "interrupted", "input": "b"}))
    r = evaluate_run(gt, pred)
    a, b = sorted(r.sequences, key=lambda s: s.name)
    assert (a.frames_without_result, a.tp, a.fn) == (3, 3, 3)  # frames 5-7 scored as nothing found
    assert (b.frames_without_result, b.run_status, b.tp) == (0, "interrupted", 6)
    assert [s.name for s in r.incomplete] == ["a", "b"]
    rc, out, _ = run_cli(capsys, "--gt", gt, "--pred", pred)
    assert rc == 0
    assert (
        "warning: 2 sequence(s) with incomplete results, frames without a result scored as nothing found: "
        "a (3 of 6 scored frames without a result); b (run interrupted)"
    ) in out
    rc, out, err = run_cli(capsys, "--gt", gt, "--pred", pred, "--json")
    assert json.loads(out)["sequences"][0]["frames_without_result"] == 3 and "incomplete results" in err
    # A finished run over every frame is not flagged.
    (pred / "b" / "summary.json").write_text(json.dumps({"status": "done", "input": "b"}))
    pred_jsonl(pred, "a", {k: [(GT_BOX, "person")] for k in range(8)})
    assert evaluate_run(gt, pred).incomplete == []


def test_results_are_matched_to_the_ground_truth_by_frame_name(tmp_path, capsys):
    # A run over part of a folder (a glob of its files 00004-00007) numbers its records from 0 but
    # names them after the files: record 0 is frame 4. It was scored against frame 0.
    boxes = [(2 + 4 * k, 10, 22 + 4 * k, 20) for k in range(8)]  # the object moves 4 px a frame
    gt = davis_gt(tmp_path / "gt", "a", boxes)
    folder = tmp_path / "pred" / "a"
    folder.mkdir(parents=True)
    lines = [
        json.dumps({"frame_index": i, "frame_name": f"{k:05d}", "width": W, "height": H,
                    "detections": [{"box": list(boxes[k]), "label": "person", "score": 0.9}]})
        for i, k in enumerate(range(4, 8))
    ]  # fmt: skip
    (folder / "detections.jsonl").write_text("\n".join(lines) + "\n")
    (score,) = evaluate_run(gt, tmp_path / "pred").sequences
    assert (score.tp, score.fp, score.fn) == (4, 0, 2)  # frames 4-7 found, 2-3 not in the run
    assert score.frames_without_result == 2
    assert score.j_sum / score.j_frames == pytest.approx(4 / 6)
    # a video's records (named by their index) and names that are no ground-truth frame's go by index
    pred_jsonl(tmp_path / "pred", "a", {k: [(boxes[k], "person")] for k in range(8)})
    (score,) = evaluate_run(gt, tmp_path / "pred").sequences
    assert (score.tp, score.frames_without_result) == (6, 0)


def test_sparse_ground_truth_is_matched_and_warmed_up_by_frame_number(tmp_path):
    # Ground truth annotated every 5th frame (00000, 00005, ..., 00025); a masks-only run that
    # stopped after frame 19. Frames 20 and 25 have no mask: no prediction, not the masks at their
    # positions in the list (00004, 00005). The warm-up of 2 frames is frame 0 alone.
    for k in range(0, 30, 5):
        write_png(tmp_path / "gt" / "Annotations" / "480p" / "a" / f"{k:05d}.png", rect_mask(GT_BOX))
    pred_masks(tmp_path / "pred", "a", [GT_BOX] * 20)
    (score,) = evaluate_run(tmp_path / "gt", tmp_path / "pred").sequences
    assert score.frames_scored == 5
    assert (score.tp, score.fp, score.fn) == (3, 0, 2)
    assert score.J == pytest.approx(3 / 5)
    assert score.frames_without_result == 2 and score.incomplete
    # Ground truth of a few frames late in the video: none of them is in the warm-up.
    for k in range(0, 30, 5):
        (tmp_path / "gt" / "Annotations" / "480p" / "a" / f"{k:05d}.png").unlink()
    for k in (12, 13):
        write_png(tmp_path / "gt" / "Annotations" / "480p" / "a" / f"{k:05d}.png", rect_mask(GT_BOX))
    (score,) = evaluate_run(tmp_path / "gt", tmp_path / "pred").sequences
    assert (score.frames_scored, score.tp) == (2, 2)


def test_sparse_ground_truth_takes_records_named_otherwise_by_their_frame_index(tmp_path, capsys):
    # Records named img_000 ... img_010 (not the ground truth's names) belong to the frame of their
    # frame_index: 5 and 10 hold the object, the others a box elsewhere. They were paired with the
    # ground truth's frames by position (00005 with record 1), and the frames between the annotated
    # ones were said to "match none of the ground truth's" frames.
    for k in (0, 5, 10):
        write_png(tmp_path / "gt" / "Annotations" / "480p" / "a" / f"{k:05d}.png", rect_mask(GT_BOX))
    lines = []
    for k in range(11):
        box = GT_BOX if k in (5, 10) else (0, 0, 10, 10)
        line = json.loads(frame_line(k, [(box, "person")]))
        line["frame_name"] = f"img_{k:03d}"
        lines.append(json.dumps(line) + "\n")
    (tmp_path / "pred" / "a").mkdir(parents=True)
    (tmp_path / "pred" / "a" / "detections.jsonl").write_text("".join(lines))
    report = evaluate_run(tmp_path / "gt", tmp_path / "pred")
    (score,) = report.sequences
    assert (score.tp, score.fp, score.fn) == (2, 0, 0)
    assert not report.warnings
    # Records past the last annotated frame are still said to be left out.
    lines.append(json.dumps({**json.loads(lines[-1]), "frame_index": 11, "frame_name": "img_011"}) + "\n")
    (tmp_path / "pred" / "a" / "detections.jsonl").write_text("".join(lines))
    report = evaluate_run(tmp_path / "gt", tmp_path / "pred")
    assert [w for w in report.warnings if "1 result frame(s) match none" in w]


def test_a_batchs_unfinished_hidden_folder_is_not_a_predicted_sequence(tmp_path, capsys):
    davis_gt(tmp_path / "gt", "a", [GT_BOX] * 4)
    pred_jsonl(tmp_path / "pred", "a", {k: [(GT_BOX, "vehicle")] for k in range(4)})
    pred_jsonl(tmp_path / "pred", ".b.partial-123", {0: []})
    report = evaluate_run(tmp_path / "gt", tmp_path / "pred")
    assert [s.name for s in report.sequences] == ["a"] and report.ignored == []


def test_dense_ground_truth_numbered_from_one_takes_records_named_otherwise_by_position(tmp_path):
    # 00001 ... 00005 and records img_0001 ... with frame_index 0-4: the clip's first frame is the
    # ground truth's first (numbers without gaps are no frame indices to go by).
    for k in range(1, 6):
        write_png(tmp_path / "gt" / "Annotations" / "480p" / "a" / f"{k:05d}.png", rect_mask(GT_BOX))
    lines = []
    for k in range(5):
        line = json.loads(frame_line(k, [(GT_BOX if k == 0 else (0, 0, 10, 10), "person")]))
        line["frame_name"] = f"img_{k + 1:04d}"
        lines.append(json.dumps(line) + "\n")
    (tmp_path / "pred" / "a").mkdir(parents=True)
    (tmp_path / "pred" / "a" / "detections.jsonl").write_text("".join(lines))
    report = evaluate_run(tmp_path / "gt", tmp_path / "pred", warmup=0)
    (score,) = report.sequences
    assert score.tp == 1 and not report.warnings


def test_unknown_is_never_a_right_label_even_where_accepted(tmp_path, capsys):
    davis_gt(tmp_path / "gt", "a", [GT_BOX] * 6)
    pred_jsonl(tmp_path / "pred", "a", {k: [(GT_BOX, "unknown" if k == 3 else "vehicle")] for k in range(6)})
    labels = {"a": {"label": "vehicle", "accept": ["vehicle", "unknown"]}}
    (score,) = evaluate_run(tmp_path / "gt", tmp_path / "pred", labels=labels).sequences
    assert (score.label_tp, score.label_correct) == (4, 3)
    assert "'unknown': a detection labelled so is never counted right" in capsys.readouterr().err


def test_a_warmup_that_leaves_nothing_to_score_is_refused(tmp_path, capsys):
    gt = davis_gt(tmp_path / "gt", "a", [GT_BOX] * 4)
    pred = pred_masks(tmp_path / "pred", "a", [GT_BOX] * 4)
    assert evaluate_run(gt, pred, warmup=3).sequences[0].frames_scored == 1
    with pytest.raises(OptionError, match="--warmup 4 leaves no frame to score"):
        evaluate_run(gt, pred, warmup=4)
    _one_line_error(capsys, "--gt", gt, "--pred", pred, "--warmup", "75", contains="leaves no frame")


def test_a_record_without_its_detections_is_refused(tmp_path, capsys):
    # A record that lost its "detections" key is not "nothing found" in that frame.
    gt = davis_gt(tmp_path / "gt", "a", [GT_BOX] * 4)
    pred = pred_jsonl(tmp_path / "pred", "a", {k: [(GT_BOX, "person")] for k in range(4)})
    path = pred / "a" / "detections.jsonl"
    records = [json.loads(line) for line in path.read_text().splitlines()]
    del records[2]["detections"]
    path.write_text("".join(json.dumps(r) + "\n" for r in records))
    _one_line_error(capsys, "--gt", gt, "--pred", pred, contains="missing or bad field 'detections'")
    records[2]["detections"] = None
    path.write_text("".join(json.dumps(r) + "\n" for r in records))
    _one_line_error(capsys, "--gt", gt, "--pred", pred, contains="detections must be a list, got NoneType")


def test_cli_json_output_keys(tmp_path, capsys):
    gt = davis_gt(tmp_path / "gt", "a", [GT_BOX] * 3)
    pred = pred_masks(tmp_path / "pred", "a", [GT_BOX] * 3)
    rc, out, err = run_cli(
        capsys, "--gt", gt, "--pred", pred, "--json", "--close", "3", "--min-area", "0.001"
    )
    assert rc == 0, err
    d = json.loads(out)
    for key in ("J", "box_recall", "box_precision", "box_f1", "class_accuracy", "sequences"):
        assert key in d
    assert d["J"] == 1.0 and d["class_accuracy"] is None
    seq = d["sequences"][0]
    for key in (
        "name",
        "J",
        "box_recall",
        "box_precision",
        "box_f1",
        "class_accuracy",
        "tp",
        "fp",
        "fn",
        "frames",
        "frames_scored",
        "j_frames",
        "gt_boxes",
        "pred_boxes",
    ):
        assert key in seq
    assert seq["name"] == "a" and (seq["tp"], seq["fp"], seq["fn"], seq["frames_scored"]) == (1, 0, 0, 1)
    assert d["settings"]["close_px"] == 3 and d["settings"]["warmup"] == 2
    # table output
    rc, out, err = run_cli(capsys, "--gt", gt, "--pred", pred)
    assert rc == 0 and "overall" in out and "a" in out


def test_single_sequence_pred_folder(tmp_path):
    gt = davis_gt(tmp_path / "gt", "a", [GT_BOX] * 3)
    pred = pred_masks(tmp_path / "runs", "a", [GT_BOX] * 3)
    assert evaluate_run(gt, pred / "a").J == 1.0


# --------------------------------------------------------------------------------------- bad input
def _one_line_error(capsys, *args, contains=""):
    rc, out, err = run_cli(capsys, *args)
    assert rc != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("motionscope: error:") and "Traceback" not in err
    assert contains in lines[0], lines[0]
    return lines[0]


def test_bad_inputs_give_one_line(tmp_path, capsys):
    gt = davis_gt(tmp_path / "gt", "a", [GT_BOX] * 3)
    pred = pred_masks(tmp_path / "pred", "a", [GT_BOX] * 3)
    _one_line_error(capsys, "--gt", tmp_path / "nope", "--pred", pred, contains="does not exist")
    _one_line_error(capsys, "--gt", gt, "--pred", tmp_path / "nope", contains="does not exist")
    (tmp_path / "emptygt").mkdir()
    _one_line_error(capsys, "--gt", tmp_path / "emptygt", "--pred", pred, contains="no ground truth")
    (tmp_path / "emptypred").mkdir()
    _one_line_error(capsys, "--gt", gt, "--pred", tmp_path / "emptypred", contains="no results")
    other = pred_masks(tmp_path / "other", "zzz", [GT_BOX] * 3)
    _one_line_error(capsys, "--gt", gt, "--pred", other, contains="no sequence")
    # malformed jsonl line: named
    bad = pred_jsonl(tmp_path / "badjson", "a", {2: [(GT_BOX, "person")]})
    with open(bad / "a" / "detections.jsonl", "a") as fh:
        fh.write("{not json\n")
    _one_line_error(capsys, "--gt", gt, "--pred", bad, contains="detections.jsonl:2")
    # unreadable PNG
    unread = pred_masks(tmp_path / "unread", "a", [GT_BOX] * 3)
    (unread / "a" / "masks" / "00002.png").write_bytes(b"not a png")
    _one_line_error(capsys, "--gt", gt, "--pred", unread, contains="00002.png")
    # unreadable ground-truth PNG
    badgt = davis_gt(tmp_path / "badgt", "a", [GT_BOX] * 3)
    (badgt / "Annotations" / "480p" / "a" / "00002.png").write_bytes(b"")
    _one_line_error(capsys, "--gt", badgt, "--pred", pred, contains="cannot read mask")
    # mask of the wrong size
    wrong = pred_masks(tmp_path / "wrong", "a", [GT_BOX] * 3, h=H + 1)
    _one_line_error(capsys, "--gt", gt, "--pred", wrong, contains="but the ground truth is 60x40")
    # results file of the wrong frame size
    wj = pred_jsonl(tmp_path / "wj", "a", {2: [(GT_BOX, "person")]}, w=W * 2)
    _one_line_error(capsys, "--gt", gt, "--pred", wj, contains="120x40")
    # malformed box file line
    bf = tmp_path / "bf"
    (bf / "a").mkdir(parents=True)
    (bf / "a" / "groundtruth.txt").write_text("1,2,3,4\n1,2,3\n")
    _one_line_error(capsys, "--gt", bf, "--pred", pred, contains="groundtruth.txt:2")
    # bad labels file, bad options
    (tmp_path / "labels.json").write_text("[1, 2")
    _one_line_error(capsys, "--gt", gt, "--pred", pred, "--labels", tmp_path / "labels.json", contains="JSON")
    _one_line_error(
        capsys,
        "--gt",
        gt,
        "--pred",
        pred,
        "--labels",
        tmp_path / "nolabels.json",
        contains="labels file not found",
    )
    _one_line_error(capsys, "--gt", gt, "--pred", pred, "--min-area", "1.5", contains="--min-area")
    _one_line_error(capsys, "--gt", gt, "--pred", pred, "--close", "-1", contains="--close")
    _one_line_error(capsys, "--gt", gt, "--pred", pred, "--warmup", "-1", contains="--warmup")


def test_api_raises_input_error(tmp_path):
    with pytest.raises(InputError):
        evaluate_run(tmp_path / "missing", tmp_path)


# --------------------------------------------------------------------------------------- real data
def _shared() -> Path:
    return Path(__file__).resolve().parents[1].parent / "shared"


DATA = Path(os.environ.get("MOTIONSCOPE_DATA") or _shared() / "data")
BASELINE = _shared() / "baselines" / "fastmcd" / "davis2016-train"
if not BASELINE.is_dir():
    BASELINE = DATA.parent / "baselines" / "fastmcd" / "davis2016-train"


@pytest.mark.skipif(
    not ((DATA / "davis2016-train" / "Annotations").is_dir() and BASELINE.is_dir()),
    reason="DAVIS 2016 train data or the FastMCD baseline outputs are not present",
)
def test_baseline_figures_match_independent_scorer():
    """The published figures of the FastMCD baseline (baselines/fastmcd/README.md): J 0.359, box recall
    0.547, precision 0.239, F1 0.333, with --close 51 --min-area 0.002; J there is on the raw masks (on
    the closed masks it would be ~0.447). F1 0.3325 here: the README's 0.333 is the harmonic mean of the
    rounded precision and recall."""
    t = time.perf_counter()
    r = evaluate_run(DATA / "davis2016-train", BASELINE, close_px=51, min_area=0.002)
    elapsed = time.perf_counter() - t
    assert len(r.sequences) == 20
    assert r.J == pytest.approx(0.359, abs=0.005)
    assert r.box_recall == pytest.approx(0.547, abs=0.005)
    assert r.box_precision == pytest.approx(0.239, abs=0.005)
    assert r.box_f1 == pytest.approx(0.333, abs=0.005)
    assert (r.tp, r.fp, r.fn) == (713, 2273, 590)
    assert r.class_accuracy is None  # bare masks carry no labels
    assert elapsed < 120, f"baseline eval took {elapsed:.0f} s"
