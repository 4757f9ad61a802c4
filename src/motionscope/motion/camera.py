"""Camera model: a robust homography fitted to dense flow, and the residual flow it leaves (thesis 3.4-3.6).

The thesis (Sections 3.4-3.6) measures the camera shift as the most common displacement of matched SURF
points and rejects as outliers the points whose displacement differs from it; it assumes no tilt or
rotation. Here the dense flow (:mod:`motionscope.motion.flow`) is sampled on a regular grid and a full
homography (pan, tilt, rotation, zoom, shake and perspective) is fitted with a robust estimator (RANSAC or
MAGSAC++), optionally with a second plane (ground parallax). The per-pixel *residual* flow (flow minus the
motion the camera explains) is what :mod:`motionscope.motion.evidence` turns into foreground evidence; its
robust noise scale is measured on the inliers so thresholds are in units of "how unusual is this motion
for the background". Also the transform helpers (identity test, rescaling, the camera-motion summary).

The camera transform maps reference pixels to current pixels; flow runs current -> reference.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..errors import InputError, OptionError
from ..geometry import direction_word
from .flow import pixel_grid

#: Robust estimators for :func:`fit_camera_homography`, by name.
HOMOGRAPHY_METHODS = {
    "ransac": cv2.RANSAC,
    # OpenCV's USAC with the fast settings (local optimisation, SPRT): as accurate as RANSAC here, and
    # much faster when many samples are outliers (water, large objects).
    "usac_fast": cv2.USAC_FAST,
    "magsac": cv2.USAC_MAGSAC,
    "lmeds": cv2.LMEDS,
}


def is_identity(transform: np.ndarray) -> bool:
    """``np.allclose(transform, np.eye(3))`` (its default tolerances) for a 3x3 matrix, ~20x cheaper.

    Parameters
    ----------
    transform : ndarray
        ``(3, 3)`` matrix.

    Returns
    -------
    bool
        True when every element is within ``1e-8 + 1e-5 * |identity element|`` of the identity's (a NaN
        never is).
    """
    for i, row in enumerate(np.asarray(transform, np.float64).tolist()):
        for j, value in enumerate(row):
            target = 1.0 if i == j else 0.0
            if not abs(value - target) <= 1e-8 + 1e-5 * target:
                return False
    return True


@dataclass
class CameraFit:
    """Robust homography fit of the background motion.

    Attributes
    ----------
    transform : ndarray
        ``(3, 3)`` float64 homography mapping reference pixels to current pixels (working size).
    inliers : int
        Flow samples agreeing with the fit.
    samples : int
        Flow samples handed to the estimator.
    inlier_ratio : float
        ``inliers / samples``.
    residual_scale : float
        Robust standard deviation (px) of the inlier residual lengths: the background's flow noise.
    reliable : bool
        False when the fit is doubtful: too few inliers, degenerate or extreme matrix.
    current_points, reference_points : ndarray
        ``(N, 2)`` float32 sample positions in the current frame and where the flow puts them in the
        reference frame.
    inlier_mask : ndarray
        ``(N,)`` bool, which samples are inliers.
    """

    transform: np.ndarray = field(default_factory=lambda: np.eye(3))
    inliers: int = 0
    samples: int = 0
    inlier_ratio: float = 0.0
    residual_scale: float = 1.0
    reliable: bool = False
    current_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.float32))
    reference_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.float32))
    inlier_mask: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))


def grid_samples(shape: tuple[int, int], step: int, border: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of a regular sampling grid that stays ``border`` pixels inside the frame.

    Parameters
    ----------
    shape : (H, W)
    step : int
        Grid spacing in pixels.
    border : int
        Margin kept free (flow is least reliable at the image border).

    Returns
    -------
    rows, cols : ndarray
        Flattened int arrays of equal length (cached and read-only).
    """
    return _sample_grid(int(shape[0]), int(shape[1]), int(step), int(border))


