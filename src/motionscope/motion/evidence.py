"""Evidence: residual motion -> per-pixel foreground probability, accumulated over frames (thesis 3.6).

Relates to thesis Section 3.6 (elimination of outliers: keep what moves unlike the camera) and goes beyond
it. Instead of thresholding sparse point displacements against one camera shift, every pixel's residual
flow (after the homography camera model, :mod:`motionscope.motion.camera`) is divided by the background's
robust flow noise and turned into a foreground probability (:func:`motion_probability`), weighted by
how much the flow can be trusted there (:func:`texture_confidence`) and by whether the flow explains the
pixel better than the camera does (:func:`photometric_support`); the long baseline's probability is let
through where the short one agrees (:func:`long_baseline_gate`). :class:`EvidenceAccumulator` accumulates
it over a few frames in the current frame's coordinates (the previous evidence is carried with the camera
homography or along the flow, so only frames up to the current one are used); the guided filter
(:func:`motionscope.mask_edges.guided_filter`) optionally snaps the evidence to image edges.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..errors import OptionError
from .camera import is_identity
from .flow import pixel_grid


def residual_length(residual: np.ndarray) -> np.ndarray:
    """Per-pixel length of a ``(H, W, 2)`` residual flow, ``(H, W)`` float32 (``cv2.magnitude``).

    The two components are copied to contiguous planes first: handed strided channel views, OpenCV
    converts them itself at ~3x the cost of the whole computation here.

    Parameters
    ----------
    residual : ndarray
        ``(H, W, 2)`` float32 residual flow, px.

    Returns
    -------
    ndarray
        ``(H, W)`` float32 length of each pixel's residual, px.
    """
    return cv2.magnitude(np.ascontiguousarray(residual[..., 0]), np.ascontiguousarray(residual[..., 1]))


def motion_probability(
    residual: np.ndarray,
    noise_scale: float,
    noise_floor: float = 0.25,
    low: float = 2.0,
    high: float = 5.0,
    length: np.ndarray | None = None,
) -> np.ndarray:
    """Per-pixel probability that the residual motion is not background noise.

    Parameters
    ----------
    residual : ndarray
        ``(H, W, 2)`` residual flow, px.
    noise_scale : float
        Robust standard deviation of the background residual, px.
    noise_floor : float
        Smallest noise scale used (flow quantisation never lets it reach zero).
    low, high : float
        Normalised residual (in noise standard deviations) mapping to probability 0 and 1; linear between.
    length : ndarray, optional
        ``residual_length(residual)`` when the caller has it already (it is then not recomputed).

    Returns
    -------
    ndarray
        ``(H, W)`` float32 in [0, 1].
    """
    sigma = max(float(noise_scale), noise_floor)
    magnitude = residual_length(residual) if length is None else length
    # In place after the first product: the same operations without two temporary maps.
    probability = magnitude * np.float32(1.0 / sigma)
    probability -= low
    probability *= np.float32(1.0 / (high - low))
    return np.clip(probability, 0.0, 1.0, out=probability)


def long_baseline_gate(
    short_residual: np.ndarray,
    long_residual: np.ndarray,
    noise_scale: float,
    gap_ratio: float,
    low: float = 1.0,
    high: float = 3.0,
    ratio_low: float = 0.3,
    ratio_high: float = 0.6,
    min_expected: float = 0.05,
    short_length: np.ndarray | None = None,
    long_length: np.ndarray | None = None,
) -> np.ndarray:
    """Per-pixel factor in [0, 1]: where may the long-baseline evidence be believed?

    Over a long baseline a fast object leaves a trail: background it covered some frames ago but not
    in the last one has a large long residual and a short residual of noise only. The long evidence
    is therefore let through where the short residual is either unusual itself (a ramp from ``low``
    to ``high`` noise standard deviations) or what the long one predicts at constant velocity: a
    slow object moving steadily has a short residual of ``gap_ratio`` times its long one, too small
    for the first test. The second ramp goes from 0 to 1 as ``|short| / (gap_ratio * |long|)`` goes
    from ``ratio_low`` to ``ratio_high``; the factor is the larger of the two.

    Parameters
    ----------
    short_residual, long_residual : ndarray
        ``(H, W, 2)`` residual flows of the short and the long baseline, px.
    noise_scale : float
        Noise standard deviation of the short residual, px (already floored by the caller).
    gap_ratio : float
        Short gap over long gap (frames), in (0, 1].
    low, high : float
        Normalised short residual mapping to 0 and 1 in the first test.
    ratio_low, ratio_high : float
        Ratio of observed to expected short residual mapping to 0 and 1; ``ratio_high`` <= 0 turns
        the second test off.
    min_expected : float
        Smallest expected short residual, px (where the long one vanishes the long evidence is zero
        anyway; this only avoids dividing by zero).
    short_length, long_length : ndarray, optional
        :func:`residual_length` of the two residuals when the caller has them already (not modified).

    Returns
    -------
    ndarray
        ``(H, W)`` float32 in [0, 1].
    """
    short = residual_length(short_residual) if short_length is None else short_length
    scale = 1.0 / (high - low)
    gate = short * np.float32(scale / noise_scale)
    gate -= np.float32(low * scale)
    if ratio_high > 0:
        long = residual_length(long_residual) if long_length is None else long_length
        # A new array: the caller's length is not to be changed (cv2.max: numpy's maximum against a
        # scalar is ~5x slower).
        long = cv2.max(long, float(np.float32(min_expected / gap_ratio)))
        ratio_scale = 1.0 / (ratio_high - ratio_low)
        # ratio = short / (gap_ratio * long), mapped linearly from [ratio_low, ratio_high] in one pass.
        steady = cv2.divide(short, long, scale=ratio_scale / gap_ratio)
        steady -= np.float32(ratio_low * ratio_scale)
        np.maximum(gate, steady, out=gate)
    return np.clip(gate, 0.0, 1.0, out=gate)


def texture_confidence(gray: np.ndarray, window: int = 7, full_contrast: float = 6.0) -> np.ndarray:
    """How far optical flow can be trusted at each pixel, from local gradient energy.

    Flow in flat regions (sky, calm water, blank walls) is interpolated from the surroundings, so its
    residual is weak evidence either way. Confidence rises linearly with the local RMS gradient.

    Parameters
    ----------
    gray : ndarray
        ``(H, W)`` uint8 frame at working size.
    window : int
        Side of the box window over which the gradient energy is averaged, px.
    full_contrast : float
        Local RMS gradient (gray levels per pixel) at and above which confidence is 1.

    Returns
    -------
    ndarray
        ``(H, W)`` float32 in [0, 1].
    """
    g = gray.astype(np.float32)
    # Sobel 3x3 has gain 8 relative to a unit-step difference per pixel... 4 per axis after /2 smoothing.
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
    energy = cv2.boxFilter(gx * gx + gy * gy, -1, (window, window))
    rms = np.sqrt(energy) * np.float32(0.25)
    # cv2.min: numpy's minimum against a scalar is ~5x slower here (same values).
    return cv2.min(rms * np.float32(1.0 / full_contrast), 1.0)


def photometric_support(
    current_gray: np.ndarray,
    reference_gray: np.ndarray,
    flow: np.ndarray,
    residual: np.ndarray,
    window: int = 5,
    noise: float = 3.0,
    flow_error_scale: float = 0.0,
) -> np.ndarray:
    """Per-pixel factor in [0, 1]: is the pixel better explained by its own flow than by the camera?

    Dense flow smears an object's motion into a halo of background around it. There the camera
    explains the image (the reference warped by the homography matches the current frame) while the
    smeared flow does not; on a textured object it is the other way round. Comparing the two local
    photometric errors removes the halo and the "ghost" the object leaves where it was. In flat regions
    both errors are small and the factor is neutral (0.5).

    Parameters
    ----------
    current_gray, reference_gray : ndarray
        ``(H, W)`` uint8 frames at working size.
    flow : ndarray
        ``(H, W, 2)`` current->reference flow.
    residual : ndarray
        ``(H, W, 2)`` residual flow; ``flow - residual`` is the camera-only flow.
    window : int
        Box window for the local mean absolute errors, px.
    noise : float
        Gray-level error treated as sensor noise (keeps flat regions neutral).
    flow_error_scale : float
        Mean gray-level error of the flow warp at which the factor is halved again: pixels that no
        flow explains (the background an object has just uncovered) are not object. 0 turns it off.

    Returns
    -------
    ndarray
        ``(H, W)`` float32: ~1 where the flow explains the pixel and the camera does not, ~0 for the
        opposite, 0.5 when neither is distinguishable.
    """
    h, w = current_gray.shape
    # One remap table, built once and shifted in place; errors taken on uint8 (cv2.absdiff) then
    # box-filtered straight to float: the same result as float arithmetic, at under half the cost.
    coords = cv2.add(pixel_grid(h, w), flow)
    by_flow = cv2.remap(reference_gray, coords, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    # The camera-only flow is ``flow - residual``.
    cv2.subtract(coords, residual, dst=coords)
    by_camera = cv2.remap(reference_gray, coords, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    err_flow = cv2.boxFilter(cv2.absdiff(current_gray, by_flow), cv2.CV_32F, (window, window))
    err_camera = cv2.boxFilter(cv2.absdiff(current_gray, by_camera), cv2.CV_32F, (window, window))
    # (err_camera - err_flow) / (err_camera + err_flow + noise) + 0.5, clipped: in place, the same
    # operations without four temporary maps.
    total = err_camera + err_flow
    total += np.float32(noise)
    support = np.subtract(err_camera, err_flow, out=err_camera)
    support /= total
    support += np.float32(0.5)
    np.clip(support, 0.0, 1.0, out=support)
    if flow_error_scale > 0:
        ratio = err_flow * np.float32(1.0 / flow_error_scale)
        support /= np.float32(1.0) + ratio * ratio
    return support


class EvidenceAccumulator:
    """Temporal foreground evidence kept in the current frame's coordinates.

    Each frame, the previous evidence map is carried into the current frame and blended with the new
    per-frame probability: ``E_t = keep * carry(E_{t-1}) + (1 - keep) * p_t``. It is carried along the
    dense flow when one is given (so an object's evidence moves *with the object* and leaves no trail
    behind it), otherwise by the camera homography. This averages out flow noise, and an object that
    stops keeps some evidence for a few frames.

    Parameters
    ----------
    keep : float
        Weight of the carried previous evidence, in [0, 1).
    """

    def __init__(self, keep: float = 0.5) -> None:
        if not 0.0 <= keep < 1.0:
            raise OptionError(f"keep must be in [0, 1), got {keep}")
        self.keep = keep
        self._evidence: np.ndarray | None = None

    def reset(self) -> None:
        """Forget all evidence (new source)."""
        self._evidence = None

    @property
    def evidence(self) -> np.ndarray | None:
        """The latest ``(H, W)`` float32 evidence map, or ``None`` before the first update."""
        return self._evidence

    def update(
        self,
        probability: np.ndarray,
        transform: np.ndarray,
        trust: float = 1.0,
        flow: np.ndarray | None = None,
    ) -> np.ndarray:
        """Blend a new probability map into the carried previous evidence.

        Parameters
        ----------
        probability : ndarray
            ``(H, W)`` float32 per-frame foreground probability.
        transform : ndarray
            ``(3, 3)`` homography applied to the previous evidence first: the whole reference ->
            current camera motion without ``flow``, or the part the flow was computed after (the
            pre-warp) with it.
        trust : float
            In [0, 1]: how much the new map is believed (low when the camera fit is unreliable, because
            then the residual is mostly model error).
        flow : ndarray, optional
            ``(H, W, 2)`` current -> (pre-warped) reference flow to carry the evidence along.

        Returns
        -------
        ndarray
            The updated evidence map.
        """
        h, w = probability.shape
        if self._evidence is None or self._evidence.shape != (h, w):
            self._evidence = probability * np.float32(trust)
            return self._evidence
        carried = self._evidence
        if flow is not None:
            # One resampling at T^-1 (p + flow(p)): the homography and then the flow, without the
            # blur and the cost of interpolating twice.
            coords = cv2.add(pixel_grid(h, w), flow)
            if not is_identity(transform):
                coords = cv2.perspectiveTransform(coords, np.linalg.inv(np.asarray(transform, np.float64)))
            carried = cv2.remap(
                carried, coords, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0.0
            )
        elif not is_identity(transform):
            carried = cv2.warpPerspective(
                carried,
                np.asarray(transform, np.float64),
                (w, h),
                flags=cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=0.0,
            )
        new_weight = (1.0 - self.keep) * trust
        # Untrusted frames mostly carry the old evidence forward instead of diluting it.
        self._evidence = carried * np.float32(1.0 - new_weight) + probability * np.float32(new_weight)
        return self._evidence
