"""The default detector's step interfaces (motionscope.motion.steps), its state and its grouped settings."""

from __future__ import annotations

import dataclasses
import re

import cv2
import numpy as np
import pytest

from motionscope.detector import FrameInput
from motionscope.motion import settings as settings_module
from motionscope.motion import steps
from motionscope.motion.detector import DefaultDetector, DefaultSettings, boxes_from_mask, camera_motion
from motionscope.motion.settings import GROUPS, SETTING_GROUP, MaskSettings, TrackSettings
from motionscope.profiles import build_detector, has_setting
from motionscope.synthetic import make_sequence


def _frames(seed=3, n=8, motion="pan"):
    seq = make_sequence(n, size=(320, 180), motion=motion, seed=seed)
    return [FrameInput(i, f, cv2.cvtColor(f, cv2.COLOR_BGR2GRAY)) for i, f in enumerate(seq.frames)]


def _run(detector, frames):
    outputs, previous = [], None
    for frame in frames:
        outputs.append(detector.process(frame, previous))
        previous = frame
    return outputs


def _same(a, b):
    """Two runs' outputs agree exactly: masks, detections and camera records."""
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.mask, y.mask)
        assert x.detections == y.detections
        assert x.camera == y.camera


def test_reset_gives_a_fresh_state_object():
    detector = DefaultDetector()
    _run(detector, _frames())
    old = detector.state
    assert old.frames.working and old.transforms and old.last_mask is not None
    assert old.evidence.evidence is not None and old.tracker.tracks
    detector.reset()
    new = detector.state
    assert new is not old
    assert (
        new.frames is not old.frames and new.evidence is not old.evidence and new.tracker is not old.tracker
    )
    assert not new.frames.working and not new.transforms and new.last_mask is None
    assert new.evidence.evidence is None and not new.tracker.tracks
    # The old state is left as it was (nothing shares it).
    assert old.frames.working and old.tracker.tracks


def test_a_detector_gives_the_same_results_twice_on_one_sequence():
    frames = _frames()
    first = _run(DefaultDetector(), frames)
    assert any(out.detections for out in first)
    _same(first, _run(DefaultDetector(), frames))
    # After reset, even after another sequence: as a fresh detector.
    reused = DefaultDetector()
    _run(reused, _frames(seed=7, motion="zoom"))
    reused.reset()
    _same(first, _run(reused, frames))


def test_steps_hand_each_other_typed_values_and_compose_to_the_detector():
    frames = _frames()
    settings = DefaultSettings()
    detector = DefaultDetector(settings)
    expected = _run(detector, frames)
    state = steps.SequenceState.fresh(settings.evidence, settings.tracking)
    estimator = steps.MotionEstimator(settings.motion)
    previous = None
    for frame, want in zip(frames, expected, strict=True):
        timings: dict[str, float] = {}
        prepared = steps.prepare_frames(
            frame,
            previous,
            settings.frame,
            state.frames,
            colour=True,
            keep=steps.history_length(settings.motion),
        )
        previous = frame
        if prepared is None:
            assert frame.index == 0
            continue
        assert isinstance(prepared, steps.WorkingFrames)
        assert prepared.gray.shape == prepared.size[::-1] and prepared.bgr.shape[:2] == prepared.size[::-1]
        motion = estimator.estimate(prepared, state, settings.motion, timings)
        assert isinstance(motion, steps.FrameMotion) and isinstance(motion.short, steps.BaselineMotion)
        assert motion.short.gap == 1
        assert motion.short.residual.shape == prepared.size[::-1] + (2,)
        if frame.index >= 2:
            assert isinstance(motion.long, steps.BaselineMotion) and motion.long.gap == min(frame.index, 3)
        evidence = steps.accumulate_evidence(motion, prepared, settings.evidence, state.evidence, timings)
        assert isinstance(evidence, steps.Evidence)
        assert evidence.accumulated.shape == prepared.size[::-1] and evidence.accumulated.dtype == np.float32
        found = steps.find_regions(evidence, prepared, settings.regions)
        assert isinstance(found, steps.FoundRegions)
        assert found.labels.shape == found.mask.shape == prepared.size[::-1]
        state.last_mask = found.mask
        score = steps.refine_mask(prepared, found, evidence.accumulated, settings.mask)
        assert isinstance(score, steps.MaskScore) and (score.hugged is None) != (score.plain is None)
        tracked = steps.track_regions(
            found,
            motion.short.residual,
            motion.short.fit.transform,
            prepared.scale,
            evidence.accumulated,
            state.tracker,
            settings.tracking,
        )
        assert isinstance(tracked, steps.TrackedObjects) and len(tracked.boxes) == len(tracked.detections)
        mask = steps.report_mask(
            score, evidence.accumulated, tracked.boxes, prepared.full_size, settings.mask
        )
        # The boxes are fitted to the reported mask last (after tracking).
        detections = boxes_from_mask(
            tracked.detections, mask, prepared, settings.regions, motion.short.residual
        )
        # ... and the mask's outline is moved onto the frame's edges after that.
        mask = steps.snap_reported_mask(mask, frame.gray, detections, prepared, settings.mask)
        # The steps composed by hand give what the detector gives.
        np.testing.assert_array_equal(mask, want.mask)
        assert detections == want.detections
        assert camera_motion(motion.short.fit, prepared) == want.camera