@functools.lru_cache(maxsize=8)
def _sample_grid(h: int, w: int, step: int, border: int) -> tuple[np.ndarray, np.ndarray]:
    """The grid of :func:`grid_samples`, built once per size (one or two per run), read-only."""
    ys, xs = np.mgrid[
        border : max(border + 1, h - border) : step, border : max(border + 1, w - border) : step
    ]
    rows, cols = ys.ravel(), xs.ravel()
    # A frame narrower than its border margins (a few px) keeps only the samples inside it, if any.
    inside = (rows < h) & (cols < w)
    if not inside.all():
        rows, cols = rows[inside], cols[inside]
    rows.setflags(write=False)
    cols.setflags(write=False)
    return rows, cols


def _is_sane(transform: np.ndarray, shape: tuple[int, int]) -> bool:
    """A homography a real camera could produce between nearby frames (no flip, area within 0.5-2x)."""
    if not np.all(np.isfinite(transform)):
        return False
    h, w = shape
    t = transform.tolist()
    mapped = []
    for x, y in ((0.0, 0.0), (w, 0.0), (w, h), (0.0, h)):
        d = t[2][0] * x + t[2][1] * y + t[2][2]
        if d <= 0:
            return False  # a corner went behind the camera
        mapped.append(((t[0][0] * x + t[0][1] * y + t[0][2]) / d, (t[1][0] * x + t[1][1] * y + t[1][2]) / d))
    # Signed shoelace area: positive keeps the orientation (no mirror image).
    area = 0.5 * sum(
        mapped[i][0] * mapped[(i + 1) % 4][1] - mapped[(i + 1) % 4][0] * mapped[i][1] for i in range(4)
    )
    return 0.5 < area / float(w * h) < 2.0


def _check_flow(flow: np.ndarray) -> None:
    """:class:`InputError` unless ``flow`` is an ``(H, W, 2)`` field."""
    if flow.ndim != 3 or flow.shape[2] != 2:
        raise InputError(f"flow must be an (H, W, 2) field, got an array of shape {flow.shape}")


