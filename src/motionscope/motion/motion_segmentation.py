"""Motion segmentation: residual motion -> foreground evidence -> object mask and regions.

Relates to thesis Sections 3.6 (elimination of outliers: keep what moves unlike the camera) and 3.7
(clustering: group what remains into objects), and goes beyond them. Instead of thresholding sparse point
displacements against one camera shift, every pixel's residual flow (after the homography camera model)
is divided by the background's robust flow noise, turned into a foreground probability, and accumulated
over a few frames in the current frame's coordinates (the previous evidence is warped with the camera
homography, so only frames up to the current one are used). The thresholded evidence is then filled out
with the object's colours (a foreground/background colour model learnt from the frame itself) so the
mask covers the object rather than only its fastest-moving parts, and split into connected regions;
regions close to each other are merged, as the thesis's radius-adaptive clustering does for points.
The reported mask is refined per box afterwards (:func:`hug_score`, :func:`box_relative_levels`,
:func:`fill_holes`, :func:`drop_weak_components`, :func:`upsample_threshold`); the boxes do not depend
on those steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .ego_motion import is_identity, pixel_grid, warp_by_flow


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
            raise ValueError(f"keep must be in [0, 1), got {keep}")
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
        if not is_identity(transform):
            carried = cv2.warpPerspective(
                carried,
                np.asarray(transform, np.float64),
                (w, h),
                flags=cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=0.0,
            )
        if flow is not None:
            carried = warp_by_flow(carried, flow, border=cv2.BORDER_CONSTANT)
        new_weight = (1.0 - self.keep) * trust
        # Untrusted frames mostly carry the old evidence forward instead of diluting it.
        self._evidence = carried * np.float32(1.0 - new_weight) + probability * np.float32(new_weight)
        return self._evidence


def guided_filter(guide: np.ndarray, source: np.ndarray, radius: int = 6, eps: float = 0.01) -> np.ndarray:
    """Edge-preserving smoothing of ``source`` following the edges of a gray ``guide`` (He et al. 2010).

    Used to snap the blurry flow-based evidence to the object's image edges: inside a window the output
    is a linear function of the guide's intensity, so it changes where the image changes.

    Parameters
    ----------
    guide : ndarray
        ``(H, W)`` uint8 or float image.
    source : ndarray
        ``(H, W)`` float32 map to filter (evidence in [0, 1]).
    radius : int
        Window radius, px.
    eps : float
        Regularisation on the guide's local variance (guide scaled to [0, 1]); larger = smoother.

    Returns
    -------
    ndarray
        ``(H, W)`` float32 filtered map.
    """
    size = (2 * radius + 1, 2 * radius + 1)
    i = (
        guide.astype(np.float32) * np.float32(1.0 / 255.0)
        if guide.dtype == np.uint8
        else guide.astype(np.float32)
    )
    p = source.astype(np.float32, copy=False)
    mean_i = cv2.boxFilter(i, -1, size)
    mean_p = cv2.boxFilter(p, -1, size)
    cov_ip = cv2.boxFilter(i * p, -1, size) - mean_i * mean_p
    var_i = cv2.boxFilter(i * i, -1, size) - mean_i * mean_i
    a = cov_ip / (var_i + np.float32(eps))
    b = mean_p - a * mean_i
    return cv2.boxFilter(a, -1, size) * i + cv2.boxFilter(b, -1, size)


def _colour_codes(bgr: np.ndarray, bins: int) -> np.ndarray:
    """Joint colour bin of each pixel of a uint8 BGR image, ``bins`` per channel."""
    q = (bgr.astype(np.uint16) * bins) >> 8
    return (q[..., 0] * bins + q[..., 1]) * bins + q[..., 2]


def _object_posterior(codes: np.ndarray, fg: np.ndarray, bg: np.ndarray, n_codes: int) -> np.ndarray:
    """``P(object | colour bin)`` per bin, from the colour bins of object (``fg``) and background pixels.

    Densities (each normalised to its class) with a small prior, so colours neither class has seen
    stay undecided (0.5).
    """
    return _soft_posterior(
        np.bincount(codes[fg], minlength=n_codes), np.bincount(codes[bg], minlength=n_codes), n_codes
    )


def _soft_posterior(fg_hist: np.ndarray, bg_hist: np.ndarray, n_codes: int) -> np.ndarray:
    """``P(object | colour bin)`` per bin from (weighted) object and background bin counts.

    Densities (each normalised to its class) with a small prior, so colours neither class has seen
    stay undecided (0.5); :func:`_object_posterior` is the same from masks instead of counts.
    """
    fg_hist = (fg_hist.astype(np.float32) + 0.1) / (float(fg_hist.sum()) + 0.1 * n_codes)
    bg_hist = (bg_hist.astype(np.float32) + 0.1) / (float(bg_hist.sum()) + 0.1 * n_codes)
    return fg_hist / (fg_hist + bg_hist)


def colour_blend(
    bgr: np.ndarray,
    evidence: np.ndarray,
    labels: np.ndarray,
    regions: list[Region],
    bins: int = 12,
    margin: float = 0.4,
    weight: float = 0.5,
    sure_fg: float = 0.6,
    sure_bg: float = 0.1,
) -> np.ndarray:
    """Object score of the pixels around each region from a colour model of object vs surroundings.

    For each region, colour histograms are learnt from its confident pixels (evidence above
    ``sure_fg``) and from the confident background (evidence below ``sure_bg``) inside the region's box
    grown by ``margin``. Every pixel of that grown box is then scored
    ``weight * P(object | colour) + (1 - weight) * evidence`` (see :func:`colour_refine`).

    Parameters
    ----------
    bgr : ndarray
        ``(H, W, 3)`` uint8 frame at working size.
    evidence : ndarray
        ``(H, W)`` float32 motion evidence in [0, 1].
    labels : ndarray
        ``(H, W)`` int label image from :func:`extract_regions` (0 = background).
    regions : list of Region
        The regions of ``labels``.
    bins : int
        Histogram bins per colour channel.
    margin : float
        Box growth as a fraction of the box size.
    weight : float
        Weight of the colour posterior, in [0, 1].
    sure_fg, sure_bg : float
        Evidence levels of the pixels that train the object and background colour models.

    Returns
    -------
    ndarray
        ``(H, W)`` float32 score: the blend where a region's neighbourhood was re-decided, else 1 on
        ``labels`` pixels and 0 elsewhere.
    """
    out = (labels > 0).astype(np.float32)
    h, w = out.shape
    n_codes = bins**3
    for region in regions:
        x, y, x2, y2 = region.box
        bw, bh = x2 - x, y2 - y
        gx, gy = int(bw * margin) + 2, int(bh * margin) + 2
        x1, y1, x2, y2 = max(0, x - gx), max(0, y - gy), min(w, x2 + gx), min(h, y2 + gy)
        # Quantise only the region's neighbourhood.
        roi_codes = _colour_codes(bgr[y1:y2, x1:x2], bins)
        roi_ev = evidence[y1:y2, x1:x2]
        roi_labels = labels[y1:y2, x1:x2]
        fg = (roi_ev > sure_fg) & (roi_labels == region.label)
        bg = roi_ev < sure_bg
        if np.count_nonzero(fg) < 10 or np.count_nonzero(bg) < 10:
            continue
        posterior = np.take(_object_posterior(roi_codes, fg, bg, n_codes), roi_codes)
        decided = weight * posterior + (1.0 - weight) * roi_ev
        # Only this region's neighbourhood is re-decided; other regions' pixels are left as they are.
        others = (roi_labels > 0) & (roi_labels != region.label)
        np.copyto(out[y1:y2, x1:x2], decided, where=~others)
    return out


def colour_refine(
    bgr: np.ndarray,
    evidence: np.ndarray,
    labels: np.ndarray,
    regions: list[Region],
    threshold: float = 0.5,
    **blend_options: float,
) -> np.ndarray:
    """Object mask around each region: the :func:`colour_blend` score above ``threshold``.

    Object-coloured pixels the motion missed are added, and background-coloured ones the blurry flow
    spilled onto are removed. Above 0.5 a pixel whose colour is ambiguous (posterior ~0.5) needs more
    than middling evidence, which keeps the blurry rim of the flow out of the mask.
    ``blend_options`` (``bins``, ``margin``, ``weight``, ``sure_fg``, ``sure_bg``) go to
    :func:`colour_blend`.

    Returns
    -------
    ndarray
        ``(H, W)`` bool refined mask.
    """
    return colour_blend(bgr, evidence, labels, regions, **blend_options) > threshold


def hug_score(
    bgr: np.ndarray,
    score: np.ndarray,
    boxes: list[tuple[int, int, int, int]],
    bins: int = 16,
    margin: float = 0.2,
    weight: float = 0.5,
    fg_level: float = 0.7,
    bg_level: float = 0.3,
    radius: int = 3,
    bands: int = 1,
    band_overlap: float = 0.25,
    min_band_rows: int = 10,
) -> np.ndarray:
    """Make an object score hug the object with a second colour model learnt from the score itself.

    The score of :func:`colour_blend` still takes in a rim of background around the object, because
    its colour model learns the object from the motion evidence, which the flow smears over that rim.
    Here the object's colours are learnt from the pixels the score already calls object and the
    background's from what it rejects and from the box's immediate surroundings, so the background
    colours right next to the object are in the background model. Inside the box each pixel counts
    towards both models with weights that ramp linearly with its score from ``bg_level`` (all
    background) to ``fg_level`` (all object): the undecided rim between the two levels, where the
    flow's halo lies, then still teaches the models its colours by how object-like it is, instead of
    being left out of both (hard levels, 0.3/0.55, gave DAVIS train J 0.565, the ramp 0.568). The
    blend ``weight * P(object | colour) + (1 - weight) * score`` follows
    the object's colour edges pixel by pixel; a small Gaussian blur then removes the isolated pixels
    whose colour happens to match the other side (a guided filter did only marginally better at
    several times the cost).

    Parameters
    ----------
    bgr : ndarray
        ``(H, W, 3)`` uint8 frame at working size.
    score : ndarray
        ``(H, W)`` float32 object score in [0, 1] (e.g. from :func:`colour_blend`).
    boxes : list of tuple of int
        ``(x1, y1, x2, y2)`` object boxes (x2/y2 exclusive); the result is 0 outside them.
    bins : int
        Histogram bins per colour channel.
    margin : float
        Each box is grown by this fraction of its size for the background model.
    weight : float
        Weight of the colour posterior against ``score``, in [0, 1].
    fg_level, bg_level : float
        Score levels from which on a pixel in the box trains only the object / only the background
        colour model; between them its weight goes linearly from background to object.
    radius : int
        Radius of the Gaussian blur (kernel side ``2 * radius + 1``), px; 0 = no blur.
    bands : int
        Each box is cut into this many horizontal bands, each with its own pair of colour models,
        learnt from the band's rows (the box's and the grown box's beside them): the background
        under an object (ground) and behind its top differ, and so do the object's own parts, so
        one pair for the whole box confuses colours that each band tells apart.
    band_overlap : float
        A band's models also learn from this fraction of a band's height into each neighbour, so
        that a part cut by the band edge is learnt on both sides of it.
    min_band_rows : int
        Fewest rows per band: a lower box gets fewer bands (one model where it is too low to split).

    Returns
    -------
    ndarray
        ``(H, W)`` float32 refined score, 0 outside ``boxes`` (the highest where boxes overlap).
    """
    h, w = score.shape
    out = np.zeros((h, w), np.float32)
    n_codes = bins**3
    for x, y, x2, y2 in boxes:
        gx, gy = int((x2 - x) * margin) + 2, int((y2 - y) * margin) + 2
        x1, y1, x3, y3 = max(0, x - gx), max(0, y - gy), min(w, x2 + gx), min(h, y2 + gy)
        rx1, rx2 = max(x1, x - radius), min(x3, x2 + radius)
        ry1, ry2 = max(y1, y - radius), min(y3, y2 + radius)
        # Re-decided: the box and the blur's reach.
        refined = score[ry1:ry2, rx1:rx2].copy()
        codes = _colour_codes(bgr[y1:y3, x1:x3], bins)
        n_bands = max(1, min(bands, (y2 - y) // min_band_rows))
        edges = np.linspace(y, y2, n_bands + 1).round().astype(int).tolist()
        edges[0], edges[-1] = ry1, ry2
        reach = int(band_overlap * (y2 - y) / n_bands)
        for top, bottom in zip(edges[:-1], edges[1:], strict=True):
            # Each band's models learn from its rows widened by ``reach`` into its neighbours (the end
            # bands from the grown box's ends).
            ty1 = y1 if top == ry1 else max(y1, top - reach)
            ty2 = y3 if bottom == ry2 else min(y3, bottom + reach)
            fy1, fy2 = max(y, ty1), min(y2, ty2)
            # Object weight of each pixel in the box: 0 up to bg_level, 1 from fg_level, linear
            # between. Outside the box every pixel counts as background.
            fg_weight = score[fy1:fy2, x:x2] - np.float32(bg_level)
            fg_weight *= np.float32(1.0 / (fg_level - bg_level))
            np.clip(fg_weight, 0.0, 1.0, out=fg_weight)
            fg_total = float(fg_weight.sum())
            if fg_total < 10 or (ty2 - ty1) * (x3 - x1) - fg_total < 10:
                continue
            # The background histogram is all pixels' minus the object's: one weighted count.
            fg_hist = np.bincount(
                codes[fy1 - y1 : fy2 - y1, x - x1 : x2 - x1].ravel(), fg_weight.ravel(), n_codes
            )
            bg_hist = np.bincount(codes[ty1 - y1 : ty2 - y1].ravel(), minlength=n_codes) - fg_hist
            table = _soft_posterior(fg_hist, bg_hist, n_codes)
            posterior = np.take(table, codes[top - y1 : bottom - y1, rx1 - x1 : rx2 - x1])
            band = refined[top - ry1 : bottom - ry1]
            band *= np.float32(1.0 - weight)
            band += np.float32(weight) * posterior
        if radius > 0:
            side = 2 * radius + 1
            refined = cv2.GaussianBlur(refined, (side, side), 0)
        box_out = out[y:y2, x:x2]
        np.maximum(box_out, refined[y - ry1 : y2 - ry1, x - rx1 : x2 - rx1], out=box_out)
    return out


def box_relative_levels(
    score: np.ndarray,
    boxes: list[tuple[int, int, int, int]],
    threshold: float,
    fraction: float = 0.75,
    quantile: float = 0.9,
    low: float = 0.55,
    high: float = 0.7,
    support: float = 0.5,
) -> np.ndarray:
    """Rescale each box's score so that one fixed ``threshold`` acts as a level relative to the box's peak.

    The score of :func:`hug_score` rises higher on a confidently moving, well-separated object than on
    a slow or weakly textured one, while the rim the flow smears around the object sits at a similar
    fraction of the object's level. One absolute level therefore keeps a halo around confident objects
    and cuts into weak ones. Each box's own level is ``fraction`` of the ``quantile`` of its score over
    the pixels above ``support`` (clipped to [``low``, ``high``]), and its score is scaled by
    ``threshold / level``, so thresholding the (interpolated) result at ``threshold`` applies each box's
    own level.

    Parameters
    ----------
    score : ndarray
        ``(H, W)`` float32 score in [0, 1], 0 outside ``boxes`` (from :func:`hug_score`).
    boxes : list of tuple of int
        ``(x1, y1, x2, y2)`` object boxes (x2/y2 exclusive), those ``score`` was computed for.
    threshold : float
        The fixed level the result will be thresholded at.
    fraction : float
        Box level as a fraction of its score quantile.
    quantile : float
        Quantile of the box's score (over pixels above ``support``) taken as its peak, in (0, 1].
    low, high : float
        Range the box level is clipped to.
    support : float
        Only pixels above this score count towards the quantile; boxes with fewer than 10 such pixels
        keep their score as it is.

    Returns
    -------
    ndarray
        ``(H, W)`` float32 rescaled score (where boxes overlap, the higher of their rescaled values).
    """
    out = np.zeros_like(score)
    for x, y, x2, y2 in boxes:
        box_score = score[y:y2, x:x2]
        values = box_score[box_score > support]
        factor = 1.0
        if values.size >= 10:
            # The order statistic by partition: np.quantile's interpolation costs several times more.
            k = int(quantile * (values.size - 1))
            peak = float(np.partition(values, k)[k])
            factor = threshold / min(max(fraction * peak, low), high)
        box_out = out[y:y2, x:x2]
        np.maximum(box_out, box_score * np.float32(factor), out=box_out)
    return out


def fill_holes(
    refined: np.ndarray,
    score: np.ndarray,
    threshold: float,
    max_fraction: float = 0.1,
    min_score: float = 0.55,
) -> np.ndarray:
    """Fill the small enclosed holes of a thresholded object score where the coarser score says object.

    Inside a moving object, parts whose colour the second colour model also sees in the background
    (dark windows, shadowed flanks, a bird's body between its wings) drop below ``threshold`` and
    leave holes in the mask although the motion and the first colour model called them object. A
    hole is a connected (4-neighbour) below-threshold component that touches no image border; it is
    filled when it is small (its outline encloses at most ``max_fraction`` of the above-threshold
    area) and its mean ``score`` is at least ``min_score``. The second test spares real gaps
    (between legs, inside a bicycle frame): the background seen through them scores low there too.

    Parameters
    ----------
    refined : ndarray
        ``(H, W)`` float32 score that is thresholded for the mask (e.g. from :func:`hug_score`).
    score : ndarray
        ``(H, W)`` float32 coarser object score the holes are checked against (e.g. from
        :func:`colour_blend`).
    threshold : float
        Level above which ``refined`` is object.
    max_fraction : float
        Largest hole filled, as a fraction of the object area (all pixels above ``threshold``).
    min_score : float
        Smallest mean ``score`` over a hole for it to be filled.

    Returns
    -------
    ndarray
        ``refined`` with the filled holes set to 1 (a copy when any hole is filled, else ``refined``).
    """
    above = (refined > threshold).view(np.uint8)
    # Two-level contours: the outlines of the object's pieces and of their holes. The object is
    # traced 8-connected, so its holes are 4-connected; a background component touching the border
    # is no hole (the image is taken as surrounded by background). Tracing only the outlines is
    # several times cheaper than labelling every pixel.
    contours, hierarchy = cv2.findContours(above, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if hierarchy is None:
        return refined
    limit = max_fraction * np.count_nonzero(above)
    out = refined
    # Holes are the contours with a parent (outer outlines have none).
    for index in np.flatnonzero(hierarchy[0, :, 3] >= 0):
        contour = contours[index]
        if cv2.contourArea(contour) > limit:
            continue  # too large to be a missed part
        x, y, bw, bh = cv2.boundingRect(contour)
        inside = np.zeros((bh, bw), np.uint8)
        cv2.fillPoly(inside, [contour], 1, offset=(-x, -y))
        # The traced outline runs over object pixels: the hole is what is inside it and not object.
        hole = cv2.compare(inside, above[y : y + bh, x : x + bw], cv2.CMP_GT)
        if cv2.mean(score[y : y + bh, x : x + bw], mask=hole)[0] < min_score:
            continue
        if out is refined:
            out = refined.copy()
        out[y : y + bh, x : x + bw][hole > 0] = 1.0
    return out


def upsample_threshold(score: np.ndarray, size: tuple[int, int], threshold: float) -> np.ndarray:
    """Full-size binary mask from a working-size soft score: interpolate the score, then threshold it.

    Thresholding after the (bilinear) interpolation puts the mask's outline between working pixels,
    where the score crosses the level, instead of on the blocky grid of an upsampled binary mask; it
    costs no more (OpenCV resizes float32 maps about as fast as uint8 ones).

    Parameters
    ----------
    score : ndarray
        ``(h, w)`` float32 score at working size.
    size : tuple of int
        ``(W, H)`` of the output mask.
    threshold : float
        Level the interpolated score must exceed.

    Returns
    -------
    ndarray
        ``(H, W)`` uint8 mask, 255 = object.
    """
    big = cv2.resize(score.astype(np.float32, copy=False), size, interpolation=cv2.INTER_LINEAR)
    # numpy's comparison (against the level as float32, as cv2.compare converts it) and an in-place
    # scaling to 255 take a third of cv2.compare's time here.
    mask = np.greater(big, np.float32(threshold)).view(np.uint8)
    return np.multiply(mask, np.uint8(255), out=mask)


@dataclass
class Region:
    """One connected foreground region (possibly several merged blobs) at working size.

    Attributes
    ----------
    box : tuple of int
        ``(x1, y1, x2, y2)`` with x2/y2 exclusive.
    area : int
        Foreground pixels in the region.
    score : float
        Mean evidence over the region's pixels.
    label : int
        Label value of the region in the label image returned with it.
    """

    box: tuple[int, int, int, int]
    area: int
    score: float
    label: int


def extract_regions(
    mask: np.ndarray,
    evidence: np.ndarray,
    min_area: int,
    merge_radius: int,
) -> tuple[list[Region], np.ndarray]:
    """Group mask pixels into regions, merging blobs closer than ``merge_radius``.

    Parameters
    ----------
    mask : ndarray
        ``(H, W)`` bool foreground mask.
    evidence : ndarray
        ``(H, W)`` float32 evidence map (for region scores).
    min_area : int
        Regions with fewer foreground pixels are dropped.
    merge_radius : int
        Blobs whose gap is under this many pixels become one region (parts of one object).

    Returns
    -------
    regions : list of Region
        Largest first.
    labels : ndarray
        ``(H, W)`` int32 label image (0 = background; pixels of dropped regions are 0).
    """
    mask_u8 = mask.view(np.uint8) if mask.dtype == bool else (mask > 0).astype(np.uint8)
    count, blob_labels, stats, _ = cv2.connectedComponentsWithStats(mask_u8, connectivity=8)
    if count <= 1:
        return [], np.zeros(mask.shape, np.int32)
    group_labels = None
    if merge_radius > 0:
        # A rectangular dilation is separable (fast); proximity in a box sense is enough for merging.
        k = 2 * merge_radius + 1
        grouped = cv2.dilate(mask_u8, cv2.getStructuringElement(cv2.MORPH_RECT, (k, k)))
        _, group_labels = cv2.connectedComponents(grouped, connectivity=8)
    # Per blob, work inside its stats box only (few blobs, small boxes: cheaper than whole-frame passes).
    groups: dict[int, list[int]] = {}
    blob_sum = np.zeros(count)
    for blob in range(1, count):
        x, y, bw, bh, area = (int(v) for v in stats[blob])
        inside = blob_labels[y : y + bh, x : x + bw] == blob
        blob_sum[blob] = float(evidence[y : y + bh, x : x + bw][inside].sum())
        if group_labels is None:
            group = blob
        else:
            # Every blob lies inside exactly one group: read it at any of the blob's pixels.
            iy, ix = np.unravel_index(int(np.argmax(inside)), inside.shape)
            group = int(group_labels[y + iy, x + ix])
        groups.setdefault(group, []).append(blob)
    regions: list[Region] = []
    keep_lut = np.zeros(count, np.int32)
    for group, blobs in groups.items():
        area = int(stats[blobs, cv2.CC_STAT_AREA].sum())
        if area < min_area:
            continue
        x1 = int(stats[blobs, cv2.CC_STAT_LEFT].min())
        y1 = int(stats[blobs, cv2.CC_STAT_TOP].min())
        x2 = int((stats[blobs, cv2.CC_STAT_LEFT] + stats[blobs, cv2.CC_STAT_WIDTH]).max())
        y2 = int((stats[blobs, cv2.CC_STAT_TOP] + stats[blobs, cv2.CC_STAT_HEIGHT]).max())
        regions.append(
            Region(box=(x1, y1, x2, y2), area=area, score=float(blob_sum[blobs].sum() / area), label=group)
        )
        keep_lut[blobs] = group
    labels = np.take(keep_lut, blob_labels)  # ~2x faster than fancy indexing, same result
    regions.sort(key=lambda r: r.area, reverse=True)
    return regions, labels


def tighten_region(region: Region, mask: np.ndarray, min_fraction: float = 0.3) -> Region:
    """Shrink a region's box to the bounding box of ``mask`` pixels inside it (never grow it).

    Parameters
    ----------
    region : Region
        Region from :func:`extract_regions` (its box comes from the blurry motion mask).
    mask : ndarray
        ``(H, W)`` bool refined mask (e.g. from :func:`colour_refine`).
    min_fraction : float
        The box is kept as it is when fewer than this fraction of the region's area remain in it.

    Returns
    -------
    Region
        A region with the tightened box (area and score unchanged).
    """
    x1, y1, x2, y2 = region.box
    inside = mask[y1:y2, x1:x2]
    if np.count_nonzero(inside) < min_fraction * region.area:
        return region
    rows = np.flatnonzero(inside.any(axis=1))
    cols = np.flatnonzero(inside.any(axis=0))
    box = (x1 + int(cols[0]), y1 + int(rows[0]), x1 + int(cols[-1]) + 1, y1 + int(rows[-1]) + 1)
    return Region(box=box, area=region.area, score=region.score, label=region.label)


def core_region(
    region: Region,
    mask: np.ndarray,
    evidence: np.ndarray,
    level: float = 0.7,
    min_fraction: float = 0.3,
    rim_weight: float = 0.4,
) -> Region:
    """Shrink a region's box to its confidently moving core: mask pixels with evidence >= ``level``.

    The region's outline comes from evidence above the (low) mask threshold, which also takes in the
    rim of weaker motion next to an object: flow smeared onto the background, parallax of the ground
    the object stands on, splashes and dust it throws up. That rim stretches the box well beyond the
    object; the pixels the evidence is sure of are mostly the object itself.

    Parameters
    ----------
    region : Region
        Region from :func:`extract_regions` (possibly tightened by :func:`tighten_region`).
    mask : ndarray
        ``(H, W)`` bool object mask (e.g. the colour-refined mask).
    evidence : ndarray
        ``(H, W)`` float32 accumulated motion evidence in [0, 1].
    level : float
        Evidence at and above which a pixel belongs to the core.
    min_fraction : float
        The box is kept as it is when the core has fewer than this fraction of the region's area (a
        weak object has no reliable core).
    rim_weight : float
        The box's sides are placed this fraction of the way from the core's box back to the region's
        box: a flat or slowly moving part of an object can have evidence below ``level`` too.

    Returns
    -------
    Region
        A region with the core's box (area, score and label unchanged).
    """
    x1, y1, x2, y2 = region.box
    core = (evidence[y1:y2, x1:x2] >= level) & mask[y1:y2, x1:x2]
    if np.count_nonzero(core) < min_fraction * region.area:
        return region
    rows = np.flatnonzero(core.any(axis=1))
    cols = np.flatnonzero(core.any(axis=0))
    core_box = np.array([x1 + cols[0], y1 + rows[0], x1 + cols[-1] + 1, y1 + rows[-1] + 1], np.float64)
    blended = core_box + rim_weight * (np.array(region.box, np.float64) - core_box)
    box = tuple(int(v) for v in np.round(blended))
    return Region(box=box, area=region.area, score=region.score, label=region.label)


def drop_weak_components(
    score: np.ndarray,
    evidence: np.ndarray,
    threshold: float,
    level: float,
    percentile: float = 90.0,
    keep_boxes: list[tuple[int, int, int, int]] | None = None,
) -> np.ndarray:
    """Remove the parts of a mask whose motion evidence is weak next to the frame's strongest part.

    The mask (``score`` above ``threshold``) is split into connected components and each is rated
    by a high percentile of its accumulated evidence (robust to a few stray pixels, yet high for a
    moving object whose evidence is strong in its middle even when its rim is weak). Components
    below ``level`` times the best component's rating are set to 0: blobs of ground parallax, flow
    errors or drift next to a moving object pass the low mask threshold but never reach the
    evidence a real moving object has in its core. The rating is relative, so a frame whose
    objects all move slowly keeps them; a second real object is dropped only when its evidence
    stays below ``level`` (the best rating is at most 1). Where the caller reports objects
    (``keep_boxes``), the best-rated component inside each of them is always kept, so a reported
    second object that moves more slowly than the first keeps its mask.

    Parameters
    ----------
    score : ndarray
        ``(H, W)`` float32 object score (e.g. from :func:`hug_score`).
    evidence : ndarray
        ``(H, W)`` float32 accumulated motion evidence in [0, 1].
    threshold : float
        Level of ``score`` that defines the mask.
    level : float
        Fraction of the best component's rating a component must reach to be kept (0 keeps all).
    percentile : float
        Percentile of a component's evidence that rates it (read from a histogram of 64 levels).
    keep_boxes : list of tuple of int, optional
        ``(x1, y1, x2, y2)`` boxes (x2/y2 exclusive) of reported objects: the best-rated component
        overlapping each is never dropped.

    Returns
    -------
    ndarray
        ``score`` with the weak components' pixels set to 0 (the input itself when nothing is dropped).
    """
    if level <= 0:
        return score
    mask = (score > threshold).view(np.uint8)
    # Only the mask's bounding box is labelled (the score is 0 outside the object boxes).
    x, y, bw, bh = cv2.boundingRect(mask)
    if bw == 0:
        return score
    count, labels = cv2.connectedComponents(mask[y : y + bh, x : x + bw], connectivity=8)
    if count <= 2:
        return score
    # Percentiles of all components at once from a (component, evidence level) histogram: one pass
    # over the mask pixels instead of a sort per component.
    steps = 64
    inside = labels > 0
    components = labels[inside]
    levels = np.minimum((evidence[y : y + bh, x : x + bw][inside] * steps).astype(np.intp), steps - 1)
    histogram = np.bincount(components * steps + levels, minlength=count * steps).reshape(count, steps)
    cumulative = np.cumsum(histogram, axis=1)
    ratings = (cumulative < (percentile / 100.0) * cumulative[:, -1:]).sum(axis=1) / steps
    weak = ratings < level * ratings[1:].max()
    weak[0] = False
    for x1, y1, x2, y2 in keep_boxes or ():
        inside_box = labels[max(y1 - y, 0) : max(y2 - y, 0), max(x1 - x, 0) : max(x2 - x, 0)]
        present = np.unique(inside_box[inside_box > 0])
        if present.size:
            weak[present[np.argmax(ratings[present])]] = False
    if not weak.any():
        return score
    out = score.copy()
    crop = out[y : y + bh, x : x + bw]
    crop[weak[labels]] = 0.0
    return out
