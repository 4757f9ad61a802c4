"""Camera shift (thesis 3.4): known translations are recovered as shift length, angle and direction."""

from __future__ import annotations

import sys

import cv2
import numpy as np
import pytest

from motionscope.results import CameraMotion
from motionscope.thesis.camera import (
    apply_transform,
    camera_shift_from_matches,
    direction_word,
    estimate_camera_shift,
    to_camera_motion,
)


def _keypoint_stage():
    """The keypoint stage, or a cv2.SIFT stand-in while that module is not written yet."""
    try:
        from motionscope.thesis import keypoints

        return keypoints
    except ImportError:
        pass
    import types

    shim = types.ModuleType("motionscope.thesis.keypoints")

    class Keypoints:
        def __init__(self, kps):
            self.kps = kps
            self.xy = np.array([k.pt for k in kps], np.float32).reshape(-1, 2)

    def detect_keypoints(gray, method="surf", *, max_points=None, threshold=None, upright=True, mask=None):
        return Keypoints(cv2.SIFT_create(nfeatures=max_points or 0).detect(gray, mask))

    def describe_keypoints(gray, keypoints, method=None):
        kps, desc = cv2.SIFT_create().compute(gray, keypoints.kps)
        return Keypoints(kps), desc

    def match_descriptors(d1, d2, ratio=0.8, cross_check=False):
        pairs = [
            (a.queryIdx, a.trainIdx)
            for a, b in cv2.BFMatcher(cv2.NORM_L2).knnMatch(d1, d2, k=2)
            if a.distance < ratio * b.distance
        ]
        return np.array(pairs, np.int64).reshape(-1, 2)

    shim.Keypoints = Keypoints
    shim.detect_keypoints = detect_keypoints
    shim.describe_keypoints = describe_keypoints
    shim.match_descriptors = match_descriptors
    sys.modules["motionscope.thesis.keypoints"] = shim
    return shim


def _texture(h=360, w=640, seed=0):
    rng = np.random.default_rng(seed)
    img = np.zeros((h, w), np.float32)
    for cell, weight in ((32, 0.5), (8, 0.3), (3, 0.2)):
        small = rng.random((h // cell + 1, w // cell + 1)).astype(np.float32)
        img += weight * cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)
    return cv2.normalize(img, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)


def test_known_translation_is_recovered_from_keypoints():
    stage = _keypoint_stage()
    big = _texture(400, 700)
    dx, dy = 7, -4
    frame1 = big[20:380, 30:670]
    frame2 = big[20 - dy : 380 - dy, 30 - dx : 670 - dx]  # content moves by (+7, -4)
    kp1 = stage.detect_keypoints(frame1, "surf", max_points=400)
    kp1, d1 = stage.describe_keypoints(frame1, kp1)
    kp2 = stage.detect_keypoints(frame2, "surf", max_points=400)
    kp2, d2 = stage.describe_keypoints(frame2, kp2)
    shift = estimate_camera_shift(kp1, d1, kp2, d2)
    assert shift.shift == round(np.hypot(dx, dy))  # 8
    assert shift.angle == round(np.degrees(np.arctan2(dy, dx)))  # -30
    assert shift.direction == "up-right"
    assert shift.reliable and shift.inliers >= 20
    np.testing.assert_allclose(shift.transform[:2, 2], [dx, dy], atol=0.5)


def test_matches_with_outliers_give_mode_and_inliers():
    rng = np.random.default_rng(1)
    p1 = rng.uniform(0, 600, (200, 2)).astype(np.float32)
    p2 = p1 + np.float32([-11, 0])
    p2[:40] = rng.uniform(0, 600, (40, 2))  # 20 % wrong matches
    shift = camera_shift_from_matches(p1, p2)
    assert shift.shift == 11 and shift.angle == 180 and shift.direction == "left"
    assert shift.inliers == 160 and shift.matched == 200
    assert not shift.inlier_mask[:40].any()


def test_too_few_matches_is_unreliable_identity():
    shift = camera_shift_from_matches(np.zeros((2, 2)), np.ones((2, 2)))
    assert not shift.reliable and shift.model == "none"
    np.testing.assert_array_equal(shift.transform, np.eye(3))


def test_translation_model_and_camera_motion_conversion():
    p1 = np.array([[10, 10], [50, 40], [90, 5], [30, 70]], np.float32)
    shift = camera_shift_from_matches(p1, p1 + [0, 5], model="translation")
    assert shift.shift == 5 and shift.angle == 90 and shift.direction == "down"
    motion = to_camera_motion(shift, {"keypoints_detected": 4})
    assert isinstance(motion, CameraMotion)
    assert motion.model == "translation" and motion.diagnostics["keypoints_detected"] == 4
    assert CameraMotion.from_dict(motion.to_dict()).shift == 5


@pytest.mark.parametrize(
    ("dx", "dy", "word"),
    [(5, 0, "right"), (-5, 0, "left"), (0, 5, "down"), (0, -5, "up"), (-3, -3, "up-left")],
)
def test_direction_words(dx, dy, word):
    assert direction_word(dx, dy) == word
    assert direction_word(0.1, 0.1) == "none"


def test_apply_transform():
    t = np.array([[0.0, -1.0, 10.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(apply_transform(t, [[1, 2]]), [[8, 1]])


def test_the_direction_word_names_the_reported_shift_and_angle():
    # 7 matches move (4, 0), 6 move (3, 3) and 6 (3, 2): the modal angle is 0 (right), while the
    # median displacement (3, 2) points down-right; all lie within 3 px of it
    rng = np.random.default_rng(0)
    moves = np.array([(4, 0)] * 7 + [(3, 3)] * 6 + [(3, 2)] * 6, np.float32)
    p1 = rng.uniform(20, 300, (len(moves), 2)).round().astype(np.float32)
    shift = camera_shift_from_matches(p1, p1 + moves, model="translation", ransac_threshold=3.0)
    assert (shift.shift, shift.angle, shift.direction) == (4.0, 0.0, "right")
    motion = to_camera_motion(shift)
    assert motion.direction == direction_word(motion.shift, 0.0)
