"""Outlier elimination (thesis 3.6): each rule drops exactly the vectors built to trip it."""

from __future__ import annotations

import numpy as np
import pytest

from motionscope.errors import OptionError
from motionscope.thesis.camera import CameraShift
from motionscope.thesis.flow import Flow
from motionscope.thesis.outliers import THESIS_RULES, eliminate_outliers, point_spread

SHAPE = (360, 640)
# (displacement, how many, which rule must drop it)
GROUPS = [
    ((-5, -2), 30, "camera_length"),  # background: length 5 is the mode
    ((6, 8), 10, None),  # the moving object: length 10, angle 53 -> kept
    ((60, 45), 3, "too_long"),  # length 75 > 5 x 10
    ((7, 0), 4, "angle_0"),
    ((0, -9), 2, "angle_90"),
    ((0, 0), 2, None),  # no angle, not the mode: kept (Matlab atan(0/0) is NaN)
]


def _flow(spread_out=True, invalid=1):
    rng = np.random.default_rng(0)
    disp, expected = [], []
    for d, n, rule in GROUPS:
        disp += [d] * n
        expected += [rule] * n
    disp = np.array(disp, np.float32)
    n = len(disp)
    hi = [620, 340] if spread_out else [120, 80]
    p1 = rng.uniform([20, 20], hi, (n, 2)).astype(np.float32)
    valid = np.ones(n, bool)
    valid[:invalid] = False  # one background vector without a match
    expected[:invalid] = ["invalid"] * invalid
    return Flow(p1, p1 + disp, np.ones(n, np.float32), valid), np.array(expected, object)


def test_each_rule_drops_exactly_its_vectors():
    flow, expected = _flow()
    result = eliminate_outliers(flow, None, frame_shape=SHAPE)
    assert not result.skipped
    assert result.dominant_length == 5 and result.too_long_limit == 50
    assert result.counts == {
        "invalid": 1,
        "camera_length": 29,
        "too_long": 3,
        "angle_0": 4,
        "angle_90": 2,
        "camera_residual": 0,
    }
    np.testing.assert_array_equal(result.keep, expected == None)  # noqa: E711 (object array)


def test_rules_can_be_switched_off():
    flow, expected = _flow()
    result = eliminate_outliers(flow, None, rules=("camera_length",), frame_shape=SHAPE)
    assert result.counts["camera_length"] == 29
    assert sum(result.counts[r] for r in THESIS_RULES[1:]) == 0
    assert result.keep.sum() == len(expected) - 30


def test_bunched_points_skip_elimination():
    flow, _ = _flow(spread_out=False)
    assert point_spread(flow.points1, SHAPE) < 0.2
    result = eliminate_outliers(flow, None, frame_shape=SHAPE)
    assert result.skipped
    np.testing.assert_array_equal(result.keep, flow.valid)
    assert result.counts["camera_length"] == 0


def test_camera_shift_as_dominant_length():
    flow, expected = _flow()
    result = eliminate_outliers(flow, CameraShift(shift=10.0), dominant="camera_shift", frame_shape=SHAPE)
    # Now the object's length-10 vectors match the "camera shift" and go; the background stays.
    assert result.counts["camera_length"] == 10
    assert not result.keep[30:40].any()  # the object group
    assert result.keep[1:30].all()  # background (first vector is invalid)


def test_camera_residual_rule_drops_background():
    flow, expected = _flow()
    camera = CameraShift(shift=5.0, transform=np.array([[1, 0, -5], [0, 1, -2], [0, 0, 1.0]]))
    result = eliminate_outliers(flow, camera, rules=("camera_residual",), frame_shape=SHAPE)
    assert result.counts["camera_residual"] == 29
    assert result.keep.sum() == len(expected) - 30


def test_unknown_rule_raises():
    flow, _ = _flow()
    with pytest.raises(OptionError, match="unknown elimination rules"):
        eliminate_outliers(flow, None, rules=("angle_45",))
    with pytest.raises(OptionError, match="camera_shift is needed"):
        eliminate_outliers(flow, None, rules=("camera_residual",))
