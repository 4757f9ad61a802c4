"""Keypoint API (thesis 3.3): SURF / SIFT / Harris behind one interface, matching and the k-means baseline."""

import cv2
import numpy as np
import pytest

from motionscope.errors import OptionError
from motionscope.thesis.keypoints import (
    Keypoints,
    describe_keypoints,
    detect_keypoints,
    kmeans_points,
    match_descriptors,
)


def _texture(shape=(200, 260), seed=0):
    rng = np.random.default_rng(seed)
    noise = cv2.GaussianBlur(rng.random(shape).astype(np.float32), (0, 0), 2.0)
    noise = (noise - noise.min()) / (noise.max() - noise.min())
    return np.round(255 * noise).astype(np.uint8)


def _square():
    image = np.full((120, 160), 30, np.uint8)
    image[30:90, 50:110] = 220
    return cv2.GaussianBlur(image, (3, 3), 0.8)


@pytest.mark.parametrize("method", ["surf", "sift", "harris"])
def test_keypoints_fields_and_descriptors(method):
    image = _texture()
    keypoints = detect_keypoints(image, method)
    n = len(keypoints)
    assert n > 10
    assert keypoints.method == method
    assert keypoints.xy.shape == (n, 2) and keypoints.xy.dtype == np.float32
    for name, dtype in [("scale", np.float32), ("response", np.float32), ("orientation", np.float32)]:
        field = getattr(keypoints, name)
        assert field.shape == (n,) and field.dtype == dtype, name
    assert keypoints.laplacian.dtype == np.int8
    assert np.all(np.diff(keypoints.response) <= 0), "strongest first"
    assert np.all(keypoints.orientation == 0), "upright by default"
    kept, descriptors = describe_keypoints(image, keypoints)
    assert descriptors.dtype == np.float32
    assert descriptors.shape == (len(kept), 128 if method == "sift" else 64)
    assert 0 < len(kept) <= n
    if method == "surf":
        assert set(np.unique(kept.laplacian)).issubset({-1, 1})
    if method == "harris":
        assert np.all(kept.scale == 1.0)


@pytest.mark.parametrize("method", ["surf", "sift", "harris"])
@pytest.mark.parametrize("shape", [(1, 1), (2, 2), (2, 50), (20, 1)])
def test_frames_a_pixel_or_two_across_give_no_keypoints_not_an_error(method, shape):
    # OpenCV's SIFT threw on such an image even with no points to describe.
    image = np.full(shape, 128, np.uint8)
    kept, descriptors = describe_keypoints(image, detect_keypoints(image, method))
    assert len(kept) == 0 and descriptors.shape == (0, 128 if method == "sift" else 64)


def test_max_points_mask_and_threshold():
    image = _texture(seed=1)
    every = detect_keypoints(image, "surf")
    assert len(detect_keypoints(image, "surf", max_points=7)) == 7
    assert len(detect_keypoints(image, "surf", threshold=5000)) < len(every)
    mask = np.zeros(image.shape, np.uint8)
    mask[:, : image.shape[1] // 2] = 255
    left = detect_keypoints(image, "surf", mask=mask)
    assert 0 < len(left) < len(every)
    assert np.all(left.xy[:, 0] < image.shape[1] // 2 + 0.5)
    for method in ("sift", "harris"):
        limited = detect_keypoints(image, method, max_points=5, mask=mask)
        assert len(limited) == 5 and np.all(limited.xy[:, 0] < image.shape[1] // 2 + 0.5)
    with pytest.raises(OptionError):
        detect_keypoints(image, "surf", mask=np.ones((3, 3), np.uint8))


def test_unknown_method_raises_option_error():
    image = _texture()
    with pytest.raises(OptionError):
        detect_keypoints(image, "orb")
    with pytest.raises(OptionError):
        describe_keypoints(image, Keypoints.empty("surf"), method="brief")


def test_harris_finds_the_four_corners_of_a_square():
    keypoints = detect_keypoints(_square(), "harris", max_points=4)
    assert len(keypoints) == 4
    corners = np.float32([[50, 30], [109, 30], [50, 89], [109, 89]])
    distance = np.linalg.norm(corners[:, None, :] - keypoints.xy[None, :, :], axis=2)
    assert np.all(distance.min(axis=1) < 2.5)


def test_sift_upright_and_oriented():
    image = _texture(seed=2)
    upright = detect_keypoints(image, "sift")
    oriented = detect_keypoints(image, "sift", upright=False)
    assert len(oriented) >= len(upright)
    assert np.any(oriented.orientation != 0)
    kept, descriptors = describe_keypoints(image, oriented)
    assert descriptors.shape == (len(kept), 128)


def test_surf_oriented_keypoints_have_orientations():
    keypoints = detect_keypoints(_texture(seed=4), "surf", upright=False)
    assert np.any(keypoints.orientation != 0)
    assert np.all(np.abs(keypoints.orientation) <= np.pi + 1e-6)


def test_match_descriptors_identity_ratio_and_cross_check():
    rng = np.random.default_rng(0)
    d1 = rng.normal(size=(50, 64)).astype(np.float32)
    order = rng.permutation(50)
    d2 = d1[order] + 0.01 * rng.normal(size=(50, 64)).astype(np.float32)
    matches = match_descriptors(d1, d2)
    assert matches.shape == (50, 2) and matches.dtype == np.int64
    np.testing.assert_array_equal(order[matches[:, 1]], matches[:, 0])
    # Two equally good candidates: the ratio test rejects the match.
    ambiguous = np.vstack([d1[:1], d1[:1] + 1e-4, d1[1:2]])
    assert len(match_descriptors(d1[:1], ambiguous, ratio=0.8)) == 0
    # Many query points share one nearest candidate: cross-check keeps only the true one.
    queries = np.vstack([d1[0], d1[0] + 0.3 * rng.normal(size=64).astype(np.float32)])
    crossed = match_descriptors(queries, d1[:5], ratio=1.0, cross_check=True)
    assert crossed.tolist() == [[0, 0]]
    assert match_descriptors(np.zeros((0, 64)), d1).shape == (0, 2)
    single = match_descriptors(d1[:3], d1[:1])
    assert single.shape == (3, 2)
    with pytest.raises(OptionError):
        match_descriptors(d1, np.zeros((4, 32)))


def test_kmeans_separates_three_clouds():
    rng = np.random.default_rng(3)
    centres = np.array([[20.0, 20.0], [200.0, 40.0], [110.0, 180.0]])
    points = np.vstack([c + rng.normal(0, 5, size=(60, 2)) for c in centres])
    truth = np.repeat(np.arange(3), 60)
    labels, found = kmeans_points(points, 3, seed=0)
    assert labels.shape == (180,) and found.shape == (3, 2)
    for cluster in range(3):
        assert len(np.unique(labels[truth == cluster])) == 1
    assert len(np.unique(labels)) == 3
    distance = np.linalg.norm(centres[:, None, :] - found[None, :, :], axis=2)
    assert np.all(distance.min(axis=1) < 2.0)
    again, _ = kmeans_points(points, 3, seed=0)
    np.testing.assert_array_equal(labels, again)


def test_kmeans_edge_cases():
    points = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 1.0]])
    labels, centres = kmeans_points(points, 1)
    np.testing.assert_array_equal(labels, [0, 0, 0])
    np.testing.assert_allclose(centres, [[2 / 3, 2 / 3]])
    labels, _ = kmeans_points(points, 3)
    assert len(np.unique(labels)) >= 2
    with pytest.raises(OptionError):
        kmeans_points(points, 4)
    with pytest.raises(OptionError):
        kmeans_points(points, 0)
