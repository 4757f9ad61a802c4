"""Object-class accuracy on ground-truth boxes (motionscope.evaluate.classes; thesis 3.9-3.9.1, 4.3)."""

from __future__ import annotations

import dataclasses
import json

import cv2
import numpy as np
import pytest

from motionscope.errors import InputError
from motionscope.evaluate.classes import (
    evaluate_object_classes,
    format_class_report,
    ground_truth_motion,
    main,
)

from .conftest import require_data


def _write_davis(root, sequences):
    """A tiny DAVIS-like folder: per sequence, frames with a white box annotation at a known place."""
    labels = {}
    for name, (label, accept, frames) in sequences.items():
        img_dir = root / "JPEGImages" / "480p" / name
        ann_dir = root / "Annotations" / "480p" / name
        img_dir.mkdir(parents=True)
        ann_dir.mkdir(parents=True)
        for k in range(frames):
            frame = np.full((48, 64, 3), 90, np.uint8)
            mask = np.zeros((48, 64), np.uint8)
            if not (name == "gap" and k == 1):  # frame 1 of "gap" has the object out of view
                mask[10:30, 20 + k : 30 + k] = 255
            cv2.imwrite(str(img_dir / f"{k:05d}.jpg"), frame)
            cv2.imwrite(str(ann_dir / f"{k:05d}.png"), mask)
        labels[name] = {"label": label, "accept": accept, "setting": "outdoor"}
    (root / "labels.json").write_text(json.dumps(labels), encoding="utf-8")


class _ByWidth:
    """Stand-in recogniser: 'person' for boxes narrower than 10.5 px, else 'vehicle'; records boxes."""

    def __init__(self, seen):
        self.seen = seen

    def recognise(self, frame, detections, camera):
        det = detections[0]
        self.seen.append(det.box)
        width = det.box[2] - det.box[0]
        return [dataclasses.replace(det, label="person" if width < 10.5 else "vehicle")], {}


def test_counts_accepted_labels_per_sequence_and_overall(tmp_path):
    _write_davis(
        tmp_path,
        {
            "walker": ("person", ["person"], 4),
            "rider": ("vehicle", ["vehicle", "person"], 4),
            "car": ("vehicle", ["vehicle"], 2),
        },
    )
    seen = []
    result = evaluate_object_classes(tmp_path, step=1, recogniser_factory=lambda: _ByWidth(seen))
    by_name = {s.name: s for s in result.sequences}
    # Every box is 10 px wide (exclusive end), so the stand-in says "person" everywhere.
    assert (by_name["walker"].correct, by_name["walker"].frames) == (4, 4)
    assert (by_name["rider"].correct, by_name["rider"].frames) == (4, 4)  # person is accepted too
    assert (by_name["car"].correct, by_name["car"].frames) == (0, 2)
    assert result.correct == 8 and result.frames == 10
    assert result.accuracy == pytest.approx(0.8)
    assert result.mean_sequence_accuracy == pytest.approx((1 + 1 + 0) / 3)
    assert seen[0] == (20.0, 10.0, 30.0, 30.0)  # the ground-truth mask's bounding box, exclusive end
    held_out = result.subset(["walker", "car"])
    assert held_out.correct == 4 and held_out.frames == 6
    report = format_class_report(result)
    assert "car" in report and "overall 8/10 = 0.800" in report


def test_step_and_empty_masks(tmp_path):
    _write_davis(tmp_path, {"gap": ("person", ["person"], 5)})
    result = evaluate_object_classes(tmp_path, step=1, recogniser_factory=lambda: _ByWidth([]))
    assert result.frames == 4  # the frame with no object is not scored
    result = evaluate_object_classes(tmp_path, step=2, recogniser_factory=lambda: _ByWidth([]))
    assert result.frames == 3  # frames 0, 2, 4


def test_bad_inputs_raise_input_error(tmp_path):
    with pytest.raises(InputError):
        evaluate_object_classes(tmp_path)  # no labels.json
    _write_davis(tmp_path, {"walker": ("person", ["person"], 2)})
    with pytest.raises(InputError):
        evaluate_object_classes(tmp_path, sequences=["nope"])
    with pytest.raises(InputError):
        evaluate_object_classes(tmp_path, step=0)
    assert main(["--data", str(tmp_path), "--sequences", "nope"]) == 2


def test_real_recogniser_on_synthetic_folder_runs_end_to_end(tmp_path, capsys):
    _write_davis(tmp_path, {"walker": ("person", ["person"], 3)})
    assert main(["--data", str(tmp_path), "--step", "1"]) == 0
    out = capsys.readouterr().out
    assert "walker" in out and "overall" in out and "/3 =" in out


def test_real_davis_subset_heuristics():
    root = require_data("davis2016-train", "labels.json").parent
    result = evaluate_object_classes(root, step=10, sequences=["bus", "surf"])
    # Large bus on the road and a surfer on water: both are easy cases for the case base.
    assert result.frames >= 12
    assert result.accuracy is not None and result.accuracy >= 0.8


def _textured(shape, seed):
    rng = np.random.default_rng(seed)
    return cv2.GaussianBlur(rng.integers(0, 255, shape, dtype=np.uint8), (0, 0), 2.0)


