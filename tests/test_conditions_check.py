"""scripts/conditions_check.py: the conditions move a frame's ground truth with the frame."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "conditions_check.py"


@pytest.fixture(scope="module")
def conditions():
    spec = importlib.util.spec_from_file_location("conditions_check", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _bright_box(image: np.ndarray) -> tuple[int, int, int, int]:
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    ys, xs = np.nonzero(gray > 127)
    return int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())


def _davis_like(root: Path, n: int, pan: int = 0, name: str = "square") -> None:
    """``n`` frames of a white 50-px square moving right 5 px a frame, with its masks, in a DAVIS
    layout: on noise new every frame, or (``pan`` > 0) on a textured world a camera pans over by
    ``pan`` px a frame."""
    from motionscope.synthetic import textured_image

    rng = np.random.default_rng(0)
    world = textured_image(240, 320 + pan * n, np.random.default_rng(5)) if pan else None
    (root / "JPEGImages/480p" / name).mkdir(parents=True)
    (root / "Annotations/480p" / name).mkdir(parents=True)
    for k in range(n):
        if world is None:
            frame = rng.integers(20, 90, (240, 320, 3)).astype(np.uint8)
        else:
            frame = world[:, pan * k : pan * k + 320].copy()
        mask = np.zeros((240, 320), np.uint8)
        x = 100 + 5 * k
        frame[100:150, x : x + 50] = 255
        mask[100:150, x : x + 50] = 255
        cv2.imwrite(str(root / f"JPEGImages/480p/{name}/{k:05d}.jpg"), frame, [cv2.IMWRITE_JPEG_QUALITY, 95])
        cv2.imwrite(str(root / f"Annotations/480p/{name}/{k:05d}.png"), mask)
    (root / "labels.json").write_text(json.dumps({name: {"label": "other"}}))


@pytest.mark.parametrize("name", ["shake", "jitter", "zoom"])
def test_a_camera_condition_moves_each_mask_as_its_frame(conditions, tmp_path, name):
    _davis_like(tmp_path / "in", 12)
    conditions.write_condition(tmp_path / "in", tmp_path / "out", name)
    frames = sorted((tmp_path / "out/JPEGImages/480p/square").glob("*.jpg"))
    masks = sorted((tmp_path / "out/Annotations/480p/square").glob("*.png"))
    assert len(frames) == len(masks) == 12
    shifts = []
    for k, (f, m) in enumerate(zip(frames, masks, strict=True)):
        frame_box = _bright_box(cv2.imread(str(f)))
        mask_box = _bright_box(cv2.imread(str(m), cv2.IMREAD_GRAYSCALE))
        assert np.abs(np.subtract(frame_box, mask_box)).max() <= 2, f"frame {k}: {frame_box} vs {mask_box}"
        drawn = (100 + 5 * k, 100, 149 + 5 * k, 149)
        shifts.append(tuple(np.subtract(frame_box, drawn)))
    # The camera moved or scaled the picture (the square is not as it was drawn), not by one offset.
    assert len(set(shifts)) > 3


def test_dropped_frames_leave_out_one_frame_in_ten(conditions, tmp_path):
    _davis_like(tmp_path / "in", 20)
    conditions.write_condition(tmp_path / "in", tmp_path / "out", "dropped-frames")
    masks = sorted((tmp_path / "out/Annotations/480p/square").glob("*.png"))
    assert len(masks) == 18
    # Frames 9 and 19 are gone: the square jumps 10 px where frame 9 was left out, 5 px elsewhere.
    lefts = [_bright_box(cv2.imread(str(m), cv2.IMREAD_GRAYSCALE))[0] for m in masks]
    steps = np.diff(lefts)
    assert list(np.flatnonzero(steps == 10)) == [8]
    assert (np.delete(steps, 8) == 5).all()


def test_tripod_takes_the_camera_motion_out(conditions, tmp_path):
    _davis_like(tmp_path / "in", 30, pan=4, name="pan")
    conditions.write_condition(tmp_path / "in", tmp_path / "out", "tripod")
    conditions.write_condition(tmp_path / "in", tmp_path / "moving", "segments")
    labels = json.loads((tmp_path / "out/labels.json").read_text())
    assert list(labels) == ["pan-00"]  # 30 frames: one segment of 25, the last 5 too short
    for root, still in ((tmp_path / "out", True), (tmp_path / "moving", False)):
        frames = [cv2.imread(str(f), 0) for f in sorted((root / "JPEGImages/480p/pan-00").glob("*.jpg"))]
        masks = [cv2.imread(str(m), 0) for m in sorted((root / "Annotations/480p/pan-00").glob("*.png"))]
        assert len(frames) == len(masks) == 25
        assert frames[0].shape == masks[0].shape and frames[0].shape[1] < 320  # cropped to the common view
        for k in range(1, 25):
            background = (masks[k] == 0) & (masks[k - 1] == 0)
            change = np.abs(frames[k].astype(int) - frames[k - 1].astype(int))[background].mean()
            assert (change < 6) == still, f"frame {k}: background changed by {change:.1f} levels"
            assert (
                frames[k][cv2.erode(masks[k], np.ones((3, 3), np.uint8)) > 0].min() > 230
            )  # the mask on the square


def _clip_like(root: Path, n: int) -> None:
    """A box clip (``video.mp4`` and ``gt.txt``, as moving-camera-boxes): a white 50-px square moving
    right 5 px a frame on dark noise, its box per frame, the last frame's box NaN (not visible)."""
    rng = np.random.default_rng(0)
    (root / "clip").mkdir(parents=True)
    writer = cv2.VideoWriter(str(root / "clip/video.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 25, (320, 240))
    lines = []
    for k in range(n):
        frame = rng.integers(20, 60, (240, 320, 3)).astype(np.uint8)
        x = 100 + 5 * k
        frame[100:150, x : x + 50] = 255
        writer.write(frame)
        lines.append("nan,nan,nan,nan" if k == n - 1 else f"{x},100,{x + 50},150")
    writer.release()
    (root / "clip/gt.txt").write_text("\n".join(lines) + "\n")
    (root / "labels.json").write_text(json.dumps({"clip": {"label": "other"}}))


@pytest.mark.parametrize("name", ["flip", "sideways", "letterbox", "pillarbox", "360p", "shake"])
def test_a_condition_that_moves_the_picture_moves_each_box_of_a_box_clip(conditions, tmp_path, name):
    _clip_like(tmp_path / "in", 8)
    conditions.write_condition(tmp_path / "in", tmp_path / "out", name)
    lines = (tmp_path / "out/clip/gt.txt").read_text().split()
    capture = cv2.VideoCapture(str(tmp_path / "out/clip/video.mp4"))
    for k, line in enumerate(lines):
        ok, frame = capture.read()
        assert ok, f"frame {k} missing"
        if k == len(lines) - 1:
            assert line == "nan,nan,nan,nan"
            continue
        x1, y1, x2, y2 = (float(v) for v in line.split(","))
        bright = _bright_box(frame)  # inclusive ends
        assert np.abs(np.subtract(bright, (x1, y1, x2 - 1, y2 - 1))).max() <= 3, (
            f"frame {k}: {line} vs {bright}"
        )
    assert (tmp_path / "out/labels.json").is_file()


def test_a_moved_box_keeps_its_size_and_a_box_off_the_frame_stays_off_it(conditions):
    flip = conditions.CONDITIONS["flip"][1]
    assert conditions._moved_box_line("10.4,20.6,30.4,40.6", flip, (100, 200)) == "170,21,190,41"
    assert conditions._moved_box_line("-50,-50,-10,-10", flip, (100, 200)) == "nan,nan,nan,nan"
    assert conditions._moved_box_line("190;90;230;130", flip, (100, 200)) == "0,90,10,100"  # clipped
    assert conditions._moved_box_line("30,10,20,20", flip, (100, 200)) == "30,10,20,20"  # eval refuses it


def test_lossless_writes_the_decoded_frames_exactly(conditions, tmp_path):
    # With --lossless only the condition differs from the data: "normal" is the decoded frames.
    _clip_like(tmp_path / "in", 5)
    conditions.write_condition(tmp_path / "in", tmp_path / "out", "normal", lossless=True)
    written = sorted((tmp_path / "out/clip").glob("*.png"))
    capture = cv2.VideoCapture(str(tmp_path / "in/clip/video.mp4"))
    assert len(written) == 5 and not (tmp_path / "out/clip/video.mp4").exists()
    for path in written:
        ok, frame = capture.read()
        assert ok and np.array_equal(cv2.imread(str(path)), frame), path.name
    lines = (tmp_path / "out/clip/gt.txt").read_text().split()
    assert lines == (tmp_path / "in/clip/gt.txt").read_text().split()


def test_a_box_clip_with_a_corrupt_frame_keeps_each_box_with_its_frame(conditions, tmp_path):
    # The frames were counted as they came: after a frame the decoder skips, every later frame got
    # the box line of the frame before it.
    from motionscope.synthetic import make_sequence, write_video
    from tests.test_reliability import corrupt_mjpeg_frames

    clip = tmp_path / "data" / "clip"
    clip.mkdir(parents=True)
    avi = tmp_path / "clip.avi"  # MJPG, whose frames can be corrupted one by one; read by content
    write_video(str(avi), make_sequence(12, size=(160, 120), motion="pan", seed=4).frames)
    corrupt_mjpeg_frames(avi, [4])
    avi.rename(clip / "video.mp4")
    lines = [f"{k},{k},{k + 20},{k + 20}" for k in range(12)]
    (clip / "gt.txt").write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    conditions.write_condition(tmp_path / "data", out, "normal", lossless=True)
    assert (out / "clip/gt.txt").read_text().splitlines() == [line for k, line in enumerate(lines) if k != 4]
    assert len(list((out / "clip").glob("*.png"))) == 11
