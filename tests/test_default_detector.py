"""Tests of the default detector and its stages on synthetic sequences with known answers."""

from __future__ import annotations

import dataclasses
import glob
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from motionscope.detector import FrameInput
from motionscope.errors import OptionError
from motionscope.motion import camera as motion_camera
from motionscope.motion import evidence as motion_evidence
from motionscope.motion import refine as motion_refine
from motionscope.motion import regions as motion_regions
from motionscope.motion.detector import DefaultDetector, DefaultSettings
from motionscope.motion.tracking import box_iou
from motionscope.profiles import build_detector
from motionscope.synthetic import SyntheticObject, make_sequence

N_FRAMES = 12
WARM_UP = 4


def _frames(seq):
    return [FrameInput(i, f, cv2.cvtColor(f, cv2.COLOR_BGR2GRAY)) for i, f in enumerate(seq.frames)]


def _run(seq, settings: DefaultSettings | None = None):
    detector = DefaultDetector(settings)
    outputs, previous = [], None
    for frame in _frames(seq):
        outputs.append(detector.process(frame, previous))
        previous = frame
    return outputs


@pytest.mark.parametrize("motion", ["pan", "rotate", "zoom", "static", "shake"])
def test_object_found_with_no_false_boxes(motion):
    seq = make_sequence(N_FRAMES, size=(480, 270), motion=motion, seed=3)
    outputs = _run(seq)
    assert outputs[0].detections == []
    for t in range(WARM_UP, N_FRAMES):
        gt = np.array(seq.boxes[t], float)
        boxes = np.array([d.box for d in outputs[t].detections], float).reshape(-1, 4)
        assert len(boxes) >= 1, f"frame {t}: object missed"
        iou = box_iou(gt, boxes)
        assert iou.max() >= 0.7, f"frame {t}: best box IoU {iou.max():.2f}"
        # Every box lies on the object: none on the (static or camera-moving) background.
        assert (iou.max(axis=0) > 0.3).all(), f"frame {t}: false box {boxes[iou.max(axis=0) <= 0.3]}"
        assert outputs[t].camera.reliable
        assert outputs[t].camera.model == "homography"


def test_mask_covers_the_object():
    seq = make_sequence(N_FRAMES, size=(320, 240), motion="pan", seed=5)
    outputs = _run(seq)
    for t in range(WARM_UP, N_FRAMES):
        mask = outputs[t].mask
        assert mask.shape == (240, 320) and mask.dtype == np.uint8
        gt = seq.masks[t] > 0
        pred = mask > 0
        iou = (gt & pred).sum() / (gt | pred).sum()
        assert iou >= 0.6, f"frame {t}: mask IoU {iou:.2f}"


def test_camera_transform_matches_the_true_pan():
    seq = make_sequence(8, size=(320, 240), motion="pan", seed=1, speed=4.0)
    outputs = _run(seq)
    for t in range(1, 8):
        true = seq.transforms[t] @ np.linalg.inv(seq.transforms[t - 1])
        got = np.asarray(outputs[t].camera.transform)
        pts = np.array([[[40.0, 40.0]], [[280.0, 200.0]], [[160.0, 120.0]]])
        err = np.abs(cv2.perspectiveTransform(pts, got) - cv2.perspectiveTransform(pts, true)).max()
        assert err < 0.6, f"frame {t}: camera transform off by {err:.2f} px"
        assert outputs[t].camera.shift == pytest.approx(np.hypot(4.0, 1.2), abs=0.5)


