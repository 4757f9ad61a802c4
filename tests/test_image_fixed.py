"""Pixels fixed to the image while the camera moves (:class:`ImageFixedPixels`, :class:`FineFixedPixels`),
on arrays made here."""

from __future__ import annotations

import cv2
import numpy as np

from motionscope.motion.image_fixed import FineFixedPixels, ImageFixedPixels
from motionscope.synthetic import textured_image


def _pair(scene: np.ndarray, t: int, shift: int, patch: np.ndarray | None):
    """Frame t of a scene scrolling ``shift`` px/frame, with ``patch`` pasted at a fixed place."""
    frame = np.roll(scene, -shift * t, axis=1).copy()
    if patch is not None:
        frame[20:44, 40:100] = patch
    return frame


def test_a_patch_that_stays_put_while_the_scene_scrolls_becomes_fixed_after_min_frames():
    rng = np.random.default_rng(0)
    scene = textured_image(144, 512, rng)[..., 1]
    patch = textured_image(24, 60, rng, tint=(250, 250, 250))[..., 1]
    model = ImageFixedPixels(min_frames=10)
    masks = []
    for t in range(1, 16):
        current, reference = _pair(scene, t, 3, patch), _pair(scene, t - 1, 3, patch)
        # The reference warped by the camera: the scene moved 3 px left, the patch with it.
        camera_reference = np.roll(reference, -3, axis=1)
        masks.append(model.update(current, reference, camera_reference))
    assert not masks[8].any()  # nine pairs: not yet
    fixed = masks[-1]
    # The patch (its flattest spots, never tested, may stay out) and a rim of a few px.
    assert fixed[20:44, 40:100].mean() >= 0.9
    assert fixed.mean() < 0.06  # nothing of the scrolling scene
    assert not fixed[:, 150:].any()


def test_nothing_is_tested_without_a_camera_model_and_a_patch_that_changes_is_forgotten():
    rng = np.random.default_rng(1)
    scene = textured_image(144, 512, rng)[..., 1]
    patch = textured_image(24, 60, rng, tint=(250, 250, 250))[..., 1]
    model = ImageFixedPixels(min_frames=5, memory=10)
    for t in range(1, 20):
        current, reference = _pair(scene, t, 3, patch), _pair(scene, t - 1, 3, patch)
        assert not model.update(current, reference, reference).any()  # no camera model: no test
    fixed = None
    for t in range(1, 12):
        current, reference = _pair(scene, t, 3, patch), _pair(scene, t - 1, 3, patch)
        fixed = model.update(current, reference, np.roll(reference, -3, axis=1))
    assert fixed is not None and fixed[20:44, 40:100].mean() >= 0.9
    for t in range(12, 40):  # the caption goes: the scene scrolls through its place too
        current, reference = _pair(scene, t, 3, None), _pair(scene, t - 1, 3, None)
        fixed = model.update(current, reference, np.roll(reference, -3, axis=1))
    assert not fixed.any()


def _with_text(frame: np.ndarray) -> np.ndarray:
    """``frame`` with a clock's thin white digits (2-px strokes on a 4-px black outline) at the top right."""
    out = frame.copy()
    for colour, thickness in ((0, 4), (255, 2)):
        cv2.putText(out, "12:00:00", (560, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.8, colour, thickness, cv2.LINE_AA)
    return out


def test_thin_text_is_fixed_at_the_frames_own_size_where_the_working_size_sees_none_of_it():
    rng = np.random.default_rng(2)
    scene = textured_image(360, 640 + 5 * 60, rng)[..., 1]
    work = (160, 90)  # a quarter of the frame, as the default working size of 640x360

    def frame(t: int) -> np.ndarray:
        return _with_text(scene[:, 5 * t : 5 * t + 640])

    coarse, fine = ImageFixedPixels(min_frames=10), FineFixedPixels()
    text = np.zeros((360, 640), bool)
    text[8:40, 556:690] = _with_text(np.full((360, 640), 128, np.uint8))[8:40, 556:690] != 128
    fixed_coarse = fixed_fine = None
    for t in range(1, 60):
        current, reference = frame(t), frame(t - 1)
        small = [cv2.resize(f, work, interpolation=cv2.INTER_AREA) for f in (current, reference)]
        fixed_coarse = coarse.update(small[0], small[1], np.roll(small[1], -1, axis=1))
        fixed_fine = fine.update(current, (-5.0, 0.0), work)
    assert fixed_coarse is not None and not fixed_coarse.any()  # 2-px strokes among the moving scene
    assert fixed_fine is not None
    # The working pixels holding the text's strokes are fixed, and nothing of the scrolling scene.
    on_text = cv2.resize(text.view(np.uint8), work, interpolation=cv2.INTER_AREA) > 0
    assert fixed_fine[on_text].mean() >= 0.8
    assert not fixed_fine[~cv2.dilate(on_text.view(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)].any()


def test_the_fine_test_waits_for_camera_motion_and_forgets_text_that_goes():
    rng = np.random.default_rng(3)
    scene = textured_image(360, 640 + 5 * 120, rng)[..., 1]
    fine = FineFixedPixels(min_tests=4)
    still = _with_text(scene[:, :640])
    for _ in range(40):  # a still camera: nothing can be told, nothing is fixed
        assert fine.update(still, (0.0, 0.0), (160, 90)) is None
    fixed = None
    for t in range(1, 30):
        fixed = fine.update(_with_text(scene[:, 5 * t : 5 * t + 640]), (-5.0, 0.0), (160, 90))
    assert fixed is not None and fixed[:10, 138:].any()
    for t in range(30, 110):  # the clock is switched off: the scene scrolls through its place
        fixed = fine.update(scene[:, 5 * t : 5 * t + 640], (-5.0, 0.0), (160, 90))
    assert fixed is not None and not fixed.any()
