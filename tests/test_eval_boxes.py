"""``motionscope eval`` on clips with box ground truth (``<clip>/gt.txt``, moving-camera-boxes layout), and
how results folders are matched to sequences (``summary.json`` input; a single ``detect`` folder)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from motionscope.batch import run_batch
from motionscope.cli.main import main
from motionscope.errors import InputError
from motionscope.evaluate import evaluate_run, load_ground_truth
from motionscope.evaluate.predictions import input_names
from motionscope.synthetic import write_video
from tests.conftest import require_data
from tests.test_batch import with_stand_in
from tests.test_eval import davis_gt, frame_line, pred_masks

BOX = (10, 10, 30, 20)  # x1, y1, x2, y2: a 20x10 target
NAN = None


def gt_txt(root: Path, clip: str, boxes) -> Path:
    """A moving-camera-boxes clip folder: gt.txt with corner boxes (``nan`` for None) and a video name."""
    d = root / clip
    d.mkdir(parents=True, exist_ok=True)
    lines = ["nan,nan,nan,nan" if b is None else ",".join(f"{v:.1f}" for v in b) for b in boxes]
    (d / "gt.txt").write_text("\n".join(lines) + "\n")
    return root


def run_folder(folder: Path, spec: str, frames: dict[int, list], size: tuple[int, int] | None = None) -> Path:
    """A results folder as ``detect`` writes it: detections.jsonl (frames of ``size``, (w, h)) plus
    summary.json naming the input."""
    folder.mkdir(parents=True, exist_ok=True)
    hw = {} if size is None else {"w": size[0], "h": size[1]}
    (folder / "detections.jsonl").write_text(
        "".join(frame_line(k, v, **hw) + "\n" for k, v in sorted(frames.items()))
    )
    (folder / "summary.json").write_text(json.dumps({"status": "done", "input": spec, "frames": len(frames)}))
    return folder


@pytest.fixture
def two_clips(tmp_path):
    """Clip c1: 6 frames (2 warm-up), a hidden frame; clip c2: 4 frames, target never found.

    Predictions sit in folders named like an old batch over <clip>/video.mp4 (``video``, ``video-2``),
    so only summary.json's input tells which clip each is.
    """
    gt = gt_txt(tmp_path / "gt", "c1", [BOX, BOX, BOX, BOX, NAN, BOX])
    gt_txt(gt, "c2", [BOX, BOX, BOX, BOX])
    (gt / "labels.json").write_text(json.dumps({"c1": {"label": "person", "accept": ["person"]}}))
    runs = tmp_path / "runs"
    run_folder(
        runs / "video",
        str(gt / "c1" / "video.mp4"),
        {
            0: [(BOX, "person")],  # warm-up: not scored
            2: [(BOX, "person")],  # TP, right class
            3: [((20, 10, 40, 20), "person")],  # IoU 1/3: FP and FN
            4: [(BOX, "person")],  # target hidden (nan): FP
            5: [(BOX, "vehicle"), ((40, 25, 50, 35), "person")],  # TP wrong class + unannotated mover FP
        },
    )
    run_folder(runs / "video-2", str(gt / "c2" / "video.mp4"), {2: [], 3: [((40, 25, 50, 35), "person")]})
    return gt, runs


def test_gt_txt_layout_is_read_as_corner_boxes(two_clips):
    gt, _ = two_clips
    seqs = load_ground_truth(gt)
    assert list(seqs) == ["c1", "c2"] and seqs["c1"].kind == "box" and len(seqs["c1"]) == 6
    assert list(seqs["c1"].boxes[0]) == list(BOX)  # corners as written, not x,y,w,h
    assert seqs["c1"].boxes[4] is None


def test_recall_precision_class_accuracy_by_hand(two_clips, capsys):
    gt, runs = two_clips
    r = evaluate_run(gt, runs)
    c1, c2 = r.sequences
    assert (c1.name, c2.name) == ("c1", "c2") and not r.missing and not r.ignored
    # c1: scored frames 2-5; annotated 2, 3, 5 -> TP 2 (frames 2, 5), FN 1 (frame 3); FP: frame 3's
    # loose box, frame 4's box (target hidden) and frame 5's second mover.
    assert (c1.frames_scored, c1.gt_boxes, c1.tp, c1.fp, c1.fn) == (4, 3, 2, 3, 1)
    assert c1.box_recall == pytest.approx(2 / 3) and c1.box_precision == pytest.approx(2 / 5)
    assert c1.class_accuracy == pytest.approx(1 / 2)  # vehicle is not accepted for c1
    assert (c2.tp, c2.fp, c2.fn) == (0, 1, 2) and c2.box_recall == 0.0 and c2.class_accuracy is None
    assert r.box_recall == pytest.approx(2 / 5)  # micro: all annotated frames pooled
    assert r.mean_sequence_recall == pytest.approx((2 / 3 + 0) / 2)
    assert r.sequences_at_zero_recall == ["c2"]
    assert r.box_precision == pytest.approx(2 / 6) and r.class_accuracy == pytest.approx(1 / 2)
    assert r.J is None
    # --warmup 0 scores frame 0 too: one more TP for c1, one more FN for c2 (frames 0, 1)
    r0 = evaluate_run(gt, runs, warmup=0)
    assert (r0.sequences[0].tp, r0.sequences[0].fn) == (3, 2) and r0.sequences[1].fn == 4
    # the table: recall three ways and the precision warning
    assert main(["eval", "--gt", str(gt), "--pred", str(runs)]) == 0
    out = capsys.readouterr().out
    assert "recall: micro 0.400 (all annotated frames pooled), mean over sequences 0.333" in out
    assert "1 of 2 sequences at 0: c2" in out
    assert "warning: box ground truth annotates one target per clip" in out
    assert main(["eval", "--gt", str(gt), "--pred", str(runs), "--json"]) == 0
    out, err = capsys.readouterr()
    d = json.loads(out)
    assert "warning: box ground truth annotates one target per clip" in err
    assert d["mean_sequence_recall"] == pytest.approx(1 / 3, abs=1e-6)
    assert d["sequences_at_zero_recall"] == ["c2"]


def test_davis_output_has_no_box_warning(tmp_path, capsys):
    gt = davis_gt(tmp_path / "gt", "a", [BOX] * 3)
    pred = pred_masks(tmp_path / "pred", "a", [BOX] * 3)
    assert main(["eval", "--gt", str(gt), "--pred", str(pred)]) == 0
    out = capsys.readouterr().out
    assert "one target per clip" not in out and "recall: micro" not in out


def test_a_single_detect_folder_is_matched_by_its_input(two_clips, tmp_path):
    gt, runs = two_clips
    # the folder detect wrote, named anything: its summary's input is c1/video.mp4
    r = evaluate_run(gt, runs / "video")
    assert [s.name for s in r.sequences] == ["c1"] and r.missing == ["c2"]
    assert r.sequences[0].tp == 2
    # DAVIS: a detect folder over JPEGImages/480p/a, and a parent of such folders
    dgt = davis_gt(tmp_path / "dgt", "a", [BOX] * 4)
    davis_gt(dgt, "b", [BOX] * 4)
    one = run_folder(tmp_path / "out1", str(dgt / "JPEGImages" / "480p" / "a"), {2: [(BOX, "x")], 3: []})
    r = evaluate_run(dgt, one)
    assert [s.name for s in r.sequences] == ["a"] and (r.tp, r.fn) == (1, 1) and r.J == pytest.approx(0.5)
    parent = tmp_path / "parent"
    run_folder(parent / "first", str(tmp_path / "videos" / "b.mp4"), {2: [(BOX, "x")], 3: [(BOX, "x")]})
    run_folder(parent / "second", "a", {2: []})  # a relative input
    pred_masks(parent, "zzz", [BOX] * 2)  # no summary, no such sequence: ignored
    r = evaluate_run(dgt, parent)
    assert {s.name: s.tp for s in r.sequences} == {"a": 0, "b": 2} and r.ignored == ["zzz"]
    # no summary.json: the folder name still names the sequence (as before)
    assert evaluate_run(dgt, pred_masks(tmp_path / "plain", "b", [BOX] * 4)).J == 1.0


def test_two_folders_for_one_sequence(two_clips):
    gt, runs = two_clips
    run_folder(runs / "again", str(gt / "c2" / "video.mp4"), {2: [(BOX, "person")]})
    with pytest.raises(InputError, match="several results folders are for sequence 'c2'"):
        evaluate_run(gt, runs)
    # ... unless exactly one of them is named after it: that one is scored, the other ignored
    (runs / "again").rename(runs / "c2")
    r = evaluate_run(gt, runs)
    assert {s.name: s.tp for s in r.sequences}["c2"] == 1 and r.ignored == ["video-2"]


def test_input_names():
    assert input_names("data/bear.mp4") == ["bear", "data"]
    assert input_names("/x/JPEGImages/480p/bear/") == ["bear", "480p"]
    assert input_names("clips/biker/video.mp4") == ["video", "biker"]
    assert input_names("bear.mp4") == ["bear"]


def test_bad_gt_txt_lines_give_one_line(tmp_path, capsys):
    for n, (text, where) in enumerate((("1,2,3,4\n1,2,3\n", "gt.txt:2"), ("1,2,3,4\n5,5,4,9\n", "x2 <= x1"))):
        gt = tmp_path / f"gt{n}"
        (gt / "c").mkdir(parents=True)
        (gt / "c" / "gt.txt").write_text(text)
        run_folder(tmp_path / "r", "c/video.mp4", {2: []})
        assert main(["eval", "--gt", str(gt), "--pred", str(tmp_path / "r")]) != 0
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("motionscope: error:") and where in err[0], err


def test_gt_txt_that_would_shift_or_hide_frames_is_refused(tmp_path, capsys):
    cases = (
        ("1,2,3,4\n\n1,2,3,4\n", "gt.txt:2: empty line"),  # every later box one frame off
        ("1,2,3,4\nnan,2,3,4\n", "some values NaN"),  # half a box is not "hidden"
        ("", "gt.txt: empty"),  # scored nothing and exited 0
        ("1,2,3,4\n\x00\x00\x07\x00" * 20, "gt.txt: not a text file"),  # a 326-character line of escapes
        ("\n\n", "gt.txt: empty"),
    )
    for n, (text, where) in enumerate(cases):
        gt = tmp_path / f"gt{n}"
        (gt / "c").mkdir(parents=True)
        (gt / "c" / "gt.txt").write_text(text)
        run_folder(tmp_path / "r", "c/video.mp4", {2: []})
        assert main(["eval", "--gt", str(gt), "--pred", str(tmp_path / "r")]) == 2
        assert where in capsys.readouterr().err
    gt = tmp_path / "bom"
    gt_txt(gt, "c", [BOX] * 4)
    (gt / "c" / "gt.txt").write_bytes(
        "\ufeff".encode() + (gt / "c" / "gt.txt").read_bytes()
    )  # an editor's BOM
    (gt / "labels.json").write_bytes("\ufeff".encode() + json.dumps({"c": "person"}).encode())
    assert len(load_ground_truth(gt)["c"]) == 4
    # the labels are read too: the one matched box, labelled person, counts as right
    runs = run_folder(tmp_path / "rb" / "c", "c/video.mp4", {2: [(BOX, "person")], 3: [(BOX, "vehicle")]})
    (scored,) = evaluate_run(gt, runs.parent).sequences
    assert (scored.tp, scored.label_tp, scored.label_correct) == (2, 2, 1)


def test_a_single_clip_folder_as_ground_truth_gets_a_hint(tmp_path):
    gt = gt_txt(tmp_path / "gt", "c", [BOX] * 3)
    with pytest.raises(InputError, match=r"is one sequence \(gt.txt\): give the folder holding it"):
        load_ground_truth(gt / "c")


def test_box_ground_truth_is_checked_against_its_video(tmp_path, capsys):
    gt = gt_txt(tmp_path / "gt", "c", [BOX] * 6)
    write_video(str(gt / "c" / "video.mp4"), [np.zeros((40, 60, 3), np.uint8)] * 8)  # 60x40, 8 frames
    assert (load_ground_truth(gt)["c"].video_size, load_ground_truth(gt)["c"].video_frames) == ((60, 40), 8)
    runs = run_folder(
        tmp_path / "runs" / "c", str(gt / "c" / "video.mp4"), {k: [(BOX, "person")] for k in range(8)}
    )
    report = evaluate_run(gt, runs.parent)
    assert report.warnings == [
        f"{gt / 'c' / 'gt.txt'} has 6 line(s) but its video.mp4 has 8 frames",
        "c: 2 result frame(s) match none of the ground truth's 6 (past its end, or named otherwise), "
        "not scored",
    ]
    assert main(["eval", "--gt", str(gt), "--pred", str(runs.parent)]) == 0
    assert "warning: c: 2 result frame(s) match none" in capsys.readouterr().out
    # Results of another size (a scaled copy of the clip) are an error, as for mask ground truth.
    (runs / "detections.jsonl").write_text(frame_line(2, [(BOX, "person")], h=20, w=30) + "\n")
    with pytest.raises(InputError, match="is 30x20, but the video of c's ground truth is 60x40"):
        evaluate_run(gt, runs.parent)


def test_boxes_wholly_outside_the_video_frame_are_a_warning(tmp_path, capsys):
    # 60x40 video: the box of line 3 is right of the frame, that of line 5 above it; line 4 is partly in
    boxes = [BOX, BOX, (70, 10, 90, 20), (50, 30, 80, 60), (10, -30, 30, -5), BOX]
    gt = gt_txt(tmp_path / "gt", "c", boxes)
    write_video(str(gt / "c" / "video.mp4"), [np.zeros((40, 60, 3), np.uint8)] * 6)
    runs = run_folder(
        tmp_path / "runs" / "c", str(gt / "c" / "video.mp4"), {k: [(BOX, "person")] for k in range(6)}
    )
    report = evaluate_run(gt, runs.parent)
    assert report.warnings == [
        f"{gt / 'c' / 'gt.txt'}: 2 box(es) lie wholly outside the 60x40 video frame (line 3, 5); "
        "no result can match them"
    ]
    assert main(["eval", "--gt", str(gt), "--pred", str(runs.parent)]) == 0
    assert "lie wholly outside the 60x40 video frame" in capsys.readouterr().out


@pytest.mark.parametrize(
    "entry, message",
    [
        ({"accept": []}, "non-empty list"),
        ({"label": None}, "must be strings"),
        ({"label": ["person"]}, "must be strings"),
        ({"label": "person", "setting": "inside"}, "indoor or outdoor"),
    ],
)
def test_a_labels_entry_that_would_score_silently_wrong_is_refused(tmp_path, entry, message):
    from motionscope.evaluate.groundtruth import normalise_labels

    with pytest.raises(InputError, match=message):
        normalise_labels({"c": entry})


def test_a_label_no_detection_has_is_a_warning(capsys):
    from motionscope.evaluate.groundtruth import normalise_labels

    assert normalise_labels({"c": "persn"})["c"]["accept"] == {"persn"}
    assert "'c' names 'persn', which no detection is labelled" in capsys.readouterr().err


# ------------------------------------------------------------------------- batch over <clip>/video files
def test_batch_over_clip_folders_then_eval(tmp_path, monkeypatch, difference_profile):
    """batch names the folders after the clips, and eval scores each against its own clip."""
    monkeypatch.setattr("motionscope.batch.process_input", with_stand_in)
    data = tmp_path / "data"
    videos = []
    for n, clip in enumerate(("c1", "c2")):
        (data / clip).mkdir(parents=True)
        videos.append(data / clip / "video.avi")
        frames = []
        for t in range(8):  # a bright square moving right; c1's near the top, c2's near the bottom
            img = np.full((64, 96, 3), 60, np.uint8)
            img[4 + 36 * n : 24 + 36 * n, 10 + 4 * t : 30 + 4 * t] = 230
            frames.append(img)
        write_video(str(videos[-1]), frames)
    out = tmp_path / "out"
    result = run_batch([str(v) for v in videos], out, workers=1)
    assert [i.folder for i in result.items] == ["c1", "c2"]
    # Ground truth = each clip's own first predicted box: recall 1 when, and only when, each clip's
    # predictions are scored against that clip (the two clips' objects are in different places).
    for clip in ("c1", "c2"):
        boxes = []
        for line in (out / clip / "detections.jsonl").read_text().splitlines():
            dets = json.loads(line)["detections"]
            boxes.append(tuple(dets[0]["box"]) if dets else None)
        assert sum(b is not None for b in boxes[2:]) >= 3
        gt_txt(tmp_path / "gt", clip, boxes)
    swapped = tmp_path / "swapped"  # the same boxes filed under the other clip: nothing is found
    for a, b in (("c1", "c2"), ("c2", "c1")):
        (swapped / a).mkdir(parents=True)
        (swapped / a / "gt.txt").write_text((tmp_path / "gt" / b / "gt.txt").read_text())
    assert evaluate_run(swapped, out).box_recall == 0.0
    r = evaluate_run(tmp_path / "gt", out)
    assert [s.name for s in r.sequences] == ["c1", "c2"]
    assert all(s.box_recall == 1.0 for s in r.sequences)


# ------------------------------------------------------------------------------------------ real data
def test_real_moving_camera_boxes_oracle_and_a_detect_folder(tmp_path):
    root = require_data("moving-camera-boxes")
    gts = load_ground_truth(root)
    labels = json.loads((root / "labels.json").read_text())
    assert len(gts) == 15 and all(len(g) == 75 and g.kind == "box" for g in gts.values())
    # oracle predictions: the ground-truth box, labelled with the clip's label, in folders named like
    # an old batch (video, video-2, ...): every clip found, precision 1, every class right
    for n, (name, g) in enumerate(gts.items()):
        frames = {
            k: [] if b is None else [(tuple(float(v) for v in b), labels[name]["label"])]
            for k, b in enumerate(g.boxes)
        }
        run_folder(
            tmp_path / "oracle" / ("video" if n == 0 else f"video-{n + 1}"),
            str(root / name / "video.mp4"),
            frames,
            size=g.video_size,
        )
    r = evaluate_run(root, tmp_path / "oracle")
    assert len(r.sequences) == 15 and not r.missing and not r.ignored
    assert r.box_recall == 1.0 and r.box_precision == 1.0 and r.class_accuracy == 1.0
    annotated = sum(b is not None for g in gts.values() for b in g.boxes[2:])
    assert r.tp == annotated and r.mean_sequence_recall == 1.0 and r.sequences_at_zero_recall == []
    # a real detect run on a few frames of one clip, scored from its own folder
    clip = "biker"
    assert main(["detect", str(root / clip / "video.mp4"), "--out", str(tmp_path / "d"), "--end", "6",
                 "--quiet", "--no-recognition"]) == 0  # fmt: skip
    r = evaluate_run(root, tmp_path / "d")
    assert [s.name for s in r.sequences] == [clip] and r.sequences[0].frames_scored == 73
    assert r.sequences[0].fn >= 73 - 4  # frames 6.. have no predictions: missed
    assert not math.isnan(r.sequences[0].box_recall)


def test_setting_accuracy_per_clip_by_hand(tmp_path, capsys):
    """Each scored frame's scene.setting against labels.json's setting: frame share and majority per clip."""
    gt = gt_txt(tmp_path / "gt", "hall", [BOX] * 6)
    gt_txt(gt, "road", [BOX] * 6)
    (gt / "labels.json").write_text(
        json.dumps(
            {
                "hall": {"label": "person", "setting": "indoor"},
                "road": {"label": "vehicle", "setting": "outdoor"},
            }
        )
    )

    def frames(settings):
        lines = []
        for k, setting in enumerate(settings):
            record = json.loads(frame_line(k, [(BOX, "person")]))
            if setting is not None:
                record["scene"] = {"setting": setting}
            lines.append(json.dumps(record) + "\n")
        return "".join(lines)

    runs = tmp_path / "runs"
    for clip, said in [
        ("hall", ["indoor", "indoor", "indoor", "outdoor", "indoor", None]),  # frames 0-1 warm-up
        ("road", ["outdoor", "outdoor", "indoor", "indoor", "indoor", "outdoor"]),
    ]:
        (runs / clip).mkdir(parents=True)
        (runs / clip / "detections.jsonl").write_text(frames(said))
    report = evaluate_run(gt, runs)
    by_name = {s.name: s for s in report.sequences}
    assert by_name["hall"].setting_accuracy == pytest.approx(2 / 3)  # frames 2-4 rated; 5 has no scene
    assert by_name["hall"].setting_majority == "indoor"
    assert by_name["road"].setting_accuracy == pytest.approx(1 / 4)
    assert by_name["road"].setting_majority == "indoor"
    assert report.setting_sequences == (1, 2, ["road"])
    assert report.setting_accuracy == pytest.approx(3 / 7)
    assert main(["eval", "--gt", str(gt), "--pred", str(runs)]) == 0
    assert "1 of 2 sequences right by the majority of their frames, 0.429 of the frames; wrong: road" in (
        capsys.readouterr().out
    )
