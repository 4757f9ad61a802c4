"""Keypoint detection, description, matching and the k-means baseline (thesis section 3.3, "Evaluation of
Feature detection techniques and K-means clustering algorithm").

The thesis compares Harris corners, SURF and SIFT and clusters their points with k-means; SURF was chosen.
This module puts the three detectors behind one API used by the later stages:

* ``surf``: our numpy Fast-Hessian + SURF-64 (:mod:`motionscope.thesis.surf`), 64-D descriptors.
* ``sift``: OpenCV's ``SIFT_create``, 128-D descriptors.
* ``harris``: OpenCV's ``goodFeaturesToTrack`` with the Harris measure (``k = 0.04``, Matlab's
  ``detectHarrisFeatures`` ``MinQuality`` of 0.01 as the default ``threshold``). Harris corners have no scale
  (``scale`` is 1.0); they are described with upright SURF-64 at a fixed SURF scale of
  :data:`HARRIS_DESCRIPTOR_SCALE` (a 32-pixel window), which matches across small shifts.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import OptionError
from . import surf

__all__ = [
    "HARRIS_DESCRIPTOR_SCALE",
    "KEYPOINT_METHODS",
    "Keypoints",
    "describe_keypoints",
    "detect_keypoints",
    "kmeans_points",
    "match_descriptors",
]

KEYPOINT_METHODS = ("surf", "sift", "harris")

#: SURF scale used to describe Harris corners.
HARRIS_DESCRIPTOR_SCALE = 1.6


@dataclass
class Keypoints:
    """A set of keypoints, one row per point.

    Attributes
    ----------
    xy : ndarray
        ``(N, 2)`` float32 positions (x, y) in pixels, pixel centres at integers.
    scale : ndarray
        ``(N,)`` float32 scale: SURF ``s = 1.2 * L / 9``, SIFT ``size / 2``, Harris 1.0.
    response : ndarray
        ``(N,)`` float32 detector strength (``det(H)``, SIFT response, Harris corner quality).
    orientation : ndarray
        ``(N,)`` float32 radians from +x towards +y (0 when upright or not applicable).
    laplacian : ndarray
        ``(N,)`` int8 sign of the Laplacian (SURF only, 0 otherwise).
    method : str
        Detector that produced the points.
    """

    xy: np.ndarray
    scale: np.ndarray
    response: np.ndarray
    orientation: np.ndarray
    laplacian: np.ndarray
    method: str

    def __len__(self) -> int:
        return int(self.xy.shape[0])

    def subset(self, index: np.ndarray) -> Keypoints:
        """The keypoints selected by a boolean mask or an index array."""
        return Keypoints(
            self.xy[index],
            self.scale[index],
            self.response[index],
            self.orientation[index],
            self.laplacian[index],
            self.method,
        )

    @staticmethod
    def empty(method: str) -> Keypoints:
        """No keypoints."""
        return Keypoints(
            np.zeros((0, 2), np.float32),
            np.zeros(0, np.float32),
            np.zeros(0, np.float32),
            np.zeros(0, np.float32),
            np.zeros(0, np.int8),
            method,
        )


def _method_key(method: str) -> str:
    key = str(method).strip().lower()
    if key not in KEYPOINT_METHODS:
        raise OptionError(f"unknown keypoint method {method!r}; choose one of {', '.join(KEYPOINT_METHODS)}")
    return key


def _check_gray(gray: np.ndarray) -> np.ndarray:
    gray = np.asarray(gray)
    if gray.ndim != 2 or gray.dtype != np.uint8:
        raise OptionError(f"keypoints need a 2-D uint8 image, got {gray.dtype} with shape {gray.shape}")
    return gray


def _inside_mask(xy: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Which points fall on non-zero pixels of ``mask``."""
    cols = np.clip(np.round(xy[:, 0]).astype(np.intp), 0, mask.shape[1] - 1)
    rows = np.clip(np.round(xy[:, 1]).astype(np.intp), 0, mask.shape[0] - 1)
    return mask[rows, cols] != 0


def _strongest(keypoints: Keypoints, max_points: int | None) -> Keypoints:
    order = np.argsort(-keypoints.response, kind="stable")
    if max_points is not None:
        order = order[: max(int(max_points), 0)]
    return keypoints.subset(order)


