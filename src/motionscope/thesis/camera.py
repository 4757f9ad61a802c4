"""Camera shift between two frames from matched keypoints (thesis Section 3.4, Code snippet 3-3).

The thesis matches SURF descriptors between the two frames, rejects mismatches with a RANSAC
similarity fit (Matlab ``estimateGeometricTransform(..., 'similarity')``) and reports the camera shift as
the *mode* of the rounded inlier displacement lengths and the camera angle as the mode of the rounded
displacement angles. Two deliberate differences from the thesis's Matlab:

* The thesis computes ``round(atan(perp / base))`` in **radians** (so its angle can only be 0, 1 or 2,
  or NaN when ``base == 0``), yet Table 4-1 reports degrees. We report degrees from ``atan2(dy, dx)``
  in image coordinates (y down, so 90 means the content moved down), range (-180, 180].
* The RANSAC fit is OpenCV's ``estimateAffinePartial2D`` (rotation + uniform scale + translation,
  i.e. a similarity), not Matlab's; its 3x3 matrix is kept as the camera transform.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from ..errors import InputError, OptionError
from ..geometry import direction_word
from ..results import CameraMotion

#: Fewest RANSAC inliers for which the fit is called reliable.
MIN_RELIABLE_INLIERS = 8


@dataclass
class CameraShift:
    """Camera (background) motion from frame 1 to frame 2.

    Attributes
    ----------
    shift : float
        Mode of the rounded inlier displacement lengths, px (the thesis's ``cameraShift``).
    angle : float
        Mode of the rounded inlier displacement angles, degrees, ``atan2(dy, dx)`` with y down.
    direction : str
        Word for the direction the image content moves (``left``, ``up-right``, ..., ``none``): that
        of ``shift`` at ``angle``.
    transform : ndarray
        ``(3, 3)`` float64 similarity mapping frame-1 pixels to frame-2 pixels (identity when unfitted).
    inliers : int
        RANSAC inlier count.
    matched : int
        Number of descriptor matches handed to RANSAC.
    inlier_mask : ndarray
        ``(matched,)`` bool, which matches are inliers.
    points1, points2 : ndarray
        ``(matched, 2)`` float32 matched positions in frame 1 and frame 2.
    model : str
        ``similarity`` when fitted, ``none`` otherwise.
    """

    shift: float = 0.0
    angle: float = 0.0
    direction: str = "none"
    transform: np.ndarray = field(default_factory=lambda: np.eye(3))
    inliers: int = 0
    matched: int = 0
    inlier_mask: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    points1: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.float32))
    points2: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.float32))
    model: str = "none"

    @property
    def reliable(self) -> bool:
        """True when the fit has at least :data:`MIN_RELIABLE_INLIERS` inliers."""
        return self.model != "none" and self.inliers >= MIN_RELIABLE_INLIERS


def _mode(values: np.ndarray) -> float:
    """Most common value of an integer-valued array; ties go to the smallest value, like Matlab ``mode``."""
    uniq, counts = np.unique(values, return_counts=True)
    return float(uniq[np.argmax(counts)])


def camera_shift_from_matches(
    points1: np.ndarray,
    points2: np.ndarray,
    model: str = "similarity",
    ransac_threshold: float = 3.0,
    seed: int = 0,
) -> CameraShift:
    """Fit the camera motion to matched point pairs and summarise it the thesis's way.

    Parameters
    ----------
    points1, points2 : ndarray
        ``(M, 2)`` matched positions in frame 1 and frame 2.
    model : str
        ``similarity`` (RANSAC ``estimateAffinePartial2D``) or ``translation`` (median displacement,
        inliers within ``ransac_threshold`` of it).
    ransac_threshold : float
        RANSAC reprojection threshold, px.
    seed : int
        Seed for OpenCV's RNG so the fit is repeatable.

    Returns
    -------
    CameraShift
    """
    p1 = np.asarray(points1, np.float32).reshape(-1, 2)
    p2 = np.asarray(points2, np.float32).reshape(-1, 2)
    if p1.shape != p2.shape:
        raise InputError(f"points1 {p1.shape} and points2 {p2.shape} differ in shape")
    if model not in ("similarity", "translation"):
        raise OptionError(f"unknown camera model {model!r}; choose similarity or translation")
    matched = len(p1)
    result = CameraShift(matched=matched, points1=p1, points2=p2, inlier_mask=np.zeros(matched, bool))
    if matched < 3:
        return result
    if model == "similarity":
        cv2.setRNGSeed(seed)
        affine, inl = cv2.estimateAffinePartial2D(
            p1, p2, method=cv2.RANSAC, ransacReprojThreshold=ransac_threshold, maxIters=2000, confidence=0.995
        )
        if affine is None:
            return result
        transform = np.vstack([affine.astype(np.float64), [0.0, 0.0, 1.0]])
        inlier_mask = inl.ravel().astype(bool)
    else:
        d = np.median(p2 - p1, axis=0)
        inlier_mask = np.linalg.norm(p2 - p1 - d, axis=1) <= ransac_threshold
        transform = np.array([[1.0, 0.0, d[0]], [0.0, 1.0, d[1]], [0.0, 0.0, 1.0]])
    if not inlier_mask.any():
        return result
    # Thesis: round the positions, then round the lengths; take the most common one.
    disp_int = np.round(p2[inlier_mask]) - np.round(p1[inlier_mask])
    lengths = np.round(np.hypot(disp_int[:, 0], disp_int[:, 1]))
    angles = np.round(np.degrees(np.arctan2(disp_int[:, 1], disp_int[:, 0])))
    moving = lengths > 0
    # A zero displacement has no angle (Matlab gives NaN); use only moving inliers for the angle mode.
    angle = _mode(angles[moving]) if moving.any() else 0.0
    angle = 180.0 if angle == -180.0 else angle
    shift = _mode(lengths)
    # The word names the reported (modal) shift and angle, so the three never disagree.
    radians = np.radians(angle)
    return CameraShift(
        shift=shift,
        angle=angle,
        direction=direction_word(shift * float(np.cos(radians)), shift * float(np.sin(radians))),
        transform=transform,
        inliers=int(inlier_mask.sum()),
        matched=matched,
        inlier_mask=inlier_mask,
        points1=p1,
        points2=p2,
        model=model,
    )


def estimate_camera_shift(
    kp1,
    desc1: np.ndarray,
    kp2,
    desc2: np.ndarray,
    ratio: float = 0.8,
    model: str = "similarity",
    ransac_threshold: float = 3.0,
) -> CameraShift:
    """Match descriptors of two frames and estimate the camera shift (Code snippet 3-3).

    Parameters
    ----------
    kp1, kp2 : motionscope.thesis.keypoints.Keypoints
        Keypoints of frame 1 and frame 2 (only ``.xy`` is used), aligned with their descriptors.
    desc1, desc2 : ndarray
        Descriptors, one row per keypoint.
    ratio : float
        Lowe ratio for :func:`motionscope.thesis.keypoints.match_descriptors`.
    model : str
        See :func:`camera_shift_from_matches`.
    ransac_threshold : float
        RANSAC reprojection threshold, px.

    Returns
    -------
    CameraShift
    """
    from .keypoints import match_descriptors  # another stage module; imported here to keep this one light

    if desc1 is None or desc2 is None or len(desc1) == 0 or len(desc2) == 0:
        return CameraShift()
    pairs = np.asarray(match_descriptors(desc1, desc2, ratio=ratio), dtype=np.int64).reshape(-1, 2)
    xy1 = np.asarray(kp1.xy, np.float32)[pairs[:, 0]]
    xy2 = np.asarray(kp2.xy, np.float32)[pairs[:, 1]]
    return camera_shift_from_matches(xy1, xy2, model=model, ransac_threshold=ransac_threshold)


def to_camera_motion(shift: CameraShift, diagnostics: dict | None = None) -> CameraMotion:
    """Convert a :class:`CameraShift` into the shared :class:`motionscope.results.CameraMotion`.

    Parameters
    ----------
    shift : CameraShift
    diagnostics : dict, optional
        Extra figures to store (the thesis detector puts its Table 4-1 fields here).

    Returns
    -------
    CameraMotion
    """
    diag = {"matched": int(shift.matched)}
    diag.update(diagnostics or {})
    return CameraMotion(
        shift=float(shift.shift),
        angle=float(shift.angle),
        direction=shift.direction,
        transform=np.asarray(shift.transform, float).tolist(),
        model=shift.model,
        inliers=int(shift.inliers),
        reliable=bool(shift.reliable),
        diagnostics=diag,
    )


def apply_transform(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map ``(N, 2)`` points through a 3x3 transform (projective divide included)."""
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    t = np.asarray(transform, np.float64)
    homog = pts @ t[:2, :2].T + t[:2, 2]
    w = pts @ t[2, :2] + t[2, 2]
    return (homog / w[:, None]).astype(np.float32)
