"""Black bars (letterbox, pillarbox) are cut off before the profile and its results mapped back."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import motionscope as ms
from motionscope.letterbox import SETTLE_FRAMES, ActivePicture, find_bars
from motionscope.motion.tracking import box_iou
from motionscope.synthetic import make_sequence
from tests.conftest import davis_frames


def _picture(h: int = 120, w: int = 160, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(40, 250, (h, w, 3)).astype(np.uint8)


def _bars(image: np.ndarray, top: int, bottom: int, left: int, right: int, level: int = 0) -> np.ndarray:
    return cv2.copyMakeBorder(image, top, bottom, left, right, cv2.BORDER_CONSTANT, value=(level,) * 3)


def test_bars_are_found_on_each_side_and_a_frame_without_them_is_whole():
    picture = _picture()
    assert find_bars(picture.max(axis=2)) == (0, 0, 0, 0)
    assert find_bars(_bars(picture, 20, 30, 0, 0).max(axis=2)) == (0, 20, 0, 30)
    assert find_bars(_bars(picture, 0, 0, 40, 24, level=16).max(axis=2)) == (40, 0, 24, 0)
    assert find_bars(_bars(picture, 2, 2, 0, 0).max(axis=2)) == (0, 0, 0, 0)  # an encoder's black edge
    # One dark band alone (a night sky) is not a bar: bars come in pairs.
    assert find_bars(_bars(picture, 30, 0, 0, 0).max(axis=2)) == (0, 0, 0, 0)
    assert find_bars(_bars(picture, 30, 0, 20, 20).max(axis=2)) == (20, 0, 20, 0)
    # A frame black nearly all over is a fade, not a letterbox.
    assert find_bars(np.zeros((120, 160), np.uint8)) == (0, 0, 0, 0)
    fade = np.zeros((120, 160), np.uint8)
    fade[55:60, 70:90] = 200
    assert find_bars(fade) == (0, 0, 0, 0)


def test_the_ringing_of_a_coded_edge_counts_as_bar():
    framed = _bars(_picture(), 40, 40, 0, 0)
    coded = cv2.imdecode(cv2.imencode(".jpg", framed, [cv2.IMWRITE_JPEG_QUALITY, 70])[1], cv2.IMREAD_COLOR)
    top, bottom = find_bars(coded.max(axis=2))[1::2]
    assert 40 <= top <= 40 + 16 and 40 <= bottom <= 40 + 16
    picture = ActivePicture()
    x1, y1, x2, y2 = picture.update(coded)
    assert picture.cropped and (x1, x2) == (0, 160) and y1 == top + 2 and y2 == 200 - bottom - 2


def test_the_whole_frame_is_taken_again_when_content_shows_where_the_bars_were():
    picture = ActivePicture()
    first = _bars(_picture(), 30, 30, 0, 0)
    assert picture.update(first) == (0, 32, 160, 148) and not picture.changed
    assert picture.update(first) == (0, 32, 160, 148) and not picture.changed
    tilted = first.copy()
    tilted[:10] = 180  # a night sky that was black all over, now with the horizon in it
    assert picture.update(tilted) == (0, 0, 160, 180) and picture.changed
    assert picture.update(tilted) == (0, 0, 160, 180) and not picture.changed and not picture.cropped
    off = ActivePicture(enabled=False)
    assert off.update(first) == (0, 0, 160, 180) and not off.cropped


def test_bars_are_told_on_the_first_frame_with_content_when_a_film_opens_black_or_dim():
    framed = _bars(_picture(), 30, 30, 0, 0)
    dim = framed // 8
    dim[30:45] = 0  # a dark sky: in the dim opening its rows pass for bar
    picture = ActivePicture()
    assert picture.update(np.zeros_like(framed)) == (0, 0, 160, 180)  # black: no bars to tell yet
    # dim: its dark sky would pass for bar, and a dim picture's bars differ by a line from frame to
    # frame: looked at again, but only a frame with content changes the picture (one restart)
    assert picture.update(dim) == (0, 0, 160, 180) and not picture.changed
    assert picture.update(framed) == (0, 32, 160, 148) and picture.changed  # lit: the engine restarts
    assert picture.update(framed) == (0, 32, 160, 148) and not picture.changed  # and keeps them
    # a video dark all through keeps what it found after SETTLE_FRAMES frames
    night = ActivePicture()
    for _ in range(SETTLE_FRAMES):
        night.update(dim)
    kept = night.rect
    assert night.update(framed) == kept and not night.changed


def test_a_letterboxed_clip_fading_in_from_black_is_cropped_once_it_lights_up():
    seq = make_sequence(16, size=(160, 120), motion="pan", seed=3)
    frames = [_bars(f, 30, 30, 0, 0) for f in seq.frames]
    gains = np.r_[np.zeros(2), np.linspace(0.1, 1, 4), np.ones(10)]
    faded = [(f * g).astype(np.uint8) for f, g in zip(frames, gains, strict=True)]
    as_is, fading = _detect(frames), _detect(faded)
    # once lit, the picture is the letterbox's, as without the fade: the object boxed inside it
    for a, b in zip(as_is[6:], fading[6:], strict=True):
        assert b.camera.diagnostics["working_size"] == a.camera.diagnostics["working_size"] == [160, 116]
        assert len(b.detections) == len(a.detections) == 1
        assert box_iou(b.detections[0].box, a.detections[0].box) >= 0.7
        assert 30 <= b.detections[0].box[1] and b.detections[0].box[3] <= 150


def _detect(frames, **options):
    return list(ms.detect(frames, recognise=False, **options))


def test_a_letterboxed_clip_gives_the_results_of_its_picture_on_the_whole_frame():
    seq = make_sequence(12, size=(320, 240), motion="pan", seed=1)
    framed = [_bars(f, 40, 40, 0, 0) for f in seq.frames]
    # The profile sees rows 42-277 of the framed clip: the picture less the 2 lines next to each bar.
    plain, boxed = _detect([f[2:238] for f in seq.frames]), _detect(framed)
    assert {(r.width, r.height) for r in boxed} == {(320, 320)}
    assert sum(len(r.detections) for r in boxed) >= 8
    for a, b in zip(plain, boxed, strict=True):
        assert len(a.detections) == len(b.detections)
        for da, db in zip(a.detections, b.detections, strict=True):
            assert db.box == pytest.approx((da.box[0], da.box[1] + 42, da.box[2], da.box[3] + 42))
            assert db.mask.shape == da.mask.shape
        if a.mask is not None:
            assert b.mask.shape == (320, 320) and not b.mask[:42].any() and not b.mask[278:].any()
            assert np.array_equal(b.mask[42:278], a.mask)
        # The camera model maps a picture point shifted onto the frame as it maps the point itself.
        ta, tb = np.asarray(a.camera.transform), np.asarray(b.camera.transform)
        for x, y in ((10.0, 20.0), (300.0, 200.0)):
            pa = ta @ (x, y, 1.0)
            pb = tb @ (x, y + 42, 1.0)
            assert pb[:2] / pb[2] == pytest.approx(pa[:2] / pa[2] + (0, 42), abs=1e-6)
    # Every box lies on the picture; --keep-bars (crop_bars=False) runs the profile on the whole frame.
    assert all(42 <= d.box[1] and d.box[3] <= 278 for r in boxed for d in r.detections)
    kept = _detect(framed, crop_bars=False)
    assert [len(r.detections) for r in kept] != [] and kept[5].to_dict() != boxed[5].to_dict()


def test_content_appearing_in_the_bars_restarts_the_profile_on_the_whole_frame_without_error():
    seq = make_sequence(10, size=(320, 240), motion="pan", seed=2)
    framed = [_bars(f, 40, 40, 0, 0) for f in seq.frames]
    framed[6][:30] = 200
    framed[7][:30] = 200
    results = _detect(framed)
    assert [r.frame_index for r in results] == list(range(10))
    assert {(r.width, r.height) for r in results} == {(320, 320)}


def test_a_letterboxed_davis_clip_has_no_boxes_on_the_bars_edges():
    frames, boxes = davis_frames("tennis", 30)
    framed = [_bars(f, 80, 80, 0, 0) for f in frames]
    truth = np.array([(x1, y1 + 80, x2, y2 + 80) for x1, y1, x2, y2 in boxes], float)

    def hits_and_false(results):
        hits = false = 0
        for r, gt in zip(results, truth, strict=True):
            if r.detections:
                iou = box_iou(gt[None], np.array([d.box for d in r.detections], float))[0]
                hits += int(iou.max() >= 0.5)
                false += int((iou < 0.5).sum())
        return hits, false

    kept_hits, kept_false = hits_and_false(ms.detect(framed, crop_bars=False))
    hits, false = hits_and_false(ms.detect(framed))
    # Measured: 21 found and 15 false boxes with the bars (most along the bottom bar's edge), 25 and 3.
    assert hits >= kept_hits and false <= kept_false / 2, (kept_hits, kept_false, hits, false)