def _detect_sift(gray: np.ndarray, threshold: float | None, upright: bool) -> Keypoints:
    sift = cv2.SIFT_create(contrastThreshold=0.04 if threshold is None else float(threshold))
    found = sift.detect(gray, None)
    if not found:
        return Keypoints.empty("sift")
    xy = np.array([k.pt for k in found], np.float32)
    size = np.array([k.size for k in found], np.float32)
    response = np.array([k.response for k in found], np.float32)
    angle = np.deg2rad(np.array([k.angle for k in found], np.float32))
    if upright:
        # SIFT repeats a point per dominant orientation; upright keeps one of each.
        _, first = np.unique(np.column_stack([xy, size]), axis=0, return_index=True)
        first = np.sort(first)
        xy, size, response = xy[first], size[first], response[first]
        angle = np.zeros(len(first), np.float32)
    zeros = np.zeros(len(xy), np.int8)
    return Keypoints(xy, size / 2.0, response, angle.astype(np.float32), zeros, "sift")


def _detect_harris(
    gray: np.ndarray, threshold: float | None, max_points: int | None, mask: np.ndarray | None
) -> Keypoints:
    quality = 0.01 if threshold is None else float(threshold)
    corners, strength = cv2.goodFeaturesToTrackWithQuality(
        gray,
        maxCorners=0 if max_points is None else max(int(max_points), 1),
        qualityLevel=quality,
        minDistance=3,
        mask=None if mask is None else (mask != 0).astype(np.uint8),
        blockSize=3,
        gradientSize=3,
        useHarrisDetector=True,
        k=0.04,
    )
    if corners is None or len(corners) == 0:
        return Keypoints.empty("harris")
    xy = corners.reshape(-1, 2).astype(np.float32)
    n = len(xy)
    return Keypoints(
        xy,
        np.ones(n, np.float32),
        np.asarray(strength, np.float32).ravel(),
        np.zeros(n, np.float32),
        np.zeros(n, np.int8),
        "harris",
    )


def detect_keypoints(
    gray: np.ndarray,
    method: str = "surf",
    *,
    max_points: int | None = None,
    threshold: float | None = None,
    upright: bool = True,
    mask: np.ndarray | None = None,
) -> Keypoints:
    """Detect keypoints with SURF, SIFT or Harris.

    Parameters
    ----------
    gray : ndarray
        ``(H, W)`` uint8 image.
    method : str
        ``surf``, ``sift`` or ``harris``.
    max_points : int or None
        Keep only the strongest points.
    threshold : float or None
        Detector threshold: SURF ``det(H)`` (default :data:`surf.DEFAULT_THRESHOLD`), SIFT
        ``contrastThreshold`` (0.04), Harris quality level relative to the best corner (0.01).
    upright : bool
        Skip orientation assignment (U-SURF; one upright point per SIFT location). Harris is always upright.
    mask : ndarray or None
        ``(H, W)`` array; only points on non-zero pixels are kept.

    Returns
    -------
    Keypoints
        Sorted by decreasing response.

    Raises
    ------
    OptionError
        Unknown method, bad image or mask shape.
    """
    gray = _check_gray(gray)
    key = _method_key(method)
    if mask is not None:
        mask = np.asarray(mask)
        if mask.shape != gray.shape:
            raise OptionError(f"keypoint mask shape {mask.shape} differs from the image {gray.shape}")
    if key == "surf":
        found = surf.detect_surf(gray, surf.DEFAULT_THRESHOLD if threshold is None else float(threshold))
        n = len(found.scale)
        keypoints = Keypoints(
            found.xy, found.scale, found.response, np.zeros(n, np.float32), found.laplacian, "surf"
        )
        if not upright and n:
            integral = surf.PaddedIntegral(gray, _descriptor_pad(found.scale, True), replicate=True)
            keypoints.orientation = surf.surf_orientation(integral, found.xy, found.scale)
    elif key == "sift":
        keypoints = _detect_sift(gray, threshold, upright)
    else:
        # OpenCV applies the mask and max_points after its minimum-distance suppression.
        keypoints = _detect_harris(gray, threshold, max_points, mask)
    if mask is not None and len(keypoints) and key != "harris":
        keypoints = keypoints.subset(_inside_mask(keypoints.xy, mask))
    return _strongest(keypoints, max_points)