def test_two_objects_two_tracks_with_stable_ids():
    objects = [
        SyntheticObject(centre=(70, 70), size=(50, 40), velocity=(3.0, 0.0)),
        # The camera pans content by (-3, -0.9) px/frame: this one moves (+3, -1.6) relative to it.
        SyntheticObject(centre=(240, 170), size=(50, 40), velocity=(0.0, -2.5), shape="rectangle"),
    ]
    seq = make_sequence(N_FRAMES, size=(320, 240), motion="pan", objects=objects, seed=2)
    # The flat rectangle's mean evidence (~0.5) is under the default report gate (min_track_score):
    # this test is about identities, so every track is reported.
    outputs = _run(seq, DefaultSettings(min_track_score=0.0))
    ids_per_object: list[set[int]] = [set(), set()]
    for t in range(WARM_UP, N_FRAMES):
        gt = np.array(seq.boxes[t], float)
        boxes = np.array([d.box for d in outputs[t].detections], float).reshape(-1, 4)
        iou = box_iou(gt, boxes)
        assert iou.shape[1] == 2, f"frame {t}: {iou.shape[1]} boxes for 2 objects"
        for k in range(2):
            assert iou[k].max() >= 0.5  # this test is about identities; box accuracy is tested above
            ids_per_object[k].add(outputs[t].detections[int(iou[k].argmax())].track_id)
    assert len(ids_per_object[0]) == 1 and len(ids_per_object[1]) == 1
    assert ids_per_object[0] != ids_per_object[1]


def test_mask_settings_leave_the_boxes_alone():
    # The reported mask's steps decide the mask only: the tracked boxes, ids and the camera fit (which
    # excludes last frame's mask) are the same with all of them off. (The last step, boxes_from_mask,
    # fits the reported boxes to the mask by design: it is off here to compare the tracked boxes.)
    seq = make_sequence(N_FRAMES, size=(480, 270), motion="pan", seed=3)
    on = _run(seq, DefaultSettings(boxes_from_mask=False))
    off = _run(
        seq,
        DefaultSettings(
            mask_core_level=0.0,
            component_level=0.0,
            hug_relative=0.0,
            hole_fraction=0.0,
            boxes_from_mask=False,
        ),
    )
    masks_differ = False
    for a, b in zip(on, off, strict=True):
        assert [(d.box, d.track_id) for d in a.detections] == [(d.box, d.track_id) for d in b.detections]
        assert a.camera.transform == b.camera.transform
        masks_differ |= not np.array_equal(a.mask, b.mask)
    assert masks_differ


def test_object_motion_is_camera_compensated():
    # Object moves +3.5 px/frame in x while the camera pans: reported motion is the object's own.
    seq = make_sequence(N_FRAMES, size=(320, 240), motion="pan", seed=4)
    outputs = _run(seq)
    dx = [d.motion[0] for o in outputs[WARM_UP:] for d in o.detections]
    assert dx and np.median(dx) > 1.5


def test_dark_frames_still_detected():
    seq = make_sequence(N_FRAMES, size=(320, 240), motion="pan", seed=6)
    seq.frames = [(f * 0.25).astype(np.uint8) for f in seq.frames]
    outputs = _run(seq)
    hits = sum(
        1
        for t in range(WARM_UP, N_FRAMES)
        if outputs[t].detections
        and box_iou(np.array(seq.boxes[t], float), np.array([d.box for d in outputs[t].detections])).max()
        >= 0.5
    )
    assert hits >= N_FRAMES - WARM_UP - 2


def test_reset_restarts_state():
    seq = make_sequence(6, size=(160, 120), motion="pan", seed=0)
    detector = DefaultDetector()
    frames = _frames(seq)
    for a, b in zip(frames[1:], frames[:-1], strict=True):
        detector.process(a, b)
    detector.reset()
    assert detector.process(frames[0], None).detections == []


def test_timings_and_output_types():
    seq = make_sequence(4, size=(160, 120), motion="zoom", seed=0)
    outputs = _run(seq)
    out = outputs[-1]
    assert {"flow", "camera", "segmentation", "tracking"} <= set(out.timings_ms)
    assert np.asarray(out.camera.transform).shape == (3, 3)
    assert set(np.unique(out.mask)) <= {0, 255}


