"""The guided filter, and mask outlines moved onto the frame's edges with it.

:mod:`motionscope.motion` reports a mask interpolated from its working size, whose outline is a
working pixel or two off the object's edge; :mod:`motionscope.recognition` draws the masks of the
objects the learned detector adds from colour, closed over a few pixels. Both are snapped to the
frame's edges around their boxes with this one function.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from .boxes import pixel_box

#: Regularisation of the mask's edge snapping (:func:`snap_mask_to_edges`), on gray levels in [0, 1]:
#: an edge of about 8 grey levels (standard deviation 0.03) or more in a window is followed.
SNAP_EPS = 1e-3
#: Longest side (px) of the window the snapping works on (:func:`snap_mask_to_edges`).
SNAP_SIDE = 192
#: Window radius of the snapping, working px (the interpolated outline's error; the default of both
#: the default profile's ``snap_radius`` and the recogniser's ``learned_mask_snap``).
SNAP_RADIUS = 2.5
#: Level of the filtered mask above which a pixel is object (tuned on davis2016-train: 0.40 and 0.45
#: equal, 0.5 lower; docs/default_profile.md, 2026-12-24).
SNAP_LEVEL = 0.45


def guided_filter(guide: np.ndarray, source: np.ndarray, radius: int = 6, eps: float = 0.01) -> np.ndarray:
    """Edge-preserving smoothing of ``source`` following the edges of a gray ``guide`` (He et al. 2010).

    Inside a window the output is a linear function of the guide's intensity, so it changes where the
    image changes; where the guide is flat (variance under ``eps``) it is ``source``'s local mean. Box
    filters only, so the cost does not grow with ``radius``. Used to snap the default profile's blurry
    flow-based evidence (``guided_radius``) and the reported masks (:func:`snap_mask_to_edges`) to the
    object's image edges.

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


def snap_mask_to_edges(
    mask: np.ndarray,
    frame: np.ndarray,
    boxes: Sequence[tuple[float, float, float, float]],
    radius: float,
    level: float = SNAP_LEVEL,
    eps: float = SNAP_EPS,
) -> np.ndarray:
    """The full-size mask with its outline moved onto the frame's edges, around each box.

    The mask comes from a working-size score, interpolated: its outline is smooth and off the object's
    edge by up to a working pixel or two. A guided filter of the mask by the gray frame
    (:func:`guided_filter`) follows the frame's edges within ``radius`` px; thresholded at ``level``,
    the outline lies on them. Computed on each box and a margin of ``2 * radius`` at half the frame's
    resolution (a quarter of the pixels; DAVIS J as at full resolution within 0.001), reduced further
    to at most :data:`SNAP_SIDE` px a side.

    Parameters
    ----------
    mask : ndarray
        ``(H, W)`` uint8 mask, 255 = object.
    frame : ndarray
        ``(H, W)`` uint8 gray frame, or ``(H, W, 3)`` BGR (converted to gray around the boxes only).
    boxes : sequence of (x1, y1, x2, y2)
        The reported boxes (frame px); the mask is changed only around them.
    radius : float
        Window radius, frame px (about two working pixels: the interpolated outline's error).
    level : float
        Level of the filtered mask (0-1) above which a pixel is object; below 0.5 because the mask
        under-covers more than it over-covers (DAVIS: about 15 % of the object missed on the frames
        where the box is right).
    eps : float
        Regularisation on gray levels scaled to [0, 1].

    Returns
    -------
    ndarray
        A new uint8 mask (``mask`` itself when there are no boxes or ``radius`` is under 2).
    """
    if not len(boxes) or radius < 2:
        return mask
    h, w = mask.shape[:2]
    margin = int(2 * radius) + 2
    out = mask.copy()
    for box in boxes:
        x1, y1, x2, y2 = pixel_box(box, w, h)
        x1, y1, x2, y2 = max(x1 - margin, 0), max(y1 - margin, 0), min(x2 + margin, w), min(y2 + margin, h)
        if x2 - x1 < 8 or y2 - y1 < 8:
            continue
        # Half resolution or coarser, halved until at most SNAP_SIDE px a side: a large object's IoU
        # is not changed by an outline a pixel or two off, and the cost then stays that of a small
        # one. By halving (OpenCV's area resampling is fast for a factor of 2, several times slower
        # for 3); the margin holds the few px the window loses to make its sides multiples of it.
        factor = 2
        while max(x2 - x1, y2 - y1) > SNAP_SIDE * factor:
            factor *= 2
        x2, y2 = x1 + (x2 - x1) // factor * factor, y1 + (y2 - y1) // factor * factor
        guide, src = frame[y1:y2, x1:x2], mask[y1:y2, x1:x2]
        if guide.ndim == 3:
            guide = cv2.cvtColor(guide, cv2.COLOR_BGR2GRAY)
        for _ in range(factor.bit_length() - 1):
            guide = cv2.resize(guide, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)
            src = cv2.resize(src, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)
        src = src.astype(np.float32) * np.float32(1 / 255)
        snapped = guided_filter(guide, src, max(1, int(round(radius / factor))), eps)
        # Interpolated and thresholded as 8-bit levels (several times faster than float at full size).
        levels = cv2.convertScaleAbs(snapped, alpha=255.0)
        big = cv2.resize(levels, (x2 - x1, y2 - y1), interpolation=cv2.INTER_LINEAR)
        out[y1:y2, x1:x2] = cv2.compare(big, level * 255.0, cv2.CMP_GT)
    return out