def _descriptor_pad(scale: np.ndarray, oriented: bool) -> int:
    if len(scale) == 0:
        return 2
    return int(np.ceil(surf.descriptor_half_extent(np.asarray(scale, np.float64), oriented).max())) + 2


def _describe_surf(gray: np.ndarray, keypoints: Keypoints, scale: np.ndarray) -> tuple[Keypoints, np.ndarray]:
    oriented = bool(np.any(keypoints.orientation))
    fits = surf.descriptor_fits(keypoints.xy, scale, gray.shape, oriented)
    kept = keypoints.subset(fits)
    scale = scale[fits]
    if len(kept) == 0:
        return kept, np.zeros((0, 64), np.float32)
    integral = surf.PaddedIntegral(gray, _descriptor_pad(scale, oriented), replicate=True)
    descriptors = surf.describe_surf(
        gray, kept.xy, scale, kept.orientation if oriented else None, integral=integral
    )
    return kept, descriptors


def _describe_sift(gray: np.ndarray, keypoints: Keypoints) -> tuple[Keypoints, np.ndarray]:
    if len(keypoints) == 0:
        # OpenCV's SIFT throws on an empty point list for an image 2 px or less on a side.
        return keypoints.subset(np.zeros(0, np.intp)), np.zeros((0, 128), np.float32)
    cv_points = [
        cv2.KeyPoint(float(x), float(y), float(2.0 * s), float(np.rad2deg(a)) % 360.0, float(r), 0, i)
        for i, ((x, y), s, a, r) in enumerate(
            zip(keypoints.xy, keypoints.scale, keypoints.orientation, keypoints.response, strict=True)
        )
    ]
    described, descriptors = cv2.SIFT_create().compute(gray, cv_points)
    if descriptors is None or not described:
        return keypoints.subset(np.zeros(0, np.intp)), np.zeros((0, 128), np.float32)
    # OpenCV may drop points; class_id carries each point's index through.
    kept = np.array([k.class_id for k in described], np.intp)
    return keypoints.subset(kept), descriptors.astype(np.float32)


def describe_keypoints(
    gray: np.ndarray, keypoints: Keypoints, method: str | None = None
) -> tuple[Keypoints, np.ndarray]:
    """Compute descriptors of keypoints.

    Parameters
    ----------
    gray : ndarray
        ``(H, W)`` uint8 image the points were detected on.
    keypoints : Keypoints
        Points to describe.
    method : str or None
        Descriptor: ``surf`` (SURF-64, upright when all orientations are 0), ``sift`` (128-D) or ``harris``
        (upright SURF-64 at scale :data:`HARRIS_DESCRIPTOR_SCALE`). Defaults to ``keypoints.method``.

    Returns
    -------
    tuple of (Keypoints, ndarray)
        The points kept (SURF-style descriptors keep a point when its window lies mostly inside the frame,
        see :func:`surf.descriptor_fits`) and their ``(N, D)`` float32 descriptors, row for row.
    """
    gray = _check_gray(gray)
    key = _method_key(keypoints.method if method is None else method)
    if key == "sift":
        return _describe_sift(gray, keypoints)
    if key == "harris":
        scale = np.full(len(keypoints), HARRIS_DESCRIPTOR_SCALE, np.float64)
        upright = Keypoints(
            keypoints.xy,
            keypoints.scale,
            keypoints.response,
            np.zeros(len(keypoints), np.float32),
            keypoints.laplacian,
            keypoints.method,
        )
        return _describe_surf(gray, upright, scale)
    return _describe_surf(gray, keypoints, keypoints.scale.astype(np.float64))


