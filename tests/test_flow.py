"""Flow at keypoints and on blocks (thesis 3.5): known shifts are recovered."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from motionscope.errors import InputError, OptionError
from motionscope.thesis.flow import block_flow, block_grid, keypoint_flow


def _texture(h, w, seed=0):
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur((rng.random((h, w)) * 255).astype(np.float32), (0, 0), 1.5)
    return cv2.normalize(img, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)


@pytest.fixture(scope="module")
def shifted_pair():
    """A 240x320 texture and its copy moved by a sub-pixel (2.6, -1.7) px."""
    big = _texture(280, 360)
    shift = np.float32([2.6, -1.7])
    moved = cv2.warpAffine(
        big, np.float32([[1, 0, shift[0]], [0, 1, shift[1]]]), (360, 280), flags=cv2.INTER_CUBIC
    )
    points = np.random.default_rng(2).uniform([20, 20], [300, 220], (60, 2)).astype(np.float32)
    return big[20:260, 20:340], moved[20:260, 20:340], points, shift


@pytest.mark.parametrize("search", ["window", "full"])
def test_ncc_recovers_subpixel_shift(shifted_pair, search):
    g1, g2, points, shift = shifted_pair
    flow = keypoint_flow(g1, g2, points, search=search, window_radius=8)
    assert flow.valid.all()
    assert np.abs(flow.displacement - shift).max() < 0.5


def test_ncc_window_follows_prediction(shifted_pair):
    g1, g2, points, shift = shifted_pair
    # Without the prediction a 3 px window cannot reach the match: the peak mostly sits on the window
    # edge (invalid); where a spurious inner peak wins, the vector is wrong.
    far = cv2.warpAffine(g2, np.float32([[1, 0, 10], [0, 1, 0]]), (g2.shape[1], g2.shape[0]))
    inner = points[(points[:, 0] > 40) & (points[:, 0] < 280)]
    lost = keypoint_flow(g1, far, inner, window_radius=3)
    assert lost.valid.mean() < 0.3
    assert (np.abs(lost.displacement - (shift + [10, 0])).max(axis=1) > 1).all()
    found = keypoint_flow(g1, far, inner, window_radius=3, predicted=inner + [12.6, -1.7])
    assert found.valid.all()
    assert np.abs(found.displacement - (shift + [10, 0])).max() < 0.5


def test_patches_at_the_border_are_zero_padded(shifted_pair):
    g1, g2, _, shift = shifted_pair
    corner = np.float32([[2, 2], [317, 237]])
    flow = keypoint_flow(g1, g2, corner, window_radius=6)
    assert flow.points2.shape == (2, 2) and np.isfinite(flow.points2).all()


def test_flat_patch_is_invalid():
    g = np.full((60, 80), 128, np.uint8)
    flow = keypoint_flow(g, g, np.float32([[40, 30]]))
    assert not flow.valid.any()


def test_lk_recovers_shift(shifted_pair):
    g1, g2, points, shift = shifted_pair
    flow = keypoint_flow(g1, g2, points, method="lk")
    assert flow.valid.mean() > 0.9
    assert np.abs(flow.displacement[flow.valid] - shift).max() < 0.5


@pytest.mark.parametrize("method", ["block_sad", "block_xcorr"])
def test_block_methods_recover_integer_shift(method):
    big = _texture(120, 160, seed=3)
    g1 = big[10:74, 10:106]  # 64 x 96 -> 8 x 12 blocks
    g2 = big[10 + 2 : 74 + 2, 10 - 3 : 106 - 3]  # content moves (+3, -2)
    flow = block_flow(g1, g2, method, block_size=8, search_radius=6 if method == "block_sad" else None)
    assert len(flow) == 8 * 12
    inner = (
        (flow.points1[:, 0] > 8)
        & (flow.points1[:, 0] < 86)
        & (flow.points1[:, 1] > 8)
        & (flow.points1[:, 1] < 56)
    )
    np.testing.assert_array_equal(flow.displacement[inner], np.tile([3.0, -2.0], (inner.sum(), 1)))


def test_block_grid_centres():
    grid = block_grid((16, 24), 8)
    np.testing.assert_array_equal(grid[:2], [[3.5, 3.5], [11.5, 3.5]])
    assert len(grid) == 6


def test_block_methods_via_keypoint_flow_use_the_grid():
    g = _texture(32, 48)
    flow = keypoint_flow(g, g, np.zeros((1, 2)), method="block_sad")
    assert len(flow) == 4 * 6 and flow.method == "block_sad"
    np.testing.assert_array_equal(flow.displacement, 0)


def test_bad_arguments_raise_the_librarys_own_errors():
    # They were ValueError, ZeroDivisionError and AttributeError, which `except MotionscopeError` missed.
    g = np.zeros((20, 20), np.uint8)
    with pytest.raises(OptionError, match="unknown flow method 'farneback'"):
        keypoint_flow(g, g, np.zeros((1, 2)), method="farneback")
    with pytest.raises(OptionError, match="unknown block flow method"):
        block_flow(g, g, "ncc")
    with pytest.raises(InputError, match="two grayscale frames of one size"):
        keypoint_flow(g, g[:10], np.zeros((1, 2)))
    with pytest.raises(InputError, match=r"points must be \(N, 2\)"):
        keypoint_flow(g, g, np.array([1.0, 2.0, 3.0]))
    with pytest.raises(OptionError, match="block_size must be"):
        block_flow(g, g, "block_sad", 0)
    with pytest.raises(InputError, match="hold no whole 8-px block"):
        block_flow(g[:4, :4], g[:4, :4], "block_sad", 8)
