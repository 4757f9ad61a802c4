"""Mask refinement: the object's colours fill out the motion mask, then the reported mask hugs the object.

:func:`colour_blend` (:func:`colour_refine` thresholds it) re-decides the pixels around each region with an
object-vs-surroundings colour model learnt from the frame itself, so the mask covers the object rather
than only its fastest-moving parts; the boxes come from that mask. The *reported* mask is refined per
box afterwards: a second colour model learnt from the colour-filled score (:func:`hug_score`), a level
per box relative to its own peak (:func:`box_relative_levels`), enclosed holes filled
(:func:`fill_holes`), parts much weaker than the frame's strongest dropped (:func:`drop_weak_components`),
and the score interpolated to full size before it is thresholded (:func:`upsample_threshold`). The boxes
do not depend on those steps.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..colour_codes import colour_codes as _colour_codes
from .regions import Region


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
