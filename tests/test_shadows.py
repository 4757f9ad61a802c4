"""Cast shadows are kept out of the boxes (motionscope.motion.shadows), on scenes made here."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from motionscope.boxes import mask_within
from motionscope.detector import FrameInput
from motionscope.motion.detector import DefaultDetector, DefaultSettings
from motionscope.motion.shadows import shadow_free_box
from motionscope.motion.tracking import box_iou
from motionscope.synthetic import textured_image


def _road(height: int, width: int, rng: np.random.Generator) -> np.ndarray:
    """Neutral grey ground with a grain: what a drone sees of a road."""
    grain = textured_image(height, width, rng).mean(axis=2)
    grey = 120.0 + 0.35 * (grain - grain.mean())
    return np.repeat(np.clip(grey, 0, 255)[..., None], 3, axis=2).astype(np.uint8)


def _object(height: int, width: int, rng: np.random.Generator) -> np.ndarray:
    return textured_image(height, width, rng, tint=(40, 60, 200))


def _scene(rng, shadow_ratio: float = 0.55):
    """A 200x160 road, a 30x40 object at (80, 60) and its shadow to its right (30 px wide)."""
    frame = _road(160, 200, rng)
    frame[60:100, 110:140] = (frame[60:100, 110:140] * shadow_ratio).astype(np.uint8)
    frame[60:100, 80:110] = _object(40, 30, rng)
    mask = np.zeros((160, 200), np.uint8)
    mask[60:100, 80:140] = 255  # the motion mask takes the shadow in with the object
    return frame, mask


def test_a_cast_shadow_is_cut_from_the_box():
    frame, mask = _scene(np.random.default_rng(1))
    box = shadow_free_box(mask, frame, (80, 60, 140, 100))
    assert box is not None
    assert box_iou(box, (80, 60, 110, 100)) >= 0.9
    cut = mask_within(mask, [(80, 60, 140, 100)], [box])
    assert cut[60:100, 80:110].all() and not cut[60:100, 115:140].any()
    assert mask[60:100, 110:140].all()  # the input mask is not changed


def test_a_black_part_and_a_mask_without_a_lighter_rest_are_not_cut():
    rng = np.random.default_rng(2)
    frame, mask = _scene(rng, shadow_ratio=0.15)  # too dark for a shadow: a black part of the object
    assert shadow_free_box(mask, frame, (80, 60, 140, 100)) is None
    # A smooth darker patch with nothing else in the box: cutting it would leave nothing.
    frame = _road(160, 200, rng)
    frame[60:100, 80:140] = (frame[60:100, 80:140] * 0.6).astype(np.uint8)
    assert shadow_free_box(mask, frame, (80, 60, 140, 100)) is None
    assert mask_within(mask, [(80, 60, 140, 100)], [None]) is mask


def test_a_dark_grey_object_with_its_own_edges_keeps_its_box():
    rng = np.random.default_rng(3)
    frame = _road(160, 200, rng)
    grey = (frame[60:100, 80:140] * 0.55).astype(np.uint8)
    grey[:, ::6] = 15  # seams and panel edges: an object has edges of its own, a shadow the ground's
    grey[::8, :] = 15
    frame[60:100, 80:140] = grey
    mask = np.zeros((160, 200), np.uint8)
    mask[60:100, 80:140] = 255
    box = shadow_free_box(mask, frame, (80, 60, 140, 100))
    assert box is None or box_iou(box, (80, 60, 140, 100)) >= 0.8


def _moving_object_with_shadow(cut: bool) -> float:
    """Share of frames whose box has IoU >= 0.6 with the object (not its shadow): a panning camera."""
    rng = np.random.default_rng(4)
    width, height, n, pan = 320, 180, 14, 2.0
    world = _road(height, width + 64, rng)
    sprite = _object(36, 26, rng)
    settings = DefaultSettings(cut_shadows=cut)
    detector = DefaultDetector(settings)
    previous, hits, scored = None, 0, 0
    for t in range(n):
        x0 = int(round(pan * t))
        frame = world[:, x0 : x0 + width].copy()
        x, y = 120 + 3 * t, 70
        frame[y + 6 : y + 36, x + 26 : x + 56] = (frame[y + 6 : y + 36, x + 26 : x + 56] * 0.55).astype(
            np.uint8
        )
        frame[y : y + 36, x : x + 26] = sprite
        noisy = np.clip(frame + rng.normal(0, 1.5, frame.shape), 0, 255).astype(np.uint8)
        current = FrameInput(t, noisy, cv2.cvtColor(noisy, cv2.COLOR_BGR2GRAY))
        out = detector.process(current, previous)
        previous = current
        if t >= 6:
            scored += 1
            truth = (x, y, x + 26, y + 36)
            hits += any(box_iou(d.box, truth) >= 0.6 for d in out.detections)
    return hits / scored


def test_a_moving_object_under_a_panning_camera_is_boxed_without_its_shadow():
    with_cut = _moving_object_with_shadow(cut=True)
    assert with_cut >= 0.75
    assert _moving_object_with_shadow(cut=False) < with_cut  # it is the cut that makes the box tight


def test_a_tracks_cut_is_measured_every_other_frame_and_carried_between():
    from motionscope.motion.shadows import TrackShadowCuts

    frame, mask = _scene(np.random.default_rng(5))
    box = (80.0, 60.0, 140.0, 100.0)
    cuts = TrackShadowCuts(every=2)
    measured = shadow_free_box(mask, frame, box)
    assert cuts.free_boxes(mask, frame, [box], [5], 0) == [measured]  # first sight: measured
    assert cuts.free_boxes(mask, frame, [box], [5], 1) == [measured]  # track 5's turn on odd frames
    # Frame 2 is not its turn: the insets move with its box and the image is not looked at.
    blank = np.full_like(frame, 120)
    moved = (90.0, 60.0, 150.0, 100.0)
    (carried,) = cuts.free_boxes(mask, blank, [moved], [5], 2)
    assert carried == pytest.approx((measured[0] + 10, measured[1], measured[2] + 10, measured[3]))
    assert cuts.free_boxes(mask, blank, [moved], [5], 3) == [None]  # measured again: nothing to cut
    assert cuts.free_boxes(mask, blank, [box], [None], 4) == [None]  # no track: measured every frame


def test_pixel_box_rounds_outwards_and_clips_to_the_image():
    from motionscope.boxes import pixel_box

    assert pixel_box((10.4, 5.6, 20.2, 30.0), 100, 50) == (10, 5, 21, 30)
    assert pixel_box((-3.0, -0.5, 120.5, 60.0), 100, 50) == (0, 0, 100, 50)
    x1, _, x2, _ = pixel_box((150.0, 10.0, 160.0, 20.0), 100, 50)
    assert x2 <= x1  # outside the image: empty