def test_homography_fit_recovers_rotation_and_flags_garbage():
    h, w = 120, 160
    true = cv2.getRotationMatrix2D((80, 60), 2.0, 1.01)
    true = np.vstack([true, [0, 0, 1]])
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    inv = np.linalg.inv(true)
    den = inv[2, 0] * xs + inv[2, 1] * ys + inv[2, 2]
    flow = np.stack(
        [
            (inv[0, 0] * xs + inv[0, 1] * ys + inv[0, 2]) / den - xs,
            (inv[1, 0] * xs + inv[1, 1] * ys + inv[1, 2]) / den - ys,
        ],
        axis=2,
    ).astype(np.float32)
    fit = motion_camera.fit_camera_homography(flow, step=6)
    assert fit.reliable and fit.inlier_ratio > 0.95
    assert np.allclose(fit.transform, true, atol=1e-3)
    residual = motion_camera.residual_flow(flow, fit.transform)
    assert np.abs(residual).max() < 0.05
    noise = np.random.default_rng(0).normal(0, 8, flow.shape).astype(np.float32)
    assert not motion_camera.fit_camera_homography(noise, step=6).reliable


def test_motion_probability_is_normalised_by_noise():
    residual = np.zeros((10, 10, 2), np.float32)
    residual[0, 0] = (3.0, 4.0)  # length 5
    p = motion_evidence.motion_probability(residual, noise_scale=1.0, low=2.0, high=6.0)
    assert p[0, 0] == pytest.approx(0.75)
    assert p[5, 5] == 0.0
    # The same residual is unremarkable where the background itself is noisy.
    assert motion_evidence.motion_probability(residual, noise_scale=5.0)[0, 0] == 0.0


def test_long_baseline_gate_passes_steady_motion_not_trails():
    short = np.zeros((5, 5, 2), np.float32)
    long = np.zeros((5, 5, 2), np.float32)
    long[0, 0] = (3.0, 0.0)  # steady slow object: 1 px/frame over a 3-frame long baseline...
    short[0, 0] = (1.0, 0.0)  # ...and 1 px over the short one, under the absolute test (2 px)
    long[1, 1] = (0.0, 6.0)  # trail of a fast object: large long residual, short one noise only
    short[1, 1] = (0.0, 0.1)
    long[2, 2] = (3.0, 0.0)  # half the expected short residual: halfway up the ratio ramp
    short[2, 2] = (0.45, 0.0)
    long[3, 3] = (0.0, 30.0)  # fast, unsteady: passes the absolute test (4 sigma) alone
    short[3, 3] = (4.0, 0.0)

    def gate(ratio_high):
        return motion_evidence.long_baseline_gate(
            short, long, 1.0, 1 / 3, low=2.0, high=6.0, ratio_low=0.3, ratio_high=ratio_high
        )

    steady = gate(0.6)
    assert steady.dtype == np.float32 and steady.shape == (5, 5)
    assert steady[0, 0] == pytest.approx(1.0)
    assert steady[1, 1] == 0.0
    assert steady[2, 2] == pytest.approx(0.5, abs=1e-5)
    assert steady[3, 3] == pytest.approx(0.5)
    # Where neither baseline moves, nothing is let through.
    assert steady[4, 4] == 0.0
    # Without the ratio test only the absolute one is left: the slow object is shut out.
    absolute = gate(0.0)
    assert absolute[0, 0] == 0.0 and absolute[3, 3] == pytest.approx(0.5)


