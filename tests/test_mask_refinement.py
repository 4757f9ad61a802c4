"""Mask refinement of the default profile: the reported mask must hug the object, not its flow halo."""

from __future__ import annotations

import cv2
import numpy as np

from motionscope.detector import FrameInput
from motionscope.mask_edges import snap_mask_to_edges
from motionscope.motion import refine
from motionscope.motion.detector import DefaultDetector, DefaultSettings
from motionscope.synthetic import make_sequence


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def _scene(seed: int = 0):
    """Working-size frame: mixed-colour background, a red ellipse, and a score with a wide halo.

    The score imitates the colour-filled score the detector hands over: high on the object, still
    above the old reporting level on a 5 px rim of background around it (the flow's halo).
    """
    rng = np.random.default_rng(seed)
    h, w = 144, 256
    palette = np.array([[40, 140, 60], [200, 200, 200], [90, 90, 90], [30, 60, 160]], np.uint8)
    blocks = rng.integers(0, len(palette), (h // 4 + 1, w // 4 + 1))
    bgr = np.repeat(np.repeat(palette[blocks], 4, axis=0), 4, axis=1)[:h, :w].copy()
    obj = np.zeros((h, w), np.uint8)
    cv2.ellipse(obj, (120, 70), (30, 40), 0, 0, 360, 1, -1)
    obj = obj.astype(bool)
    bgr[obj] = (30, 30, 220)
    bgr = np.clip(bgr.astype(np.int16) + rng.normal(0, 4, bgr.shape), 0, 255).astype(np.uint8)
    halo = cv2.dilate(obj.view(np.uint8), np.ones((11, 11), np.uint8)).astype(bool)
    score = np.where(obj, 0.9, np.where(halo, 0.7, 0.05)).astype(np.float32)
    ys, xs = np.nonzero(halo)
    box = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
    return bgr, score, obj, box


def test_hug_score_removes_the_halo_and_keeps_the_object():
    bgr, score, obj, box = _scene()
    before = score > 0.55
    assert _iou(before, obj) < 0.75  # the halo makes the unrefined mask much too big
    refined = refine.hug_score(bgr, score, [box])
    after = refined > 0.65
    assert _iou(after, obj) > 0.9
    # Recall is kept: nearly all of the object survives.
    assert (after & obj).sum() >= 0.95 * obj.sum()


def test_hug_score_is_zero_outside_the_boxes():
    bgr, score, obj, box = _scene(1)
    score[:10, :10] = 1.0  # confident pixels outside every box are not reported
    refined = refine.hug_score(bgr, score, [box])
    inside = np.zeros(score.shape, bool)
    x1, y1, x2, y2 = box
    inside[y1:y2, x1:x2] = True
    assert refined.dtype == np.float32
    assert (refined[~inside] == 0).all()
    assert refined[inside].max() > 0.65
    assert not refine.hug_score(bgr, score, []).any()


def test_hug_score_without_enough_training_pixels_only_blurs():
    bgr, score, obj, box = _scene(2)
    flat = np.full(score.shape, 0.25, np.float32)  # nothing object-like (below bg_level): no colour model
    refined = refine.hug_score(bgr, flat, [box], radius=2)
    x1, y1, x2, y2 = box
    np.testing.assert_allclose(refined[y1:y2, x1:x2], 0.25, atol=1e-5)


def test_hug_score_weights_the_undecided_rim_by_its_score():
    # Box: 200 pixels of colour A a quarter up the ramp from bg_level to fg_level (weight 1/4 object,
    # 3/4 background) and 200 of colour B sure object; around it 1200 pixels of colour C sure
    # background.
    h, w = 40, 40
    bgr = np.zeros((h, w, 3), np.uint8)
    bgr[:] = (0, 0, 250)  # C
    score = np.zeros((h, w), np.float32)
    box = (10, 10, 30, 30)
    bgr[10:30, 10:30] = (250, 0, 0)  # B
    score[10:30, 10:30] = 0.9
    bgr[10:20, 10:30] = (0, 250, 0)  # A
    score[10:20, 10:30] = 0.4
    refined = refine.hug_score(bgr, score, [box], bins=4, weight=1.0, radius=0, margin=0.5)
    n_codes = 4**3
    object_a = (50 + 0.1) / (50 + 200 + 0.1 * n_codes)  # A's share of the object model's weight
    background_a = (150 + 0.1) / (150 + 1200 + 0.1 * n_codes)
    expected = object_a / (object_a + background_a)
    np.testing.assert_allclose(refined[15, 20], expected, rtol=1e-4)
    # Left out of both models (hard levels), A would get the prior's ratio instead: about 0.85.
    assert expected < 0.7


def _swapped_colours_scene(seed: int = 0):
    """An object whose top is the colour of the background below it and whose bottom that above it."""
    rng = np.random.default_rng(seed)
    h, w = 144, 256
    red, green = np.array([30, 30, 220]), np.array([40, 180, 60])
    bgr = np.zeros((h, w, 3), np.int16)
    bgr[:72], bgr[72:] = green, red
    obj = np.zeros((h, w), bool)
    obj[30:114, 100:150] = True
    bgr[30:72, 100:150], bgr[72:114, 100:150] = red, green
    bgr = np.clip(bgr + rng.normal(0, 4, bgr.shape), 0, 255).astype(np.uint8)
    halo = cv2.dilate(obj.view(np.uint8), np.ones((11, 11), np.uint8)).astype(bool)
    score = np.where(obj, 0.9, np.where(halo, 0.7, 0.05)).astype(np.float32)
    ys, xs = np.nonzero(halo)
    return bgr, score, obj, (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)


def test_hug_score_bands_learn_the_colours_of_their_own_rows():
    bgr, score, obj, box = _swapped_colours_scene()
    # One model for the whole box sees both colours as much in the background as in the object.
    single = refine.hug_score(bgr, score, [box], bins=20, weight=0.65, bands=1)
    assert _iou(single > 0.65, obj) < 0.5
    banded = refine.hug_score(bgr, score, [box], bins=20, weight=0.65, bands=2)
    assert _iou(banded > 0.65, obj) > 0.95
    x1, y1, x2, y2 = box
    outside = np.ones(score.shape, bool)
    outside[y1:y2, x1:x2] = False
    assert (banded[outside] == 0).all()


def test_hug_score_keeps_one_model_for_a_low_box():
    bgr, score, obj, box = _scene(3)
    x1, y1, x2, y2 = box
    low = (x1, y1, x2, y1 + 15)  # under two bands of min_band_rows (10) rows
    np.testing.assert_array_equal(
        refine.hug_score(bgr, score, [low], bands=2),
        refine.hug_score(bgr, score, [low], bands=1),
    )


def test_upsample_threshold_gives_a_smooth_full_size_outline():
    # A disc rendered finely, and its working-size coverage (the soft score a detector would have).
    big = np.zeros((480, 854), np.uint8)
    cv2.circle(big, (400, 240), 100, 1, -1)
    small = cv2.resize(big.astype(np.float32), (256, 144), interpolation=cv2.INTER_AREA)
    mask = refine.upsample_threshold(small, (854, 480), 0.5)
    assert mask.shape == (480, 854) and mask.dtype == np.uint8
    assert set(np.unique(mask)) <= {0, 255}
    blocky = cv2.resize((small > 0.5).view(np.uint8), (854, 480), interpolation=cv2.INTER_NEAREST)
    truth = big > 0
    assert _iou(mask > 0, truth) > 0.98
    assert _iou(mask > 0, truth) > _iou(blocky > 0, truth)
    # The level is the score's: a higher one gives a smaller mask.
    assert (refine.upsample_threshold(small, (854, 480), 0.9) > 0).sum() < (mask > 0).sum()
    # Exactly the pixels whose bilinearly interpolated score exceeds the level.
    interpolated = cv2.resize(small, (854, 480), interpolation=cv2.INTER_LINEAR)
    assert np.array_equal(mask > 0, interpolated > 0.5)


def _two_objects():
    """Refined score of a confident object with a haloed rim and of a weakly scored object, 0 elsewhere."""
    h, w = 144, 256
    score = np.zeros((h, w), np.float32)
    strong = np.zeros((h, w), bool)
    cv2.circle(strong.view(np.uint8), (60, 70), 25, 1, -1)
    rim = cv2.dilate(strong.view(np.uint8), np.ones((9, 9), np.uint8)).astype(bool) & ~strong
    score[strong] = 0.95
    score[rim] = 0.68  # the flow's halo: above the fixed level, far below the object's own score
    weak = np.zeros((h, w), bool)
    cv2.circle(weak.view(np.uint8), (190, 70), 20, 1, -1)
    score[weak] = 0.6  # a slow object: its whole score lies below the fixed level
    boxes = [(25, 35, 96, 106), (165, 45, 216, 96)]
    return score, strong, weak, boxes


def test_box_relative_levels_trims_a_confident_halo_and_keeps_a_weak_object():
    score, strong, weak, boxes = _two_objects()
    fixed = score > 0.65
    assert _iou(fixed, strong) < 0.8  # the halo is in the fixed-level mask
    assert not (fixed & weak).any()  # and the weak object is lost
    relative = refine.box_relative_levels(score, boxes, 0.65)
    assert relative.dtype == np.float32
    assert _iou(relative > 0.65, strong | weak) > 0.99
    # The weak object's own level (0.75 * 0.6 = 0.45) is clipped to the floor of 0.55.
    np.testing.assert_allclose(relative[weak], 0.6 * 0.65 / 0.55, rtol=1e-6)
    # Outside the boxes nothing appears.
    inside = np.zeros(score.shape, bool)
    for x1, y1, x2, y2 in boxes:
        inside[y1:y2, x1:x2] = True
    assert (relative[~inside] == 0).all()


def test_box_relative_levels_keeps_boxes_without_support():
    score, _, _, boxes = _two_objects()
    faint = np.where(score > 0, 0.3, 0).astype(np.float32)  # no pixel above the support level
    np.testing.assert_array_equal(refine.box_relative_levels(faint, boxes, 0.65), faint)
    # Clipped levels: a fraction of 1 would ask for the quantile itself, here capped at ``high``.
    capped = refine.box_relative_levels(score, boxes[:1], 0.65, fraction=1.0, high=0.9)
    x1, y1, x2, y2 = boxes[0]
    np.testing.assert_allclose(capped[y1:y2, x1:x2], score[y1:y2, x1:x2] * 0.65 / 0.9, rtol=1e-6)


def _mask_ious(settings: DefaultSettings) -> list[float]:
    seq = make_sequence(12, size=(480, 270), motion="pan", seed=5)
    detector, previous, ious = DefaultDetector(settings), None, []
    for i, image in enumerate(seq.frames):
        frame = FrameInput(i, image, cv2.cvtColor(image, cv2.COLOR_BGR2GRAY))
        out = detector.process(frame, previous)
        previous = frame
        if i >= 4:
            ious.append(_iou(out.mask > 0, seq.masks[i] > 0))
    return ious


def test_detector_mask_hugs_the_synthetic_object():
    hugged = _mask_ious(DefaultSettings())
    plain = _mask_ious(DefaultSettings(mask_hug=False))
    assert min(hugged) > 0.85
    assert np.mean(hugged) > np.mean(plain)


def _holed_disc():
    """A filled disc whose refined score has two holes: a missed part and a real gap.

    The coarse score calls the missed part object (0.8) and the gap background (0.2); a third hole
    touches the image border, where nothing can say it is enclosed.
    """
    h, w = 144, 256
    disc = np.zeros((h, w), np.uint8)
    cv2.circle(disc, (80, 72), 40, 1, -1)
    cv2.rectangle(disc, (180, 0), (250, 50), 1, -1)
    refined = np.where(disc > 0, 0.9, 0.1).astype(np.float32)
    score = refined.copy()
    missed = np.zeros((h, w), bool)
    missed[60:70, 60:70] = True
    gap = np.zeros((h, w), bool)
    gap[75:85, 90:100] = True
    edge = np.zeros((h, w), bool)
    edge[0:10, 200:210] = True
    refined[missed | gap | edge] = 0.3
    score[missed | edge] = 0.8
    score[gap] = 0.2
    return refined, score, missed, gap, edge


def test_fill_holes_fills_missed_parts_but_not_gaps_or_border_holes():
    refined, score, missed, gap, edge = _holed_disc()
    filled = refine.fill_holes(refined, score, 0.65, max_fraction=0.1, min_score=0.55)
    assert (filled[missed] > 0.65).all()
    assert (refined[missed] == np.float32(0.3)).all()  # the input is left as it was
    # A hole the coarse score calls background is a real gap; one on the border is not enclosed.
    assert (filled[gap] < 0.65).all()
    assert (filled[edge] < 0.65).all()
    # Everything else is left as it was.
    rest = ~missed
    np.testing.assert_array_equal(filled[rest], refined[rest])


def test_fill_holes_leaves_large_holes_open():
    refined, score, missed, gap, edge = _holed_disc()
    area = int((refined > 0.65).sum())
    # The missed part (100 px) is over the size limit: it stays a hole.
    small_limit = 0.5 * missed.sum() / area
    filled = refine.fill_holes(refined, score, 0.65, max_fraction=small_limit, min_score=0.55)
    np.testing.assert_array_equal(filled, refined)


def test_detector_fills_the_hugged_score_only_when_switched_on(monkeypatch):
    calls = []
    real = refine.fill_holes

    def spy(refined, score, threshold, max_fraction, min_score):
        calls.append((threshold, max_fraction, min_score))
        return real(refined, score, threshold, max_fraction, min_score)

    monkeypatch.setattr(refine, "fill_holes", spy)
    _mask_ious(DefaultSettings(hole_fraction=0.0))
    assert not calls
    _mask_ious(DefaultSettings(hole_fraction=0.2, hole_score=0.6, hug_threshold=0.7))
    # Holes are those of the mask as reported: the hugged score at the reporting level.
    assert calls and set(calls) == {(0.7, 0.2, 0.6)}


def _two_blobs(weak_evidence: float):
    """A mask score with two separate blobs, one strongly moving and one weakly."""
    score = np.zeros((144, 256), np.float32)
    evidence = np.zeros((144, 256), np.float32)
    score[40:80, 30:70] = 0.9
    evidence[40:80, 30:70] = 1.0
    score[60:90, 150:200] = 0.9
    evidence[60:90, 150:200] = weak_evidence
    return score, evidence


def test_drop_weak_components_removes_a_weakly_moving_blob():
    score, evidence = _two_blobs(0.45)
    kept = refine.drop_weak_components(score, evidence, 0.65, 0.7)
    assert (kept[40:80, 30:70] == score[40:80, 30:70]).all()
    assert not kept[60:90, 150:200].any()
    assert (score[60:90, 150:200] == 0.9).all()  # the input is left as it is
    # Below the strong blob's rating only by a little, or with the filter off: both are kept.
    np.testing.assert_array_equal(refine.drop_weak_components(score, evidence, 0.65, 0.4), score)
    np.testing.assert_array_equal(refine.drop_weak_components(score, evidence, 0.65, 0.0), score)


def test_drop_weak_components_keeps_the_best_part_of_each_reported_object():
    score, evidence = _two_blobs(0.45)
    # A small weak speck inside the slow object's box, beside it: only the object's own part is kept.
    score[62:66, 204:207] = 0.9
    evidence[62:66, 204:207] = 0.2
    kept = refine.drop_weak_components(
        score, evidence, 0.65, 0.7, keep_boxes=[(30, 40, 70, 80), (148, 58, 210, 92)]
    )
    assert (kept[60:90, 150:200] == 0.9).all()
    assert not kept[62:66, 204:207].any()
    # A box over empty background protects nothing.
    dropped = refine.drop_weak_components(score, evidence, 0.65, 0.7, keep_boxes=[(0, 100, 20, 120)])
    assert not dropped[60:90, 150:200].any()


def test_drop_weak_components_rates_by_a_high_percentile_and_is_relative():
    # A blob whose middle moves strongly but whose rim is weak is a real object: kept.
    score, evidence = _two_blobs(0.3)
    evidence[65:85, 160:190] = 1.0
    kept = refine.drop_weak_components(score, evidence, 0.65, 0.7)
    np.testing.assert_array_equal(kept, score)
    # Two equally weak blobs (a slowly moving frame) both stay: the rating is relative.
    score, evidence = _two_blobs(0.4)
    evidence[40:80, 30:70] = 0.4
    np.testing.assert_array_equal(refine.drop_weak_components(score, evidence, 0.65, 0.7), score)
    # A single blob is never dropped, however weak.
    single = score.copy()
    single[60:90, 150:200] = 0.0
    np.testing.assert_array_equal(refine.drop_weak_components(single, evidence, 0.65, 0.7), single)


def _mask_off_its_edge():
    """A textured frame with a dark-grey car-like shape, and the shape's mask as a working-size
    score interpolated to full size would give it: 3x coarser, its outline smooth and a few px off."""
    rng = np.random.default_rng(5)
    h, w = 480, 854
    gray = np.clip(rng.normal(170, 6, (h, w)), 0, 255).astype(np.uint8)
    truth = np.zeros((h, w), np.uint8)
    cv2.rectangle(truth, (300, 200), (520, 300), 1, -1)
    cv2.ellipse(truth, (410, 200), (70, 40), 0, 180, 360, 1, -1)
    gray[truth > 0] = np.clip(rng.normal(70, 6, int(truth.sum())), 0, 255).astype(np.uint8)
    coarse = cv2.resize(truth.astype(np.float32), (w // 4, h // 4), interpolation=cv2.INTER_AREA)
    coarse = cv2.erode(coarse, np.ones((3, 3), np.uint8))  # the flow's outline, inside the object
    mask = refine.upsample_threshold(cv2.GaussianBlur(coarse, (5, 5), 0), (w, h), 0.6)
    return gray, mask, truth > 0


def test_snap_mask_to_edges_puts_the_outline_on_the_objects_edge_inside_the_boxes_only():
    gray, mask, truth = _mask_off_its_edge()
    box = (290.0, 150.0, 530.0, 310.0)
    snapped = snap_mask_to_edges(mask, gray, [box], radius=8.0)
    assert snapped.dtype == np.uint8 and set(np.unique(snapped)) <= {0, 255}
    before, after = _iou(mask > 0, truth), _iou(snapped > 0, truth)
    assert before < 0.9 and after > 0.92
    # Far from the box nothing changes; no boxes or no radius is the mask itself.
    stray = mask.copy()
    stray[20:40, 20:40] = 255
    assert np.array_equal(snap_mask_to_edges(stray, gray, [box], 8.0)[:100, :100], stray[:100, :100])
    assert snap_mask_to_edges(mask, gray, [], 8.0) is mask
    assert snap_mask_to_edges(mask, gray, [box], 0.0) is mask
    # A large box is worked on at a quarter of the resolution, and as well.
    big_box = (10.0, 10.0, 844.0, 470.0)
    assert _iou(snap_mask_to_edges(mask, gray, [big_box], radius=8.0) > 0, truth) > before + 0.03