def _project(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map ``(N, 2)`` points through a 3x3 homography (float64)."""
    homog = points @ transform[:2, :2].T + transform[:2, 2]
    w = points @ transform[2, :2] + transform[2, 2]
    return homog / w[:, None]


def fit_camera_homography(
    flow: np.ndarray,
    step: int = 6,
    method: str = "ransac",
    threshold: float = 1.0,
    min_inlier_ratio: float = 0.35,
    min_inliers: int = 40,
    weights: np.ndarray | None = None,
    seed: int = 0,
    max_iterations: int = 500,
) -> CameraFit:
    """Fit the reference->current homography to flow samples on a grid.

    Parameters
    ----------
    flow : ndarray
        ``(H, W, 2)`` flow from :meth:`DenseFlow.compute`.
    step : int
        Grid spacing of the samples, px.
    method : str
        ``ransac``, ``magsac`` or ``lmeds``.
    threshold : float
        Reprojection threshold for inliers, px (working size).
    min_inlier_ratio, min_inliers : float, int
        Below either, the fit is marked unreliable.
    weights : ndarray, optional
        ``(H, W)`` bool; samples where it is False are left out (e.g. last frame's moving objects).
    seed : int
        OpenCV RNG seed so the fit is repeatable.
    max_iterations : int
        Most RANSAC iterations. Where most samples are outliers OpenCV runs all of them, ~15 us each
        whatever the sample count (500 take ~8 ms on 70 samples); where most are inliers it stops
        after a few.

    Returns
    -------
    CameraFit
    """
    _check_flow(flow)
    if method not in HOMOGRAPHY_METHODS:
        raise OptionError(
            f"unknown camera fit method {method!r}; choose one of {', '.join(HOMOGRAPHY_METHODS)}"
        )
    h, w = flow.shape[:2]
    rows, cols = grid_samples((h, w), step, border=max(2, step // 2))
    if weights is not None:
        keep = weights[rows, cols]
        # Only exclude when enough samples remain; otherwise the exclusion itself is suspect.
        if np.count_nonzero(keep) >= max(min_inliers, 0.3 * len(rows)):
            rows, cols = rows[keep], cols[keep]
    current_pts = np.stack([cols, rows], axis=1).astype(np.float32)
    reference_pts = current_pts + flow[rows, cols]
    fit = CameraFit(
        samples=len(rows),
        current_points=current_pts,
        reference_points=reference_pts,
        inlier_mask=np.zeros(len(rows), bool),
    )
    if len(rows) < 8:
        return fit
    cv2.setRNGSeed(seed)
    transform, inlier_mask = cv2.findHomography(
        reference_pts,
        current_pts,
        HOMOGRAPHY_METHODS[method],
        threshold,
        maxIters=max_iterations,
        confidence=0.99,
    )
    if transform is None or inlier_mask is None:
        return fit
    inlier_mask = inlier_mask.ravel().astype(bool)
    inliers = int(np.count_nonzero(inlier_mask))
    predicted = _project(transform, reference_pts.astype(np.float64))
    lengths = np.hypot(*(predicted - current_pts).T)
    # Scale from *all* samples, not the inliers (those are cut at the threshold and would understate
    # it): the median residual length of a 2-D Gaussian is 1.1774 sigma, and background (including
    # its parallax) is the majority of samples when the fit is any good.
    scale = float(np.median(lengths)) / 1.1774
    fit.transform = transform / transform[2, 2]
    fit.inlier_mask = inlier_mask
    fit.inliers = inliers
    fit.inlier_ratio = inliers / len(rows)
    fit.residual_scale = scale
    sane = _is_sane(fit.transform, (h, w))
    fit.reliable = bool(inliers >= min_inliers and fit.inlier_ratio >= min_inlier_ratio and sane)
    if not sane:
        fit.transform = np.eye(3)
    return fit


def fit_second_plane(
    first: CameraFit,
    shape: tuple[int, int],
    threshold: float = 1.0,
    min_fraction: float = 0.15,
    min_width: float = 0.8,
    seed: int = 1,
) -> CameraFit | None:
    """A second background plane (e.g. the near ground below a far background) among the outliers.

    With a translating camera one homography explains one plane only; the others show *parallax*.
    A homography is fitted to the samples the first fit rejected and kept as background when its
    inliers are many (``min_fraction`` of all samples) and spread across the whole frame width
    (``min_width``): a ground plane or wall is, a moving object almost never is.

    Parameters
    ----------
    first : CameraFit
        The dominant fit (from :func:`fit_camera_homography`).
    shape : (H, W)
        Working frame size.
    threshold : float
        Reprojection threshold for inliers, px.
    min_fraction, min_width : float
        Acceptance limits (fraction of samples, fraction of frame width spanned by the inliers).
    seed : int
        OpenCV RNG seed.

    Returns
    -------
    CameraFit or None
        The second plane's fit, or ``None`` when there is no convincing one.
    """
    outliers = ~first.inlier_mask
    n = int(outliers.sum())
    if first.samples == 0 or n < max(12, min_fraction * first.samples):
        return None
    ref_pts = first.reference_points[outliers]
    cur_pts = first.current_points[outliers]
    cv2.setRNGSeed(seed)
    transform, mask = cv2.findHomography(
        ref_pts, cur_pts, cv2.RANSAC, threshold, maxIters=300, confidence=0.99
    )
    if transform is None or mask is None:
        return None
    mask = mask.ravel().astype(bool)
    inliers = int(mask.sum())
    xs = cur_pts[mask, 0]
    if inliers < min_fraction * first.samples or float(xs.max() - xs.min()) < min_width * shape[1]:
        return None
    transform = transform / transform[2, 2]
    if not _is_sane(transform, shape):
        return None
    return CameraFit(
        transform=transform,
        inliers=inliers,
        samples=n,
        inlier_ratio=inliers / first.samples,
        residual_scale=first.residual_scale,
        reliable=True,
        current_points=cur_pts,
        reference_points=ref_pts,
        inlier_mask=mask,
    )


def residual_flow(flow: np.ndarray, transform: np.ndarray) -> np.ndarray:
    """Flow the camera does not explain, per current-frame pixel.

    Parameters
    ----------
    flow : ndarray
        ``(H, W, 2)`` current->reference flow.
    transform : ndarray
        ``(3, 3)`` reference->current homography.

    Returns
    -------
    ndarray
        ``(H, W, 2)`` float32: where the pixel really came from minus where the camera says it came from.
        For background it is noise; for an independently moving object it is minus its own motion.
    """
    _check_flow(flow)
    transform = np.asarray(transform, np.float64)
    if transform.shape != (3, 3):
        raise InputError(f"transform must be a 3x3 homography, got an array of shape {transform.shape}")
    h, w = flow.shape[:2]
    grid = pixel_grid(h, w)
    inverse = np.linalg.inv(transform)
    # One C pass for the camera's source coordinates (numpy broadcasting cost ~1.6x more).
    source = cv2.perspectiveTransform(grid.reshape(-1, 1, 2), inverse).reshape(h, w, 2)
    residual = cv2.add(grid, flow)
    return cv2.subtract(residual, source, dst=residual)


def residual_flow_planes(flow: np.ndarray, transforms: list[np.ndarray]) -> np.ndarray:
    """Residual flow against the best-fitting of several background planes, per pixel.

    Parameters
    ----------
    flow : ndarray
        ``(H, W, 2)`` current->reference flow.
    transforms : list of ndarray
        ``(3, 3)`` reference->current homographies, dominant plane first.

    Returns
    -------
    ndarray
        ``(H, W, 2)`` float32 residual of smallest length among the planes.
    """
    best = residual_flow(flow, transforms[0])
    if len(transforms) == 1:
        return best
    best_len = best[..., 0] ** 2 + best[..., 1] ** 2
    for transform in transforms[1:]:
        other = residual_flow(flow, transform)
        other_len = other[..., 0] ** 2 + other[..., 1] ** 2
        closer = other_len < best_len
        best[closer] = other[closer]
        best_len = np.minimum(best_len, other_len)
    return best


def summarise_transform(
    transform: np.ndarray, shape: tuple[int, int], scale: float = 1.0
) -> tuple[float, float, str]:
    """Camera shift, angle and direction word of the image content at the frame centre.

    Parameters
    ----------
    transform : ndarray
        ``(3, 3)`` reference->current homography at working size.
    shape : (H, W)
        Working frame size.
    scale : float
        Factor from working pixels to the caller's pixels (shift is reported in those).

    Returns
    -------
    shift, angle, direction : float, float, str
        Displacement length, ``atan2(dy, dx)`` in degrees (y down), and its direction word.
    """
    h, w = shape
    centre = np.array([[w / 2.0, h / 2.0]])
    dx, dy = (_project(np.asarray(transform, np.float64), centre) - centre)[0] * scale
    shift = math.hypot(dx, dy)
    angle = math.degrees(math.atan2(dy, dx)) if shift > 0 else 0.0
    return shift, angle, direction_word(dx, dy)


def scale_transform(transform: np.ndarray, factor_x: float, factor_y: float) -> np.ndarray:
    """Express a homography fitted at one image size in pixels scaled by ``(factor_x, factor_y)``.

    Parameters
    ----------
    transform : ndarray
        ``(3, 3)`` homography in the original pixels.
    factor_x, factor_y : float
        New pixels per original pixel.

    Returns
    -------
    ndarray
        ``S @ transform @ S^-1`` normalised so the last element is 1.
    """
    # S and S^-1 are diagonal: the product is an element-wise scaling (the same floating-point
    # operations in the same order as the matrix products, without their overhead).
    scale = np.array([factor_x, factor_y, 1.0])
    out = (scale[:, None] * np.asarray(transform, np.float64)) * (1.0 / scale)[None, :]
    return out / out[2, 2]
