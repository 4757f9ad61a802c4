"""The default profile's exposure lift (:class:`~motionscope.contrast.ExposureLift`) on real footage.

Video shot too dark was a failure kind found by dimming the DAVIS train clips to 35 % (an
underexposure by 1.5 stops): J 0.625 -> 0.552 and box F1 0.786 -> 0.651, because the gray-level
noise, texture and overlay limits the profile was tuned with stop holding.
"""

from __future__ import annotations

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