def test_slow_object_on_a_still_camera_found_by_the_long_baseline():
    # 1.0 px/frame (0.8 at the working size): too little for the short baseline's absolute gate,
    # plain over the long one (3 frames), and steady, so the velocity-consistency gate lets it through.
    # (At 1.8 px/frame the short baseline alone finds it since its flow works on a 128-px image, not 64.)
    objects = [SyntheticObject(centre=(120, 120), size=(60, 50), velocity=(1.0, 0.0))]
    seq = make_sequence(16, size=(320, 240), motion="static", objects=objects, seed=7)

    def found(settings):
        outputs = _run(seq, settings)
        count = 0
        for t in range(WARM_UP, 16):
            boxes = np.array([d.box for d in outputs[t].detections], float).reshape(-1, 4)
            if len(boxes):
                iou = box_iou(np.array(seq.boxes[t], float), boxes)
                assert (iou.max(axis=0) > 0.3).all(), f"frame {t}: false box"
                count += int(iou.max() >= 0.5)
        return count

    assert found(DefaultSettings()) >= 7
    assert found(DefaultSettings(long_ratio_high=0.0)) <= 4


def test_track_gate_rises_with_background_evidence():
    # One region of mean evidence 0.5, seen twice (min_hits 2): reported over a clean background,
    # held back where the rest of the frame carries evidence 0.1 (gate 0.45 + 2 * 0.1 = 0.65).
    labels = np.zeros((60, 80), np.int32)
    labels[20:40, 20:40] = 1
    region = motion_regions.Region(box=(20, 20, 40, 40), area=400, score=0.5, label=1)
    residual = np.zeros((60, 80, 2), np.float32)
    for background, reported in ((0.0, True), (0.1, False)):
        evidence = np.full((60, 80), background, np.float32)
        evidence[labels > 0] = 0.5
        detector = DefaultDetector()
        for _ in range(2):
            detections, _ = detector._track([region], labels, residual, np.eye(3), 1.0, 1.0, evidence)
        assert bool(detections) == reported, f"background {background}"
    # A fixed gate (track_score_background 0) reports it over the noisy background too.
    detector = DefaultDetector(DefaultSettings(track_score_background=0.0))
    for _ in range(2):
        detections, _ = detector._track([region], labels, residual, np.eye(3), 1.0, 1.0, evidence)
    assert len(detections) == 1


def test_regions_merge_nearby_blobs():
    mask = np.zeros((50, 80), bool)
    mask[10:20, 10:20] = True
    mask[10:20, 23:30] = True  # 3 px gap: same object
    mask[40:48, 70:78] = True  # far away: another
    regions, labels = motion_regions.extract_regions(
        mask, mask.astype(np.float32), min_area=5, merge_radius=2
    )
    assert sorted(r.box for r in regions) == [(10, 10, 30, 20), (70, 40, 78, 48)]
    assert regions[0].area == 170 and regions[0].score == pytest.approx(1.0)
    assert set(np.unique(labels)) == {0, regions[0].label, regions[1].label}


def test_core_region_drops_the_weak_rim_but_keeps_part_of_it():
    evidence = np.zeros((40, 60), np.float32)
    evidence[10:30, 10:50] = 0.4  # weak rim (e.g. ground parallax next to the object)
    evidence[10:30, 10:30] = 0.9  # confidently moving object
    mask = evidence > 0.35
    region = motion_regions.Region(box=(10, 10, 50, 30), area=int(mask.sum()), score=0.6, label=1)
    core = motion_regions.core_region(region, mask, evidence, level=0.7, rim_weight=0.25)
    assert core.box == (10, 10, 35, 30)
    # No confident core: the box is left as it is.
    weak = motion_regions.core_region(region, mask, evidence * 0.5, level=0.7)
    assert weak.box == region.box


