"""Our SURF (thesis 3.3, Bay et al. 2008): blob positions and scales, translation covariance, matching."""

import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from motionscope.errors import OptionError
from motionscope.thesis import surf
from motionscope.thesis.keypoints import describe_keypoints, detect_keypoints, match_descriptors


def _blob_image(blobs, shape=(220, 320), background=60.0, amplitude=150.0):
    """Gaussian blobs ``(x, y, sigma, sign)`` on a flat background."""
    yy, xx = np.mgrid[: shape[0], : shape[1]].astype(np.float64)
    image = np.full(shape, background)
    for x, y, sigma, sign in blobs:
        image += sign * amplitude * np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * sigma**2))
    return np.clip(np.round(image), 0, 255).astype(np.uint8)


def _texture(shape, seed=0, blur=2.0):
    rng = np.random.default_rng(seed)
    noise = cv2.GaussianBlur(rng.random(shape).astype(np.float32), (0, 0), blur)
    noise = (noise - noise.min()) / (noise.max() - noise.min())
    return np.round(255 * noise).astype(np.uint8)


def _data_root() -> Path | None:
    root = os.environ.get("MOTIONSCOPE_DATA")
    path = Path(root) if root else Path(__file__).resolve().parents[1].parent / "shared" / "data"
    return path if path.is_dir() else None


def test_filter_sizes_follow_bay():
    assert [surf.filter_size(0, i) for i in range(4)] == [9, 15, 21, 27]
    assert [surf.filter_size(1, i) for i in range(4)] == [15, 27, 39, 51]
    assert [surf.filter_size(2, i) for i in range(4)] == [27, 51, 75, 99]


def test_integral_image():
    image = np.arange(12, dtype=np.uint8).reshape(3, 4)
    table = surf.integral_image(image)
    assert table.shape == (4, 5)
    assert table[3, 4] == image.sum()
    assert table[2, 3] == image[:2, :3].sum()


@pytest.mark.parametrize("sigma", [3.0, 4.5, 6.0, 9.0])
def test_blob_position_and_scale(sigma):
    x, y = 160.3, 110.6
    points = surf.detect_surf(_blob_image([(x, y, sigma, 1)]), threshold=1000)
    assert len(points.scale) >= 1
    best = 0  # sorted by response
    assert np.hypot(points.xy[best, 0] - x, points.xy[best, 1] - y) < 0.5
    # Box-filter SURF peaks near s = 0.72 sigma for a Gaussian blob (see the surf module docstring).
    assert points.scale[best] == pytest.approx(0.72 * sigma, rel=0.15)
    # Bright blob on a dark background: negative trace.
    assert points.laplacian[best] == -1


def test_scale_grows_linearly_with_sigma_and_dark_blobs_flip_laplacian():
    blobs = [(70, 70, 3.0, 1), (240, 70, 6.0, 1), (70, 170, 4.0, -1), (240, 160, 8.0, -1)]
    points = surf.detect_surf(_blob_image(blobs, background=128.0, amplitude=100.0), threshold=1000)
    found = {}
    for bx, by, sigma, sign in blobs:
        distance = np.hypot(points.xy[:, 0] - bx, points.xy[:, 1] - by)
        i = int(np.argmin(distance))
        assert distance[i] < 1.0
        assert points.laplacian[i] == -sign
        found[sigma] = points.scale[i]
    assert found[6.0] / found[3.0] == pytest.approx(2.0, rel=0.15)
    assert found[8.0] / found[4.0] == pytest.approx(2.0, rel=0.15)


def test_translation_covariance():
    big = _texture((300, 400), seed=3)
    height, width = 240, 320
    first = big[20 : 20 + height, 20 : 20 + width]
    shifted = big[13 : 13 + height, 7 : 7 + width]  # content moves by (+13, +7)
    a = surf.detect_surf(first)
    b = surf.detect_surf(shifted)
    assert len(a.scale) > 50
    expected = a.xy + np.float32([13, 7])
    inside = (expected[:, 0] > 40) & (expected[:, 0] < width - 40)
    inside &= (expected[:, 1] > 40) & (expected[:, 1] < height - 40)
    distance = np.linalg.norm(expected[inside, None, :] - b.xy[None, :, :], axis=2)
    nearest = distance.min(axis=1)
    assert (nearest < 1.0).mean() > 0.9
    # Octave-1 samples line up exactly under an integer shift: most points move by exactly (13, 7).
    assert np.median(nearest) < 0.05


