"""Tests of the short-term box tracker (motionscope.motion.tracking) on known answers."""

from __future__ import annotations

import numpy as np
import pytest

from motionscope.motion.tracking import (
    BoxTracker,
    box_containment,
    box_iou,
    group_boxes_by_prediction,
    merge_boxes,
)


def _box(cx: float, cy: float, w: float = 20.0, h: float = 30.0) -> list[float]:
    return [cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2]


def test_box_iou_known_values():
    a = np.array([[0, 0, 10, 10]])
    b = np.array([[0, 0, 10, 10], [5, 0, 15, 10], [20, 20, 30, 30]])
    iou = box_iou(a, b)
    assert iou.shape == (1, 3)
    assert iou[0, 0] == pytest.approx(1.0)
    assert iou[0, 1] == pytest.approx(50 / 150)
    assert iou[0, 2] == 0.0


def test_box_containment_is_one_for_nested_boxes():
    outer = np.array([[0, 0, 100, 100]])
    inner = np.array([[10, 10, 20, 20]])
    assert box_containment(outer, inner)[0, 0] == pytest.approx(1.0)


def test_two_objects_keep_distinct_ids_over_ten_frames():
    tracker = BoxTracker()
    rng = np.random.default_rng(0)
    ids_a, ids_b = [], []
    for t in range(10):
        # Two objects moving in parallel lanes (never crossing), with a pixel of detection jitter.
        a = _box(20 + 4 * t + rng.normal(0, 1), 40 + rng.normal(0, 1))
        b = _box(200 - 5 * t + rng.normal(0, 1), 120 + rng.normal(0, 1))
        # Detector output order changes between frames; ids must follow the objects, not the order.
        boxes = np.array([a, b] if t % 2 == 0 else [b, a])
        ids = tracker.update(boxes, np.ones(2))
        ia, ib = (ids[0], ids[1]) if t % 2 == 0 else (ids[1], ids[0])
        ids_a.append(ia)
        ids_b.append(ib)
    assert len(set(ids_a)) == 1
    assert len(set(ids_b)) == 1
    assert ids_a[0] != ids_b[0]


def test_track_survives_short_miss_and_predicts_constant_velocity():
    tracker = BoxTracker(max_misses=3)
    for t in range(4):
        (tid,) = tracker.update(np.array([_box(50 + 6 * t, 50)]), np.ones(1))
    # Two missed frames: the track coasts at its velocity (6 px/frame).
    tracker.update(np.zeros((0, 4)), np.zeros(0))
    tracker.update(np.zeros((0, 4)), np.zeros(0))
    predicted = tracker.predict()
    assert predicted.shape == (1, 4)
    centre_x = (predicted[0, 0] + predicted[0, 2]) / 2
    assert centre_x == pytest.approx(50 + 6 * 6, abs=1.0)
    (again,) = tracker.update(np.array([_box(50 + 6 * 6, 50)]), np.ones(1))
    assert again == tid


def test_track_dropped_after_too_many_misses():
    tracker = BoxTracker(max_misses=2)
    (tid,) = tracker.update(np.array([_box(50, 50)]), np.ones(1))
    for _ in range(3):
        tracker.update(np.zeros((0, 4)), np.zeros(0))
    assert tracker.tracks == []
    (new,) = tracker.update(np.array([_box(50, 50)]), np.ones(1))
    assert new != tid


def test_camera_motion_is_used_in_prediction():
    tracker = BoxTracker()
    pan = np.array([[1.0, 0.0, -30.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    # An object still in the world while the camera pans 30 px/frame: it moves 30 px left in the image.
    ids = [tracker.update(np.array([_box(300 - 30 * t, 80)]), np.ones(1), transform=pan)[0] for t in range(6)]
    assert len(set(ids)) == 1
    assert np.allclose(tracker.tracks[0].velocity, 0.0, atol=1e-6)


def test_a_new_track_starts_with_the_velocity_measured_for_its_box():
    # The camera pans 30 px/frame after an object it follows: the object stays put in the image,
    # 30 px/frame against the scene. A new track predicted to move with the scene is 30 px off in
    # the next frame, further than the centre fallback reaches for a 20x30 box, and the object
    # starts a new track every frame; with its measured own motion it keeps one.
    pan = np.array([[1.0, 0.0, -30.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    box = np.array([_box(300, 80)])

    def measured(k):
        return np.array([30.0, 0.0])

    unmeasured, tracker = BoxTracker(), BoxTracker()
    assert len({unmeasured.update(box, np.ones(1), transform=pan)[0] for _ in range(3)}) == 3
    ids = {tracker.update(box, np.ones(1), transform=pan, velocity_of=measured)[0] for _ in range(3)}
    assert len(ids) == 1
    assert tracker.tracks[0].velocity == pytest.approx([30.0, 0.0])


def test_parts_inside_a_predicted_box_are_grouped_and_merged():
    boxes = np.array([[10, 10, 30, 40], [32, 12, 50, 45], [200, 200, 220, 220]])
    predicted = np.array([[5, 5, 55, 50]])
    groups = group_boxes_by_prediction(boxes, predicted)
    assert sorted(map(sorted, groups)) == [[0, 1], [2]]
    merged = merge_boxes(boxes, [[0, 1]])
    assert merged.tolist() == [[10, 10, 50, 45]]


def test_mean_score_is_a_running_mean_of_matched_scores():
    tracker = BoxTracker(score_smoothing=0.5)
    box = np.array([[10.0, 10.0, 50.0, 50.0]])
    tracker.update(box, np.array([0.8]))
    assert tracker.tracks[0].mean_score == pytest.approx(0.8)
    tracker.update(box, np.array([0.4]))
    assert tracker.tracks[0].mean_score == pytest.approx(0.6)


def test_update_with_the_callers_prediction_matches_update_without_it():
    a, b = BoxTracker(), BoxTracker()
    shift = np.array([[1.0, 0.0, 3.0], [0.0, 1.0, -1.0], [0.0, 0.0, 1.0]])
    for t in range(6):
        boxes = np.array([_box(50 + 5 * t, 60), _box(150 - 4 * t, 80)])
        scores = np.array([0.8, 0.6])
        predicted = b.predict(shift)
        assert a.update(boxes, scores, shift) == b.update(boxes, scores, shift, predicted=predicted)
    for ta, tb in zip(a.tracks, b.tracks, strict=True):
        assert np.array_equal(ta.box, tb.box) and np.array_equal(ta.velocity, tb.velocity)
        assert ta.mean_score == tb.mean_score
    # The given prediction is the one used: one far from every box associates nothing.
    c = BoxTracker()
    c.update(np.array([_box(50, 60)]), np.array([0.8]), shift)
    far = c.predict(shift) + 1000.0
    c.update(np.array([_box(53, 59)]), np.array([0.8]), shift, predicted=far)
    assert len(c.tracks) == 2