def test_ground_truth_motion_is_the_objects_flow_minus_the_backgrounds():
    # A textured background panning 3 px right and a textured square moving 8 px left on it: the own
    # motion is -11 px in x and the camera shift 3 px. The dense flow blurs the object's border into
    # the background, so its mean comes out some 10 % short.
    bg0 = _textured((240, 320), 1)
    obj = _textured((100, 100), 2)
    frame0 = bg0.copy()
    frame1 = np.roll(bg0, 3, axis=1).copy()
    frame0[70:170, 110:210] = obj
    frame1[70:170, 102:202] = obj
    mask = np.zeros((240, 320), np.uint8)
    mask[70:170, 110:210] = 255
    to_bgr = lambda g: cv2.cvtColor(g, cv2.COLOR_GRAY2BGR)  # noqa: E731
    (dx, dy), shift = ground_truth_motion(to_bgr(frame0), to_bgr(frame1), mask)
    assert shift == pytest.approx(3.0, abs=0.5)
    assert dx == pytest.approx(-11.0, abs=2.0) and abs(dy) < 1.0
    # Read backwards from the next frame (the last frame of a sequence) it is the same motion.
    mask1 = np.zeros_like(mask)
    mask1[70:170, 102:202] = 255
    (bdx, _), bshift = ground_truth_motion(to_bgr(frame1), to_bgr(frame0), mask1, forward=False)
    assert bdx == pytest.approx(-11.0, abs=2.0) and bshift == pytest.approx(3.0, abs=0.5)


class _Speeds:
    """Stand-in recogniser that records the motion and camera shift it is given."""

    def __init__(self, seen):
        self.seen = seen

    def recognise(self, frame, detections, camera):
        self.seen.append((detections[0].motion, camera.shift))
        return [dataclasses.replace(detections[0], label="person")], {}


def test_motion_option_passes_measured_motion_to_the_recogniser(tmp_path):
    # The test folder's object moves 1 px right per frame on a flat background.
    _write_davis(tmp_path, {"walker": ("person", ["person"], 3)})
    seen = []
    evaluate_object_classes(tmp_path, step=1, recogniser_factory=lambda: _Speeds(seen))
    assert seen == [((0.0, 0.0), 0.0)] * 3  # without the option: no motion, as before
    seen.clear()
    result = evaluate_object_classes(tmp_path, step=1, recogniser_factory=lambda: _Speeds(seen), motion=True)
    assert len(seen) == 3 and result.motion
    assert all(np.isfinite(m).all() and np.isfinite(s) for m, s in seen)
    assert "with ground-truth motion" in format_class_report(result)


def test_sequences_given_as_videos_are_read_by_frame_index(tmp_path):
    # davis2016-train-more layout: Videos/<seq>.mp4 and Annotations/480p/<seq>/%05d.png, no JPEG folder.
    seq, n, size = "clip", 4, (64, 48)
    ann = tmp_path / "Annotations" / "480p" / seq
    ann.mkdir(parents=True)
    (tmp_path / "Videos").mkdir()
    writer = cv2.VideoWriter(
        str(tmp_path / "Videos" / f"{seq}.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 10, size
    )
    for k in range(n):
        frame = np.full((size[1], size[0], 3), 40 * k, np.uint8)
        writer.write(frame)
        mask = np.zeros((size[1], size[0]), np.uint8)
        mask[10:30, 5 + k : 25 + k] = 255
        cv2.imwrite(str(ann / f"{k:05d}.png"), mask)
    writer.release()
    (tmp_path / "labels.json").write_text(json.dumps({seq: {"label": "person", "accept": ["person"]}}))
    seen = []

    class _Brightness:
        def recognise(self, frame, detections, camera):
            seen.append(int(frame.mean()))
            return [dataclasses.replace(d, label="person") for d in detections], {}

    result = evaluate_object_classes(tmp_path, step=1, recogniser_factory=_Brightness)
    assert result.frames == n and result.correct == n
    # Frame k is the video's k-th frame (brightness 40 k), not a repeat of one frame.
    assert [round(b / 40) for b in seen] == list(range(n))


def test_clips_with_one_box_per_frame_are_scored_on_their_boxes(tmp_path):
    # moving-camera-boxes layout: <clip>/video.mp4 and <clip>/gt.txt (x1,y1,x2,y2 or nan where hidden).
    clip, n, size = "drone", 4, (64, 48)
    (tmp_path / clip).mkdir()
    writer = cv2.VideoWriter(str(tmp_path / clip / "video.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 10, size)
    lines = []
    for k in range(n):
        writer.write(np.full((size[1], size[0], 3), 40 * k, np.uint8))
        lines.append("nan,nan,nan,nan" if k == 2 else f"{5 + k},10,{25 + k},30")
    writer.release()
    (tmp_path / clip / "gt.txt").write_text("\n".join(lines) + "\n")
    (tmp_path / "labels.json").write_text(json.dumps({clip: {"label": "vehicle", "accept": ["vehicle"]}}))
    seen = []

    class _Boxes:
        def recognise(self, frame, detections, camera):
            seen.append((round(frame.mean() / 40), detections[0].box))
            return [dataclasses.replace(d, label="vehicle") for d in detections], {}

    result = evaluate_object_classes(tmp_path, step=1, recogniser_factory=_Boxes, motion=True)
    assert result.frames == 3 and result.correct == 3  # the hidden frame is not scored
    assert seen == [(0, (5.0, 10.0, 25.0, 30.0)), (1, (6.0, 10.0, 26.0, 30.0)), (3, (8.0, 10.0, 28.0, 30.0))]
