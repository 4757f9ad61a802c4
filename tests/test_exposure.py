"""The default profile's exposure lift (:class:`~motionscope.contrast.ExposureLift`) on real footage.

Video shot too dark was a failure kind found by dimming the DAVIS train clips to 35 % (an
underexposure by 1.5 stops): J 0.625 -> 0.552 and box F1 0.786 -> 0.651, because the gray-level
noise, texture and overlay limits the profile was tuned with stop holding.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import motionscope as ms
from motionscope.engine import EngineSettings
from motionscope.errors import OptionError
from motionscope.motion.tracking import box_iou
from tests.conftest import davis_frames


def _hits(results, boxes) -> int:
    return sum(
        bool(r.detections)
        and box_iou(np.array([gt], float), np.array([d.box for d in r.detections], float)).max() >= 0.5
        for r, gt in zip(results, boxes, strict=True)
    )


def test_an_underexposed_clip_is_found_as_when_exposed_normally():
    frames, boxes = davis_frames("paragliding", 30)
    dim = [(f * 0.35).astype(np.uint8) for f in frames]
    normal = _hits(ms.detect(frames), boxes)
    without = _hits(ms.detect(dim, exposure_floor=0), boxes)
    lifted = _hits(ms.detect(dim), boxes)
    assert lifted >= 20 and lifted >= normal - 6, (normal, without, lifted)
    assert without <= lifted / 2, (normal, without, lifted)


def test_footage_exposed_as_usual_is_left_exactly_as_it_is():
    frames, _ = davis_frames("paragliding", 12)  # its brightest pixels are near 200 (floor 160)

    def records(floor):
        return [
            {k: v for k, v in r.to_dict().items() if k != "timings_ms"}
            for r in ms.detect(frames, exposure_floor=floor)
        ]

    assert records(None) == records(0)


def test_the_thesis_profile_keeps_its_own_contrast_step_alone():
    assert EngineSettings().exposure_floor == 160.0
    assert EngineSettings(profile="thesis").exposure_floor == 0.0
    assert EngineSettings(profile="thesis", exposure_floor=120).exposure_floor == 120
    with pytest.raises(OptionError, match="exposure-floor"):
        list(ms.detect([np.zeros((32, 32, 3), np.uint8)] * 2, exposure_floor=-5))


def test_the_lift_drops_at_once_where_it_would_clip_a_brightening_frame():
    from motionscope.contrast import ExposureLift
    from motionscope.synthetic import make_sequence

    lift = ExposureLift()
    frames = make_sequence(12, size=(160, 120), motion="pan", seed=3).frames
    for k in range(6):  # a dark opening: the gain climbs to its most
        lift.update((frames[k] // 8).max(axis=2))
    assert lift.gain > 3.0
    bright = frames[6].max(axis=2)
    gain = lift.update(bright)  # the fade-in is over: smoothed, the gain would stay near 4
    assert gain * np.percentile(bright, 99) <= 255.5 and gain < 1.5
    # a fade-in from black is found two frames after it lights up, not eight
    seq = make_sequence(16, size=(160, 120), motion="pan", seed=3)
    gains = np.r_[np.zeros(2), np.linspace(0.1, 1, 4), np.ones(10)]
    faded = [(f * g).astype(np.uint8) for f, g in zip(seq.frames, gains, strict=True)]
    found = [len(r.detections) for r in ms.detect(faded, recognise=False)]
    assert all(found[6:]), found


def test_black_frames_have_no_reliable_camera_fit_and_a_run_of_unreliable_fits_is_a_warning(tmp_path, capsys):
    from motionscope.cli.main import main
    from motionscope.synthetic import make_sequence

    seq = make_sequence(16, size=(160, 120), motion="pan", seed=3)
    # black, each a level off the one before, so that none is a repeat of it (repeats are no fits)
    black = [np.full_like(f, k % 2) for k, f in enumerate(seq.frames)]
    faded = [f if 4 <= k < 8 else b for k, (f, b) in enumerate(zip(seq.frames, black, strict=True))]
    results = list(ms.detect(faded, recognise=False))
    # the black frames' "fit" would be the prediction passed off as a measurement
    # the first frame after them is measured against a black one: no fit either
    assert [r.camera.reliable for r in results[4:8]] == [False, True, True, True]
    assert [r.camera.reliable for r in results[8:]] == [False] * 8
    clip = tmp_path / "mostly_black"  # PNGs: a video's coding would make the black frames repeats
    clip.mkdir()
    for k, frame in enumerate(faded):
        cv2.imwrite(str(clip / f"{k:03d}.png"), frame)
    out = tmp_path / "run"
    assert main(["detect", str(clip), "--out", str(out), "--quiet", "--no-recognition"]) == 0
    err = capsys.readouterr().err
    assert "the camera fit was unreliable on" in err
    summary = (out / "summary.json").read_text()
    assert "the camera fit was unreliable on" in summary


def test_a_saturated_colour_lit_frame_is_not_lifted_into_clipping():
    # blue-lit: dark in gray (the 99th percentile near 70), bright in its blue channel; the gain
    # multiplies every channel, so a gain read on gray (2.2) clipped most of the blue
    from motionscope.contrast import ExposureLift
    from motionscope.synthetic import make_sequence

    frame = make_sequence(2, size=(160, 120), motion="pan", seed=3).frames[0]
    blue = np.clip(frame * np.array([1.0, 0.25, 0.1]), 0, 255).astype(np.uint8)
    lift = ExposureLift()
    gain = lift.update(blue)
    assert gain * np.percentile(blue.max(axis=2), 99) <= 255.5
    assert np.mean(lift.apply(blue)[..., 0] == 255) < 0.02
    assert ExposureLift().update(cv2.cvtColor(blue, cv2.COLOR_BGR2GRAY)) > 2.0  # gray alone reads it dark
