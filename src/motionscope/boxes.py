"""Box geometry shared by the tracker, recognition, the evaluation and the demo: boxes are ``[x1, y1, x2, y2]``."""

from __future__ import annotations

import math

import numpy as np


def pixel_box(box, width: int, height: int) -> tuple[int, int, int, int]:
    """The whole pixels ``box`` touches, inside a ``width`` x ``height`` image (x2, y2 exclusive).

    The corners are rounded outwards (floor, ceil) and clipped to the image, so the result may be
    empty (``x2 <= x1``) for a box outside it.
    """
    x1, y1, x2, y2 = box
    return (
        max(math.floor(x1), 0),
        max(math.floor(y1), 0),
        min(math.ceil(x2), int(width)),
        min(math.ceil(y2), int(height)),
    )


def clip_box(box, width: float, height: float) -> tuple[float, float, float, float]:
    """``box`` cut to a ``width`` x ``height`` frame (each corner clamped to it; the box may come out empty)."""
    x1, y1, x2, y2 = box
    x1, x2 = min(max(x1, 0.0), width), min(max(x2, 0.0), width)
    y1, y2 = min(max(y1, 0.0), height), min(max(y2, 0.0), height)
    return float(x1), float(y1), float(x2), float(y2)


def touches_border(box, width: float, height: float, margin: float | tuple[float, float] = 1.0) -> bool:
    """Whether ``box`` reaches within ``margin`` px of a ``width`` x ``height`` frame's border
    (one margin, or ``(across, down)``: the left and right edges' and the top and bottom edges')."""
    mx, my = margin if isinstance(margin, tuple) else (margin, margin)
    x1, y1, x2, y2 = box
    return x1 <= mx or y1 <= my or x2 >= width - mx or y2 >= height - my


def as_boxes(boxes) -> np.ndarray:
    """Any sequence of boxes as an ``(N, 4)`` float64 array (``(0, 4)`` when empty)."""
    a = np.asarray(boxes, dtype=np.float64)
    return np.zeros((0, 4), np.float64) if a.size == 0 else a.reshape(-1, 4)


def intersections_and_areas(a, b) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairwise intersection areas ``(N, M)`` of boxes ``a`` and ``b``, and each set's areas.

    Degenerate boxes (x2 < x1 or y2 < y1) have area 0.
    """
    a, b = as_boxes(a), as_boxes(b)
    # np.maximum(x, 0) is what np.clip(x, 0, None) computes, without its wrapper's overhead (the
    # tracker calls this every frame on a handful of boxes).
    ix = np.maximum(np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]), 0)
    iy = np.maximum(np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]), 0)
    area_a = np.maximum(a[:, 2] - a[:, 0], 0) * np.maximum(a[:, 3] - a[:, 1], 0)
    area_b = np.maximum(b[:, 2] - b[:, 0], 0) * np.maximum(b[:, 3] - b[:, 1], 0)
    return ix * iy, area_a, area_b


def pairwise_iou(a, b) -> np.ndarray:
    """IoU of every box in ``a`` with every box in ``b``: an ``(N, M)`` array in [0, 1]."""
    inter, area_a, area_b = intersections_and_areas(a, b)
    union = area_a[:, None] + area_b[None, :] - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)


def pairwise_containment(a, b) -> np.ndarray:
    """Intersection over the smaller box's area (1 when one box lies inside the other): ``(N, M)``."""
    inter, area_a, area_b = intersections_and_areas(a, b)
    smaller = np.minimum(area_a[:, None], area_b[None, :])
    return np.where(smaller > 0, inter / np.where(smaller > 0, smaller, 1.0), 0.0)


def iou_and_inside(a, b) -> tuple[float, float]:
    """IoU of two single boxes ``a`` and ``b``, and the share of ``a`` inside ``b``.

    Plain floats for the per-box loops of recognition (cheaper than the array functions above on one
    pair); a zero-area box has IoU 0 with anything.
    """
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    area_a = max((a[2] - a[0]) * (a[3] - a[1]), 1e-9)
    area_b = max((b[2] - b[0]) * (b[3] - b[1]), 1e-9)
    return inter / (area_a + area_b - inter), inter / area_a


def enclosing_box(boxes) -> tuple[float, float, float, float]:
    """The smallest box holding every box of ``boxes`` (a non-empty sequence)."""
    return (
        min(b[0] for b in boxes),
        min(b[1] for b in boxes),
        max(b[2] for b in boxes),
        max(b[3] for b in boxes),
    )


def mask_within(mask: np.ndarray, boxes, kept_boxes) -> np.ndarray:
    """``mask`` with each box's pixels outside its ``kept_boxes`` entry cleared (None: all kept).

    Used where a box is cut to the part that is the object (its cast shadow left out, a sole learned
    object in a loose motion box). Returns ``mask`` itself when there is nothing to clear, else a
    changed copy.
    """
    out = mask
    h, w = mask.shape[:2]
    for box, kept_box in zip(boxes, kept_boxes, strict=True):
        if kept_box is None:
            continue
        if out is mask:
            out = mask.copy()
        x1, y1, x2, y2 = pixel_box(box, w, h)
        fx1, fy1, fx2, fy2 = pixel_box(kept_box, w, h)
        fx1, fy1, fx2, fy2 = max(fx1, x1), max(fy1, y1), min(fx2, x2), min(fy2, y2)
        kept = out[fy1:fy2, fx1:fx2].copy()
        out[y1:y2, x1:x2] = 0
        out[fy1:fy2, fx1:fx2] = kept
    return out


def clear_boxes(mask: np.ndarray, boxes, kept_boxes) -> np.ndarray:
    """``mask`` with the pixels of ``boxes`` cleared, except those inside any of ``kept_boxes``.

    Returns ``mask`` itself when ``boxes`` is empty, else a changed copy.
    """
    if not boxes:
        return mask
    h, w = mask.shape[:2]
    kept = [pixel_box(box, w, h) for box in kept_boxes]
    out = mask.copy()
    for box in boxes:
        x1, y1, x2, y2 = pixel_box(box, w, h)
        if x2 <= x1 or y2 <= y1:
            continue  # outside the frame
        cleared = np.ones((y2 - y1, x2 - x1), bool)  # within the box only, not the whole frame
        for kx1, ky1, kx2, ky2 in kept:
            cleared[max(ky1 - y1, 0) : max(ky2 - y1, 0), max(kx1 - x1, 0) : max(kx2 - x1, 0)] = False
        out[y1:y2, x1:x2][cleared] = 0
    return out
