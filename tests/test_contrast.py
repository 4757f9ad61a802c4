"""Auto contrast (thesis 3.1): dark-to-bright ratio and Matlab ``histeq(im, 70)`` semantics; the
default profile's exposure lift."""

import warnings

import cv2
import numpy as np
import pytest

from motionscope.contrast import (
    ExposureLift,
    auto_contrast,
    dark_bright_ratio,
    histeq,
    histeq_lut,
    percentile_level,
)
from motionscope.errors import OptionError


def _image_from_counts(counts: dict[int, int], width: int = 100) -> np.ndarray:
    values = np.concatenate([np.full(n, v, np.uint8) for v, n in counts.items()])
    rng = np.random.default_rng(0)
    rng.shuffle(values)
    return values.reshape(-1, width)


def test_ratio_by_hand_and_dark_image_is_equalised():
    # 9000 pixels at 10 and 1000 at 200: mean dark count 9000/71, mean bright count 1000/185.
    image = _image_from_counts({10: 9000, 200: 1000})
    expected = (9000 / 71) / (1000 / 185)
    assert dark_bright_ratio(image) == pytest.approx(expected)
    result = auto_contrast(image)
    assert result.ratio == pytest.approx(expected)
    assert result.equalised
    assert result.image.shape == image.shape and result.image.dtype == np.uint8
    assert result.image.mean() > image.mean()


def test_bright_image_is_left_alone():
    image = np.arange(256, dtype=np.uint8).repeat(40).reshape(-1, 64)
    result = auto_contrast(image)
    assert result.ratio == pytest.approx(1.0)
    assert not result.equalised
    assert result.image is image


def test_ratio_limit_is_strict():
    # Ratio exactly 4 does not trigger ("greater than 4").
    image = _image_from_counts({5: 71 * 4 * 10, 100: 185 * 10}, width=10)
    assert dark_bright_ratio(image) == pytest.approx(4.0)
    assert not auto_contrast(image).equalised


def test_all_dark_image_gives_infinite_ratio_without_warnings():
    image = np.zeros((30, 40), np.uint8)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = auto_contrast(image)
    assert result.ratio == float("inf")
    assert result.equalised
    assert result.image.shape == image.shape


def test_histeq_matches_matlab_on_a_hand_example():
    # Matlab: histeq(uint8([0 0 1 1 2 2 3 3]), 2) -> [0 0 0 0 255 255 255 255]: cumulative counts 2,4,6,8
    # minus half-bin tolerances (0,1,1,0) against the flat target 4,8 pick levels 0,0,1,1.
    image = np.array([[0, 0, 1, 1, 2, 2, 3, 3]], np.uint8)
    np.testing.assert_array_equal(histeq(image, 2), [[0, 0, 0, 0, 255, 255, 255, 255]])
    # Three levels over four input levels: wanted 2,3,5,8 against targets 8/3, 16/3, 8 -> levels 0,1,1,2.
    np.testing.assert_array_equal(histeq(image, 3), [[0, 0, 128, 128, 128, 128, 255, 255]])


def test_histeq_lut_has_70_levels_and_flattens():
    rng = np.random.default_rng(1)
    # Many distinct levels, no single level holding more than 1/70 of the pixels.
    image = np.clip(rng.normal(90, 45, size=(200, 300)), 0, 255).astype(np.uint8)
    lut = histeq_lut(image, 70)
    assert np.all(np.diff(lut.astype(int)) >= 0), "the mapping must be monotonic"
    allowed = np.round(255 * np.arange(70) / 69).astype(np.uint8)
    assert set(np.unique(lut)).issubset(set(allowed))
    out = lut[image]
    levels = np.unique(out)
    assert 65 <= len(levels) <= 70
    # Flat target: the output CDF over the 70 levels is close to uniform.
    index = np.searchsorted(allowed, out.ravel())
    cdf = np.cumsum(np.bincount(index, minlength=70)) / out.size
    assert np.max(np.abs(cdf - np.arange(1, 71) / 70)) < 0.03