def test_colour_refine_threshold_trims_ambiguous_pixels():
    bgr = np.full((40, 40, 3), 100, np.uint8)
    bgr[12:28, 12:28] = (20, 200, 20)  # object colour
    bgr[28:32, 12:28] = (200, 20, 20)  # a colour neither model has seen: an undecided posterior
    evidence = np.zeros((40, 40), np.float32)
    evidence[12:28, 12:28] = 0.9
    evidence[28:32, 12:28] = 0.33  # middling evidence, e.g. the flow's blurry rim
    labels = (evidence > 0.3).astype(np.int32)
    region = motion_regions.Region(box=(12, 12, 28, 32), area=int(labels.sum()), score=0.8, label=1)
    loose = motion_refine.colour_refine(bgr, evidence, labels, [region], threshold=0.5)
    strict = motion_refine.colour_refine(bgr, evidence, labels, [region], threshold=0.55)
    assert loose[12:28, 12:28].all() and strict[12:28, 12:28].all()  # the object stays
    # The rim's blend of colour and evidence lies between the two thresholds.
    rim = motion_refine.colour_blend(bgr, evidence, labels, [region])[28:32, 12:28]
    assert (rim > 0.5).all() and (rim <= 0.55).all()
    assert loose[28:32, 12:28].all() and not strict[28:32, 12:28].any()
    assert not (strict & ~loose).any()


def test_profile_builds_and_rejects_bad_settings():
    detector = build_detector("default", {"work_width": "200", "long_gap": "0"})
    assert detector.settings.work_width == 200 and detector.settings.long_gap == 0
    with pytest.raises(OptionError):
        build_detector("default", {"no_such_setting": "1"})
    with pytest.raises(OptionError):
        build_detector("default", {"flow_preset": "slowest"})
    with pytest.raises(OptionError):
        build_detector("default", {"evidence_keep": "1.5"})
    with pytest.raises(OptionError, match="shadow_low"):
        build_detector("default", {"shadow_low": "0.95"})  # above shadow_high
    # Values that crashed a run a few frames in (an internal error) are refused before it starts.
    for bad, match in (
        ({"core_rim_weight": "100"}, "core_rim_weight"),  # a fraction of the way back to the box
        ({"hug_level_high": "0"}, "hug_level_low/hug_level_high"),  # a division by it
        ({"hug_level_low": "0.9"}, "hug_level_low/hug_level_high"),  # above hug_level_high
        # Levels of evidence in [0, 1]: beyond it nothing (or everything) passes, without a word.
        ({"mask_threshold": "2"}, "mask_threshold: a level of evidence"),
        ({"hug_threshold": "0"}, "hug_threshold: a level of evidence"),
        ({"core_level": "5"}, "core_level: a level of evidence"),
    ):
        with pytest.raises(OptionError, match=match):
            build_detector("default", bad)


def _data_dir() -> Path | None:
    env = os.environ.get("MOTIONSCOPE_DATA")
    root = Path(env) if env else Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
    d = root / "davis2016-train"
    return d if d.is_dir() else None


def test_real_sequence_detects_the_bus():
    data = _data_dir()
    if data is None:
        pytest.skip("DAVIS data not found (set MOTIONSCOPE_DATA or provide ../shared/data)")
    files = sorted(glob.glob(str(data / "JPEGImages" / "480p" / "bus" / "*.jpg")))[:12]
    detector = DefaultDetector()
    previous, ious = None, []
    for i, f in enumerate(files):
        bgr = cv2.imread(f)
        frame = FrameInput(i, bgr, cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))
        out = detector.process(frame, previous)
        previous = frame
        if i >= 4:
            gt = cv2.imread(f.replace("JPEGImages", "Annotations").replace(".jpg", ".png"), 0) > 0
            pred = out.mask > 0
            ious.append((gt & pred).sum() / max((gt | pred).sum(), 1))
    assert np.mean(ious) > 0.5


def test_is_identity_agrees_with_allclose():
    rng = np.random.default_rng(5)
    for _ in range(500):
        m = np.eye(3) + rng.normal(0, 10 ** rng.uniform(-10, -3), (3, 3)) * (rng.random((3, 3)) < 0.5)
        assert motion_camera.is_identity(m) == np.allclose(m, np.eye(3))
    assert motion_camera.is_identity(np.eye(3))
    shifted = np.eye(3)
    shifted[0, 2] = 1e-3  # a thousandth of a pixel of pan is a motion
    assert not motion_camera.is_identity(shifted)
    broken = np.eye(3)
    broken[1, 1] = np.nan
    assert not motion_camera.is_identity(broken)