def test_descriptors_are_unit_length_and_match_a_shifted_copy():
    big = _texture((300, 400), seed=5)
    first = big[20:260, 20:340]
    shifted = big[13:253, 7:327]
    k1, d1 = describe_keypoints(first, detect_keypoints(first, "surf"))
    k2, d2 = describe_keypoints(shifted, detect_keypoints(shifted, "surf"))
    assert d1.shape == (len(k1), 64) and d1.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(d1, axis=1), 1.0, atol=1e-5)
    matches = match_descriptors(d1, d2, ratio=0.8)
    assert len(matches) > 0.5 * len(k1)
    error = np.linalg.norm(k1.xy[matches[:, 0]] + np.float32([13, 7]) - k2.xy[matches[:, 1]], axis=1)
    assert (error < 2.0).mean() > 0.9


def test_orientation_follows_a_90_degree_rotation():
    image = _texture((240, 240), seed=7, blur=2.5)
    rotated = np.ascontiguousarray(np.rot90(image))  # (x, y) -> (y, W - 1 - x); angles turn by -90 deg
    a = detect_keypoints(image, "surf", upright=False)
    b = detect_keypoints(rotated, "surf", upright=False)
    expected = np.column_stack([a.xy[:, 1], image.shape[1] - 1 - a.xy[:, 0]])
    distance = np.linalg.norm(expected[:, None, :] - b.xy[None, :, :], axis=2)
    pair = distance.argmin(axis=1)
    close = distance[np.arange(len(a)), pair] < 0.5
    assert close.sum() > 30
    turn = np.angle(np.exp(1j * (b.orientation[pair[close]] - a.orientation[close] + np.pi / 2)))
    assert (np.abs(turn) < np.deg2rad(10)).mean() > 0.8
    # Oriented descriptors then match across the rotation.
    k1, d1 = describe_keypoints(image, a)
    k2, d2 = describe_keypoints(rotated, b)
    matches = match_descriptors(d1, d2)
    p1 = np.column_stack([k1.xy[matches[:, 0], 1], image.shape[1] - 1 - k1.xy[matches[:, 0], 0]])
    error = np.linalg.norm(p1 - k2.xy[matches[:, 1]], axis=1)
    assert len(matches) > 30 and (error < 2.0).mean() > 0.9


def test_empty_and_flat_images():
    flat = np.full((100, 100), 77, np.uint8)
    points = surf.detect_surf(flat)
    assert points.xy.shape == (0, 2) and points.scale.shape == (0,)
    assert surf.describe_surf(flat, points.xy, points.scale).shape == (0, 64)
    tiny = surf.detect_surf(np.zeros((8, 8), np.uint8))
    assert len(tiny.scale) == 0
    with pytest.raises(OptionError):
        surf.detect_surf(np.zeros((10, 10), np.float32))


def test_max_points_keeps_the_strongest():
    image = _texture((200, 260), seed=9)
    every = surf.detect_surf(image)
    top = surf.detect_surf(image, max_points=10)
    assert len(top.scale) == 10
    np.testing.assert_allclose(top.response, every.response[:10])
    assert np.all(np.diff(every.response) <= 0)


def _real_frame() -> np.ndarray:
    root = _data_root()
    if root is None:
        pytest.skip("real data not found: set MOTIONSCOPE_DATA or provide ../shared/data")
    path = root / "davis2016-train" / "JPEGImages" / "480p" / "bus" / "00000.jpg"
    if not path.is_file():
        pytest.skip(f"real frame {path} is missing")
    return cv2.resize(cv2.imread(str(path), cv2.IMREAD_GRAYSCALE), (640, 360), interpolation=cv2.INTER_AREA)


def test_real_frame_counts_and_matching():
    frame = _real_frame()
    keypoints = detect_keypoints(frame, "surf")
    # Matlab's default MetricThreshold (1000) gives a few hundred points on 640x360 frames.
    assert 100 <= len(keypoints) <= 1500
    transform = np.float64([[1, 0, 13], [0, 1, 7]])
    shifted = cv2.warpAffine(frame, transform, (640, 360), borderMode=cv2.BORDER_REFLECT)
    k1, d1 = describe_keypoints(frame, keypoints)
    k2, d2 = describe_keypoints(shifted, detect_keypoints(shifted, "surf"))
    matches = match_descriptors(d1, d2, ratio=0.8)
    error = np.linalg.norm(k1.xy[matches[:, 0]] + np.float32([13, 7]) - k2.xy[matches[:, 1]], axis=1)
    assert len(matches) > 0.5 * len(k1)
    assert (error < 3.0).mean() > 0.9