def match_descriptors(
    d1: np.ndarray, d2: np.ndarray, ratio: float = 0.8, cross_check: bool = False
) -> np.ndarray:
    """Brute-force nearest-neighbour matching with Lowe's ratio test.

    Parameters
    ----------
    d1, d2 : ndarray
        ``(N1, D)`` and ``(N2, D)`` descriptors.
    ratio : float
        Keep a match when nearest distance < ``ratio`` * second-nearest distance (Euclidean). With a single
        candidate in ``d2`` the test cannot reject.
    cross_check : bool
        Also require the point of ``d1`` to be the nearest neighbour of its match in ``d2``.

    Returns
    -------
    ndarray
        ``(M, 2)`` int64 pairs ``(index in d1, index in d2)``, ordered by index in ``d1``.
    """
    d1 = np.asarray(d1, np.float32)
    d2 = np.asarray(d2, np.float32)
    if d1.ndim != 2 or d2.ndim != 2 or d1.shape[1] != d2.shape[1]:
        raise OptionError(f"descriptor shapes {d1.shape} and {d2.shape} do not match")
    if len(d1) == 0 or len(d2) == 0:
        return np.zeros((0, 2), np.int64)
    # Squared distances from one matrix product; clamp round-off negatives.
    dist2 = (d1 * d1).sum(1)[:, None] + (d2 * d2).sum(1)[None, :] - 2.0 * (d1 @ d2.T)
    np.maximum(dist2, 0.0, out=dist2)
    rows = np.arange(len(d1))
    if len(d2) >= 2:
        two = np.argpartition(dist2, 1, axis=1)[:, :2]
        first_d, second_d = dist2[rows, two[:, 0]], dist2[rows, two[:, 1]]
        swap = second_d < first_d
        nearest = np.where(swap, two[:, 1], two[:, 0])
        best = np.minimum(first_d, second_d)
        second = np.maximum(first_d, second_d)
        keep = best < (ratio * ratio) * second
    else:
        nearest = np.zeros(len(d1), np.intp)
        keep = np.ones(len(d1), bool)
    if cross_check:
        keep &= np.argmin(dist2, axis=0)[nearest] == rows
    return np.column_stack([rows[keep], nearest[keep]]).astype(np.int64)


def kmeans_points(
    points: np.ndarray, k: int, seed: int = 0, *, max_iter: int = 100
) -> tuple[np.ndarray, np.ndarray]:
    """Lloyd's k-means with k-means++ seeding (the thesis's clustering baseline, like Matlab's ``kmeans``).

    Parameters
    ----------
    points : ndarray
        ``(N, D)`` points (e.g. keypoint positions).
    k : int
        Number of clusters, ``1 <= k <= N``.
    seed : int
        Seed of the k-means++ initialisation (deterministic for a given seed).
    max_iter : int
        Maximum Lloyd iterations.

    Returns
    -------
    labels : ndarray
        ``(N,)`` int64 cluster index of each point.
    centres : ndarray
        ``(k, D)`` float64 cluster centroids.
    """
    points = np.asarray(points, np.float64)
    if points.ndim == 1:
        points = points[:, None]
    n = len(points)
    if not 1 <= k <= max(n, 0):
        raise OptionError(f"k-means needs 1 <= k <= number of points ({n}), got k={k}")
    rng = np.random.default_rng(seed)
    centres = np.empty((k, points.shape[1]))
    centres[0] = points[rng.integers(n)]
    closest = ((points - centres[0]) ** 2).sum(1)
    for c in range(1, k):
        total = closest.sum()
        # k-means++: next centre drawn with probability proportional to squared distance.
        pick = rng.choice(n, p=closest / total) if total > 0 else rng.integers(n)
        centres[c] = points[pick]
        closest = np.minimum(closest, ((points - centres[c]) ** 2).sum(1))
    labels = np.full(n, -1, np.int64)
    for _ in range(max_iter):
        dist2 = ((points[:, None, :] - centres[None, :, :]) ** 2).sum(2)
        new_labels = np.argmin(dist2, axis=1)
        if np.array_equal(new_labels, labels):
            break
        labels = new_labels
        counts = np.bincount(labels, minlength=k)
        sums = np.zeros_like(centres)
        np.add.at(sums, labels, points)
        filled = counts > 0
        centres[filled] = sums[filled] / counts[filled, None]
        # An emptied cluster restarts at the point farthest from its centre (as Matlab's 'singleton').
        for c in np.flatnonzero(~filled):
            far = int(np.argmax(dist2[np.arange(n), labels]))
            centres[c] = points[far]
            labels[far] = c
    return labels, centres
