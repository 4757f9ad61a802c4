"""Pixels fixed to the image while the camera moves (:class:`ImageFixedPixels`), on arrays made here."""

from __future__ import annotations

import numpy as np

from motionscope.motion.image_fixed import ImageFixedPixels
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