def test_scale_transform_equals_the_matrix_product_bit_for_bit():
    rng = np.random.default_rng(6)
    for fx, fy in [(427 / 256, 240 / 144), (854 / 256, 480 / 144), (0.3, 0.7)]:
        s = np.diag([fx, fy, 1.0])
        for _ in range(50):
            t = np.eye(3) + rng.normal(0, [[1e-2, 1e-2, 3], [1e-2, 1e-2, 3], [1e-5, 1e-5, 0]])
            expected = s @ t @ np.linalg.inv(s)
            expected /= expected[2, 2]
            assert np.array_equal(motion_camera.scale_transform(t, fx, fy), expected)


def test_grid_samples_are_cached_read_only_and_stay_inside_the_border():
    rows, cols = motion_camera.grid_samples((144, 256), 10, 5)
    assert motion_camera.grid_samples((144, 256), 10, 5)[0] is rows
    assert not rows.flags.writeable and not cols.flags.writeable
    assert rows.min() == 5 and rows.max() < 144 - 5 and cols.max() < 256 - 5
    assert len(rows) == len(range(5, 139, 10)) * len(range(5, 251, 10))
    other_rows, _ = motion_camera.grid_samples((144, 256), 20, 10)
    assert len(other_rows) < len(rows)


@pytest.mark.parametrize("size", [(17, 9), (3, 200), (2, 2), (1, 1)])
def test_frames_a_few_pixels_wide_are_processed_without_error(size):
    # The sampling grid keeps a border of a few px: a frame narrower than it has no samples (an
    # unreliable camera fit), not indices outside the frame (an IndexError before).
    w, h = size
    rows, cols = motion_camera.grid_samples((h, w), 6, 3)
    assert (rows < h).all() and (cols < w).all()
    rng = np.random.default_rng(0)
    world = (rng.random((h, w + 60, 3)) * 255).astype(np.uint8)
    detector, previous = DefaultDetector(), None
    for t in range(6):
        bgr = np.ascontiguousarray(world[:, 2 * t : 2 * t + w])
        frame = FrameInput(t, bgr, cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))
        output = detector.process(frame, previous)
        previous = frame
    assert output.mask.shape == (h, w)


def test_residual_length_and_precomputed_lengths_give_the_same_maps():
    rng = np.random.default_rng(7)
    short = rng.normal(0, 1, (20, 30, 2)).astype(np.float32)
    long = rng.normal(0, 3, (20, 30, 2)).astype(np.float32)
    length = motion_evidence.residual_length(short)
    assert length.shape == (20, 30) and length.dtype == np.float32
    assert np.allclose(length, np.hypot(short[..., 0], short[..., 1]), atol=1e-5)
    p = motion_evidence.motion_probability(short, 0.5)
    assert np.array_equal(p, motion_evidence.motion_probability(short, 0.5, length=length))
    long_length = motion_evidence.residual_length(long)
    kept = long_length.copy()
    gate = motion_evidence.long_baseline_gate(short, long, 0.5, 1 / 3)
    given = motion_evidence.long_baseline_gate(
        short, long, 0.5, 1 / 3, short_length=length, long_length=long_length
    )
    assert np.array_equal(gate, given)
    assert np.array_equal(long_length, kept)  # the caller's lengths are not changed
    # The given lengths are the ones used: twice the lengths act like twice the residuals.
    doubled = motion_evidence.motion_probability(short, 0.5, length=2 * length)
    assert np.allclose(doubled, motion_evidence.motion_probability(2 * short, 0.5), atol=1e-6)
    assert not np.array_equal(doubled, p)


def test_every_default_setting_is_documented():
    doc = DefaultSettings.__doc__
    missing = [f.name for f in dataclasses.fields(DefaultSettings) if f.name not in doc]
    assert not missing