def test_the_first_frame_only_keeps_the_frame():
    settings = DefaultSettings()
    for size in ((320, 180), (640, 360)):
        state = steps.SequenceState.fresh(settings.evidence, settings.tracking)
        image = make_sequence(1, size=size, motion="pan", seed=1).frames[0]
        frame = FrameInput(0, image, cv2.cvtColor(image, cv2.COLOR_BGR2GRAY))
        assert (
            steps.prepare_frames(
                frame,
                None,
                settings.frame,
                state.frames,
                colour=True,
                keep=steps.history_length(settings.motion),
            )
            is None
        )
        assert list(state.frames.working) == [0]
        assert state.frames.working[0].shape == (144, 256)


def test_each_setting_belongs_to_one_group_and_is_documented_there():
    names = [f.name for f in DefaultSettings.setting_fields()]
    assert len(names) == len(set(names)) == len(SETTING_GROUP)
    for group, cls in GROUPS.items():
        assert {f.name for f in dataclasses.fields(cls)} == {
            n for n, g in SETTING_GROUP.items() if g == group
        }
        undocumented = [f.name for f in dataclasses.fields(cls) if f.name not in cls.__doc__]
        assert not undocumented, f"{cls.__name__}: {undocumented}"
    # The overview lists every setting under its group.
    doc = DefaultSettings.__doc__
    for name, group in SETTING_GROUP.items():
        # The group's entry: its header line and the more deeply indented lines under it.
        section = re.search(rf"^    {group} : \w+\n((?:        .*\n)+)", doc, re.M).group(1)
        assert f"``{name}``" in section, f"{name} not listed under {group}"
    # No group name is also a setting name (flat names are unambiguous).
    assert not set(GROUPS) & set(SETTING_GROUP)
    assert settings_module.DefaultSettings is DefaultSettings


def test_flat_names_reach_their_group():
    flat = DefaultSettings(min_hits=3, hug_bins=8, work_width=200)
    grouped = DefaultSettings(
        tracking=TrackSettings(min_hits=3),
        mask=MaskSettings(hug_bins=8),
        frame=dataclasses.replace(DefaultSettings().frame, work_width=200),
    )
    assert flat == grouped
    assert flat.min_hits == flat.tracking.min_hits == 3 and flat.hug_bins == 8 and flat.work_width == 200
    with pytest.raises(TypeError, match="no_such"):
        DefaultSettings(no_such=1)
    with pytest.raises(AttributeError):
        _ = flat.no_such
    # Setting a flat name replaces its group: a copy sharing the untouched groups is not changed.
    copy = dataclasses.replace(flat, max_misses=9)
    assert copy.mask is flat.mask and copy.max_misses == 9 and flat.max_misses == 5
    copy.hug_bins = 4
    assert copy.hug_bins == 4 and flat.hug_bins == 8 and flat.mask.hug_bins == 8


def test_every_flat_name_is_a_set_key_of_the_profile():
    for name in SETTING_GROUP:
        assert has_setting("default", name)
    assert not has_setting("default", "tracking")
    detector = build_detector("default", {"min_hits": "3", "mask_hug": "off", "camera_method": "lmeds"})
    assert detector.settings.tracking.min_hits == 3
    assert detector.settings.mask.mask_hug is False
    assert detector.settings.motion.camera_method == "lmeds"


def test_settings_changed_on_a_built_detector_take_effect_as_before():
    # Settings are read when used (as in 0.1): a setting changed after construction acts from the next
    # frame on, like one given at construction.
    frames = _frames()
    changed = DefaultDetector()
    changed.settings.long_gap = 0
    changed.settings.min_hits = 1
    built = DefaultDetector(DefaultSettings(long_gap=0, min_hits=1))
    _same(_run(built, frames), _run(changed, frames))
    assert _run(DefaultDetector(), frames)[1].detections == []  # min_hits 2: not reported at its first hit


@pytest.mark.parametrize("size", [(1278, 718), (1366, 768), (2558, 1438)])
def test_a_frame_a_few_pixels_short_of_halving_is_averaged_not_sampled(size):
    # A pixel's own noise (the sensor's, the coding's) is averaged away by shrinking, as an area
    # resize to the working size averages it. These frames are a few pixels short of halving
    # exactly onto the working size: a linear resize of what is left (a factor just under 2) read
    # single source pixels over wide bands and kept 1.45x the noise; the flow on such frames lost
    # most objects (uav-car14 cropped by 2 px to 1278x718: 72 -> 29 frames found).
    w, h = size
    noise = np.random.default_rng(0).integers(0, 256, (h, w)).astype(np.uint8)
    work = steps.working_size((h, w), DefaultSettings().frame)
    averaged = cv2.resize(noise, work, interpolation=cv2.INTER_AREA)
    small = steps.shrink(noise, work)
    assert small.shape == averaged.shape
    assert float(small.std()) <= 1.05 * float(averaged.std()), "the working image keeps the pixel noise"
    colour = steps.shrink(np.dstack([noise] * 3), work)  # the colour fill's frame, the same way
    assert colour.shape[:2] == small.shape and float(colour.std()) <= 1.05 * float(averaged.std())
