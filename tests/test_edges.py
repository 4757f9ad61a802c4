"""Edge pre-filter (thesis 3.2): every method returns a binary map with edges on a square's border."""

import cv2
import numpy as np
import pytest

from motionscope.errors import OptionError
from motionscope.thesis.edges import EDGE_METHODS, edge_filter


def _square_image() -> tuple[np.ndarray, np.ndarray]:
    image = np.full((120, 160), 40, np.uint8)
    image[30:90, 50:110] = 200
    # Noise-free: Matlab's automatic Canny thresholds (70 % of pixels are non-edges) pick up any noise on a
    # mostly flat synthetic image.
    image = cv2.GaussianBlur(image, (5, 5), 1.0)
    border = np.zeros(image.shape, bool)
    border[30:90, 50:110] = True
    border ^= cv2.erode(border.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    return image, border


@pytest.mark.parametrize("method", [m for m in EDGE_METHODS if m != "none"])
def test_edges_lie_on_the_square_border(method):
    image, border = _square_image()
    edges = edge_filter(image, method)
    assert edges.dtype == np.uint8 and edges.shape == image.shape
    assert set(np.unique(edges)).issubset({0, 255})
    on = edges > 0
    near_border = cv2.dilate(border.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert on.sum() > 100
    assert (on & near_border).sum() / on.sum() > 0.9, "edges away from the square's border"
    # The border itself is found: most border pixels have an edge within 2 px.
    reached = cv2.dilate(on.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert (reached & border).sum() / border.sum() > 0.8


def test_thin_edges_for_gradient_methods():
    image, _ = _square_image()
    for method in ("sobel", "prewitt", "canny"):
        edges = edge_filter(image, method) > 0
        # A 60x60 square has a 236-pixel border; thinned edges are about one pixel wide.
        assert edges.sum() < 3 * 240, method


def test_none_returns_input_and_method_name_is_case_insensitive():
    image, _ = _square_image()
    assert edge_filter(image, "none") is image
    np.testing.assert_array_equal(edge_filter(image, "Prewitt"), edge_filter(image, "prewitt"))


def test_flat_image_has_no_edges():
    flat = np.full((50, 50), 128, np.uint8)
    for method in ("sobel", "prewitt", "canny", "zerocross"):
        assert not edge_filter(flat, method).any(), method


def test_unknown_method_and_bad_image():
    image, _ = _square_image()
    with pytest.raises(OptionError):
        edge_filter(image, "roberts-cross")
    with pytest.raises(OptionError):
        edge_filter(np.zeros((5, 5, 3), np.uint8), "sobel")