def test_colour_input_equalises_luminance():
    rng = np.random.default_rng(2)
    dark = rng.integers(0, 50, size=(40, 60, 3), dtype=np.uint8)
    dark[..., 2] = np.minimum(dark[..., 2].astype(int) + 20, 255)  # reddish tint
    result = auto_contrast(dark)
    assert result.equalised
    assert result.image.shape == dark.shape and result.image.dtype == np.uint8
    assert result.image.mean() > dark.mean() + 30
    # Red stays the dominant channel on average (chroma kept).
    means = result.image.reshape(-1, 3).mean(0)
    assert means[2] == means.max()


def test_bad_input_raises_option_error():
    with pytest.raises(OptionError):
        auto_contrast(np.zeros((4, 4), np.float32))
    with pytest.raises(OptionError):
        histeq_lut(np.zeros((4, 4), np.uint8), 1)


# -- the default profile's exposure lift ---------------------------------------------------------


def test_percentile_level_matches_numpy():
    rng = np.random.default_rng(4)
    gray = rng.integers(0, 256, (90, 120)).astype(np.uint8)
    for q in (1.0, 50.0, 99.0):
        assert percentile_level(gray, q) == int(np.percentile(gray, q, method="inverted_cdf"))


def test_exposure_lift_reads_the_brightest_channel_of_every_4th_pixel_of_every_4th_row():
    rng = np.random.default_rng(6)
    # Dark noise, with bright pixels everywhere but on the 4-px grid the level is read on: a gain
    # read on all pixels (or on another grid) would be under 2.
    frame = rng.integers(0, 81, (123, 157, 3)).astype(np.uint8)
    on_grid = np.zeros(frame.shape[:2], bool)
    on_grid[::4, ::4] = True
    frame[~on_grid, 1] = 250
    level = percentile_level(np.ascontiguousarray(frame[::4, ::4].max(axis=2)), 99.0)
    assert level <= 80
    assert ExposureLift(floor=160.0).update(frame) == pytest.approx(160.0 / level)
    gray = frame[:, :, 0].copy()
    assert ExposureLift(floor=160.0).update(gray) == pytest.approx(
        160.0 / percentile_level(np.ascontiguousarray(gray[::4, ::4]), 99.0)
    )


def test_exposure_lift_leaves_normal_frames_alone_and_lifts_dark_ones_to_the_floor():
    rng = np.random.default_rng(5)
    normal = rng.integers(0, 231, (120, 160, 3)).astype(np.uint8)  # brightest pixels near 230
    lift = ExposureLift(floor=160.0)
    lift.update(cv2.cvtColor(normal, cv2.COLOR_BGR2GRAY))
    assert not lift.applies() and lift.apply(normal) is normal
    dim = (normal * 0.35).astype(np.uint8)
    lift.reset()
    lift.update(cv2.cvtColor(dim, cv2.COLOR_BGR2GRAY))
    lifted = lift.apply(dim)
    assert lift.gain == pytest.approx(
        160.0 / percentile_level(cv2.cvtColor(dim, cv2.COLOR_BGR2GRAY), 99), rel=1e-6
    )
    assert abs(percentile_level(cv2.cvtColor(lifted, cv2.COLOR_BGR2GRAY), 99) - 160) <= 2
    assert lifted.dtype == np.uint8 and lifted.shape == dim.shape


def test_exposure_lift_follows_a_change_of_exposure_slowly_and_can_be_turned_off():
    lift = ExposureLift(floor=160.0, smoothing=0.1)
    dark, darker = np.full((40, 40), 80, np.uint8), np.full((40, 40), 40, np.uint8)
    assert lift.update(dark) == pytest.approx(2.0)
    gains = [lift.update(darker) for _ in range(30)]
    # Geometric steps of a tenth of the way in log gain: no jump between frames, 4x reached in time.
    assert all(b > a for a, b in zip(gains, gains[1:], strict=False))
    assert gains[0] == pytest.approx(2.0**0.9 * 4.0**0.1)
    assert gains[-1] == pytest.approx(4.0, rel=0.1)
    assert ExposureLift(floor=0.0).update(darker) == 1.0
    assert ExposureLift(floor=160.0, max_gain=3.0).update(np.full((8, 8), 10, np.uint8)) == 3.0


@pytest.mark.parametrize(
    "kwargs", [{"floor": -1.0}, {"floor": 300.0}, {"smoothing": 0.0}, {"smoothing": 1.5}, {"max_gain": 0.5}]
)
def test_exposure_lift_rejects_bad_settings(kwargs):
    with pytest.raises(OptionError):
        ExposureLift(**kwargs)
