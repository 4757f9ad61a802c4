"""Colour measurement (thesis 3.8, Table 3-4): threshold conversion, masks, specks, regions, loader."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from motionscope.errors import InputError
from motionscope.recognition.colour import (
    THESIS_COLOURS,
    ColourThreshold,
    colour_mask,
    colour_masks,
    colour_regions,
    load_colour_thresholds,
    matlab_rgb2hsv,
    opencv_ranges,
    remove_specks,
    to_hsv,
)


@pytest.fixture(scope="module")
def thresholds():
    return load_colour_thresholds()


def test_packaged_file_keeps_the_thesis_table(thresholds):
    table = {
        "red": ((0.80, 1.00), (0.58, 1.00), (0.55, 1.00)),
        "green": ((0.15, 0.50), (0.36, 1.00), (0.20, 0.80)),
        "blue": ((0.60, 0.68), (0.85, 1.00), (0.32, 0.63)),
        "white": ((0.00, 1.00), (0.00, 0.36), (0.60, 1.00)),
        "gray": ((0.55, 0.70), (0.03, 0.15), (0.40, 0.65)),
    }
    for name in THESIS_COLOURS:
        th = thresholds.colours[name]
        assert (th.hue, th.saturation, th.value) == table[name]
    assert thresholds.min_area_px == 6


def test_opencv_ranges_scale_matlab_units():
    lo, hi = opencv_ranges(ColourThreshold("green", (0.15, 0.50), (0.36, 1.0), (0.20, 0.80)))[0]
    assert lo.tolist() == [27, 92, 51] and hi.tolist() == [90, 255, 204]


def test_hue_high_of_one_closes_the_circle_and_low_above_high_wraps():
    red = opencv_ranges(ColourThreshold("red", (0.80, 1.00), (0.58, 1.0), (0.55, 1.0)))
    assert [(int(lo[0]), int(hi[0])) for lo, hi in red] == [(144, 179), (0, 0)]
    brown = opencv_ranges(ColourThreshold("brown", (0.97, 0.13), (0.25, 0.8), (0.12, 0.7)))
    assert [(int(lo[0]), int(hi[0])) for lo, hi in brown] == [(175, 179), (0, 23)]


def _single(bgr):
    return np.full((8, 8, 3), bgr, np.uint8)


@pytest.mark.parametrize(
    "bgr, colour, expected",
    [
        ((0, 150, 0), "green", True),  # H 1/3, S 1, V 0.59
        ((0, 255, 0), "green", False),  # V 1.0 is above the thesis's 0.80
        ((60, 40, 230), "red", True),  # hue just below 1.0
        ((40, 40, 230), "red", True),  # hue exactly 0 counts as 1.0
        ((0, 0, 255), "red", True),  # pure red: hue 0 counts as 1.0
        ((250, 250, 250), "white", True),
        ((160, 40, 20), "blue", True),  # H ~0.64, S 0.875, V 0.63
        ((135, 125, 120), "gray", True),  # H ~0.61, S 0.11, V 0.53
        ((250, 250, 250), "gray", False),
    ],
)
def test_known_pixels(thresholds, bgr, colour, expected):
    mask = colour_masks(_single(bgr), thresholds, [colour])[colour]
    assert bool(mask.all()) is expected


def test_opencv_masks_agree_with_matlab_formula(thresholds):
    rng = np.random.default_rng(0)
    bgr = rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)
    hsv_m = matlab_rgb2hsv(bgr[..., ::-1])
    hsv_cv = to_hsv(bgr)
    for name in THESIS_COLOURS:
        th = thresholds.colours[name]
        h, s, v = hsv_m[..., 0], hsv_m[..., 1], hsv_m[..., 2]
        hue_ok = (h >= th.hue[0]) & (h <= th.hue[1])
        if th.hue[1] >= 1.0:
            hue_ok |= h == 0.0
        ref = (
            hue_ok
            & (s >= th.saturation[0])
            & (s <= th.saturation[1])
            & (v >= th.value[0])
            & (v <= th.value[1])
        )
        got = colour_mask(hsv_cv, th, min_area=0) > 0
        # only 8-bit quantisation at the range limits may differ
        assert (ref == got).mean() > 0.98, name


def test_specks_under_six_pixels_are_removed():
    mask = np.zeros((20, 20), np.uint8)
    mask[1, 1:6] = 255  # 5 px
    mask[10, 2:8] = 255  # 6 px
    out = remove_specks(mask, 6)
    assert not out[1].any() and out[10, 2:8].all() and int((out > 0).sum()) == 6


def test_regions_have_box_centroid_area_position():
    mask = np.zeros((90, 90), np.uint8)
    mask[60:80, 5:25] = 255
    (region,) = colour_regions(mask, "green")
    assert region.box == (5, 60, 25, 80)
    assert region.area == 400
    assert region.centroid == pytest.approx((14.5, 69.5))
    assert region.position == "bottom-left"


def _write(tmp_path, doc):
    p = tmp_path / "t.json"
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


@pytest.mark.parametrize(
    "doc",
    [
        "{not json",
        {"colours": {}},
        {"colours": {"x": {"h": [0, 1], "s": [0, 1]}}},
        {"colours": {"x": {"h": [0, 1.5], "s": [0, 1], "v": [0, 1]}}},
        {"colours": {"x": {"h": [0, 1], "s": [0.9, 0.1], "v": [0, 1]}}},
        {"colours": {"x": {"h": ["a", 1], "s": [0, 1], "v": [0, 1]}}},
        {"colours": {"x": {"h": [0, 1], "s": [0, 1], "v": [0, 1]}}, "min_area_px": -1},
        [1, 2],
    ],
)
def test_loader_rejects_malformed_files(tmp_path, doc):
    with pytest.raises(InputError):
        load_colour_thresholds(_write(tmp_path, doc))


def test_loader_missing_file(tmp_path):
    with pytest.raises(InputError):
        load_colour_thresholds(tmp_path / "absent.json")


def test_bad_image_shape_is_input_error(thresholds):
    with pytest.raises(InputError):
        colour_masks(np.zeros((4, 4), np.uint8), thresholds)


def test_masks_are_uint8_same_size(thresholds):
    img = cv2.resize(_single((0, 150, 0)), (33, 17))
    masks = colour_masks(img, thresholds)
    assert set(THESIS_COLOURS) <= set(masks)
    assert all(m.shape == (17, 33) and m.dtype == np.uint8 for m in masks.values())
