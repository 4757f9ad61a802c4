"""Low-level figures: mask and box IoU, greedy box matching, boxes of mask regions, fast closing.

Boxes are ``[x1, y1, x2, y2]`` in pixels with ``x2``/``y2`` exclusive (the convention of
:mod:`motionscope.results`), so a box's area is ``(x2 - x1) * (y2 - y1)`` and the box of a single pixel at
``(x, y)`` is ``[x, y, x + 1, y + 1]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import cv2
import numpy as np

from ..boxes import as_boxes, clip_box, pairwise_iou

__all__ = [
    "Match",
    "box_iou",
    "box_iou_matrix",
    "boxes_from_mask",
    "close_mask",
    "fill_boxes",
    "mask_bbox",
    "mask_iou",
    "match_boxes",
]


def mask_iou(gt: np.ndarray, pred: np.ndarray) -> float | None:
    """Intersection over union of two masks (nonzero = object); ``None`` when both are empty.

    An empty prediction against a nonempty ground truth gives 0.0.
    """
    g = np.asarray(gt) != 0
    p = np.asarray(pred) != 0
    if g.shape != p.shape:
        raise ValueError(f"mask shapes differ: {g.shape} vs {p.shape}")
    union = int(np.count_nonzero(g | p))
    if union == 0:
        return None
    return int(np.count_nonzero(g & p)) / union


def box_iou_matrix(a, b) -> np.ndarray:
    """IoU of every box in ``a`` (N, 4) with every box in ``b`` (M, 4): an (N, M) array."""
    return pairwise_iou(a, b)


def box_iou(a, b) -> float:
    """IoU of two boxes ``[x1, y1, x2, y2]`` (0.0 when they do not overlap or both are degenerate)."""
    return float(box_iou_matrix([a], [b])[0, 0])


@dataclass
class Match:
    """Result of :func:`match_boxes` for one frame.

    ``pairs`` holds ``(gt_index, pred_index, iou)`` for every true positive, best IoU first.
    """

    pairs: list[tuple[int, int, float]] = field(default_factory=list)
    n_gt: int = 0
    n_pred: int = 0

    @property
    def tp(self) -> int:
        return len(self.pairs)

    @property
    def fp(self) -> int:
        return self.n_pred - len(self.pairs)

    @property
    def fn(self) -> int:
        return self.n_gt - len(self.pairs)

    @property
    def unmatched_gt(self) -> list[int]:
        used = {g for g, _, _ in self.pairs}
        return [i for i in range(self.n_gt) if i not in used]

    @property
    def unmatched_pred(self) -> list[int]:
        used = {p for _, p, _ in self.pairs}
        return [i for i in range(self.n_pred) if i not in used]


def match_boxes(gt_boxes, pred_boxes, thr: float = 0.5) -> Match:
    """One-to-one greedy matching of predicted to ground-truth boxes in one frame.

    All (gt, pred) pairs with IoU >= ``thr`` are taken in order of decreasing IoU (ties: lower gt index,
    then lower pred index first); a pair is kept when neither box has been used yet. Kept pairs are true
    positives, unused predictions false positives, unused ground-truth boxes false negatives.
    """
    g = as_boxes(gt_boxes)
    p = as_boxes(pred_boxes)
    m = Match(n_gt=len(g), n_pred=len(p))
    if len(g) == 0 or len(p) == 0:
        return m
    iou = box_iou_matrix(g, p)
    gi, pj = np.nonzero(iou >= thr)
    if gi.size == 0:
        return m
    vals = iou[gi, pj]
    order = np.lexsort((pj, gi, -vals))
    used_g: set[int] = set()
    used_p: set[int] = set()
    for k in order:
        a, b = int(gi[k]), int(pj[k])
        if a in used_g or b in used_p:
            continue
        used_g.add(a)
        used_p.add(b)
        m.pairs.append((a, b, float(vals[k])))
    return m


def mask_bbox(mask: np.ndarray) -> np.ndarray | None:
    """Bounding box ``[x1, y1, x2, y2]`` (exclusive end) of all nonzero pixels, or ``None`` if empty."""
    m = np.asarray(mask) != 0
    rows = np.flatnonzero(m.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(m.any(axis=0))
    return np.array([cols[0], rows[0], cols[-1] + 1, rows[-1] + 1], dtype=np.float64)


# --------------------------------------------------------------------------------------------------------
# Closing with OpenCV's elliptical structuring element, computed exactly but much faster than
# cv2.morphologyEx for large kernels (a 51-px ellipse takes ~40 ms per 854x480 frame there, a few ms here).
# The kernel is split into its rows; each row is a horizontal run, computed for every run length from
# one-sided running max/min, and the rows are combined with shifted max/min. Borders behave like
# cv2.morphologyEx's default (pixels outside the image never dilate and never erode).


@lru_cache(maxsize=32)
def _ellipse_rows(px: int) -> tuple[tuple[tuple[int, int, int], ...], int]:
    """Rows of ``cv2.getStructuringElement(MORPH_ELLIPSE, (px, px))`` as ``(dy, dx_lo, length)``."""
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (px, px))
    cy, cx = px // 2, px // 2  # OpenCV's default anchor
    rows = []
    for i in range(k.shape[0]):
        nz = np.flatnonzero(k[i])
        if nz.size:
            if nz[-1] - nz[0] + 1 != nz.size:  # pragma: no cover - OpenCV ellipses are row-convex
                raise AssertionError("structuring element row is not a single run")
            rows.append((i - cy, int(nz[0]) - cx, int(nz.size)))
    pad = max(max(abs(dy), abs(lo), abs(lo + n - 1)) for dy, lo, n in rows)
    return tuple(rows), pad


def _morph(m: np.ndarray, rows, pad: int, dilate: bool) -> np.ndarray:
    # Work on one flat, padded, C-contiguous array so that every shift (horizontal by s, vertical by
    # dy rows) is a plain offset into it: contiguous element-wise ops, no per-row strides. The running
    # max/min over n pixels is extended in place, n = 1, 2, ...; the rows needing each n are applied
    # to the output as soon as it is there.
    h, w = m.shape
    wb = w + 2 * pad
    margin = pad + 1
    total = (h + 2 * pad) * wb + 2 * margin
    flat = np.full(total, not dilate, dtype=bool)
    flat[margin : margin + (h + 2 * pad) * wb].reshape(h + 2 * pad, wb)[pad : pad + h, pad : pad + w] = m
    op = np.logical_or if dilate else np.logical_and
    by_len: dict[int, list[tuple[int, int]]] = {}
    for dy, lo, n in rows:
        by_len.setdefault(n, []).append((dy, lo))
    base = margin + pad * wb
    size = h * wb
    out = None
    cur = flat.copy()
    for n in range(1, max(by_len) + 1):
        if n > 1:
            k = total - n + 1
            op(cur[:k], flat[n - 1 :], out=cur[:k])  # cur[i] = op(flat[i .. i+n-1])
        for dy, lo in by_len.get(n, ()):
            s = base + dy * wb + lo
            if out is None:
                out = cur[s : s + size].copy()
            else:
                op(out, cur[s : s + size], out=out)
    return out.reshape(h, wb)[:, pad : pad + w]


def close_mask(mask: np.ndarray, px: int) -> np.ndarray:
    """Morphological closing with a ``px`` x ``px`` elliptical kernel; returns a bool mask.

    Pixel-for-pixel identical to ``cv2.morphologyEx(mask, cv2.MORPH_CLOSE,
    cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (px, px)))``; ``px <= 1`` returns the mask unchanged.
    """
    m = np.asarray(mask) != 0
    px = int(px)
    if px <= 1 or not m.any():
        return m
    rows, pad = _ellipse_rows(px)
    # Only pixels within 2*pad of the foreground can differ from 0 after dilation and erosion, so work
    # on that crop (clipped at the frame edges, where the border rule above applies unchanged).
    ys = np.flatnonzero(m.any(axis=1))
    xs = np.flatnonzero(m.any(axis=0))
    y0, y1 = max(0, ys[0] - 2 * pad - 1), min(m.shape[0], ys[-1] + 2 * pad + 2)
    x0, x1 = max(0, xs[0] - 2 * pad - 1), min(m.shape[1], xs[-1] + 2 * pad + 2)
    out = np.zeros(m.shape, dtype=bool)
    crop = np.ascontiguousarray(m[y0:y1, x0:x1])
    out[y0:y1, x0:x1] = _morph(_morph(crop, rows, pad, True), rows, pad, False)
    return out


def boxes_from_mask(mask: np.ndarray, close_px: int = 0, min_area_frac: float = 0.0) -> np.ndarray:
    """Boxes of the connected regions of a mask, as an (N, 4) float array ``[x1, y1, x2, y2]``.

    The mask (nonzero = moving) is first closed with a ``close_px`` elliptical kernel (see
    :func:`close_mask`; 0 or 1 = no closing); regions are 8-connected; a region whose pixel count is
    smaller than ``min_area_frac`` times the frame area (height x width) is dropped.
    """
    m = close_mask(mask, close_px) if close_px and close_px > 1 else np.asarray(mask) != 0
    if not m.any():
        return np.zeros((0, 4), dtype=np.float64)
    n, _, stats, _ = cv2.connectedComponentsWithStats(m.view(np.uint8), connectivity=8)
    st = stats[1:]
    keep = st[:, cv2.CC_STAT_AREA] >= float(min_area_frac) * m.shape[0] * m.shape[1]
    st = st[keep]
    x = st[:, cv2.CC_STAT_LEFT].astype(np.float64)
    y = st[:, cv2.CC_STAT_TOP].astype(np.float64)
    return np.stack([x, y, x + st[:, cv2.CC_STAT_WIDTH], y + st[:, cv2.CC_STAT_HEIGHT]], axis=1)


def fill_boxes(boxes, height: int, width: int) -> np.ndarray:
    """Box-filled mask: a bool ``(height, width)`` mask with every box's pixels set.

    Box corners are rounded to the nearest pixel edge (``round(x1) <= x < round(x2)``) and clipped to
    the frame.
    """
    out = np.zeros((int(height), int(width)), dtype=bool)
    for box in as_boxes(boxes):
        a, c, b, d = (int(v) for v in clip_box([round(v) for v in box], width, height))
        if b > a and d > c:
            out[c:d, a:b] = True
    return out
