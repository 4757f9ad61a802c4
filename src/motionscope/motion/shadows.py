"""Cast shadows kept out of the boxes: the ground an object darkens moves with it, but is not it.

A moving object's cast shadow moves with the object, so the motion evidence and the colour fill take it
in, and the box grows by the shadow (a car seen from a drone with the sun low: twice its area). A cast
shadow darkens the ground without changing its colour or its grain (Cucchiara et al., "Detecting
moving objects, ghosts and shadows in video streams", 2003: brightness ratio in a band, chromaticity
kept). The ground around the box stands for the background the shadow falls on, so a mask pixel is
shadow where, against the median colour of that surrounding ground,

- its brightness ratio is in ``[low, high]`` (darker, but not black: a black tyre or car is darker
  still, or has a strong edge),
- its chromaticity (normalised r, g, b) differs by at most ``chroma``,
- and it is no more textured than the ground is, scaled by that ratio (:data:`TEXTURE_FACTOR` times,
  plus :data:`TEXTURE_SLACK`): shadowed road keeps the road's grain, an object has its own edges.

:func:`shadow_free_box` gives the box around the rest of the mask; :class:`TrackShadowCuts` measures
each track every other frame and carries its cut between. The shadow is cut only when that
rest is at least :data:`MIN_KEPT` of the box's mask (a dark grey object on a grey road would otherwise
vanish). Only boxes are cut, not the reported mask: cut masks lost dark grey object parts inside
their boxes (DAVIS elephant and hike, J -0.07) while the boxes stayed the same. Each box is measured on
a crop of the frame around it (the box and half its size each side) reduced to at most :data:`CROP_SIDE` px a side: small
objects at their source resolution (at the working size a drone's car is a few pixels and its shadow
a smear), large ones at a cost that does not grow with them.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from ..boxes import pixel_box

Box = tuple[float, float, float, float]
#: Share of a box's width or height cut from its left, top, right and bottom.
Insets = tuple[float, float, float, float]

#: Longest side (px) of the crop a box's shadow is measured on.
CROP_SIDE = 160
#: A shadow pixel's texture may be this many times the ground's, times its brightness ratio ...
TEXTURE_FACTOR = 2.0
#: ... plus this (grey levels, about the sensor noise): smooth ground has almost no detail to scale.
TEXTURE_SLACK = 2.0
#: Share of a box's mask pixels that must be left for the shadow to be cut.
MIN_KEPT = 0.3
#: Parts of what is left smaller than this share of its largest part are shadow specks.
MIN_PART = 0.1
#: Ground pixels the median colour needs.
MIN_GROUND_PIXELS = 20


def _texture(gray: np.ndarray) -> np.ndarray:
    """Local detail: ``|gray - its 5x5 mean|``, averaged over 3x3 (grey levels).

    A high-pass, not a gradient: a soft shadow's edge is a smooth ramp of brightness (a gradient of
    a few grey levels per pixel over its width), not detail, while the ground's grain and an object's
    own edges are.
    """
    g = gray.astype(np.float32)
    return cv2.blur(cv2.absdiff(g, cv2.blur(g, (5, 5))), (3, 3))


def _masked_median(image: np.ndarray, where: np.ndarray, count: int) -> float:
    """Median of ``image``'s values (0-255; higher ones count as above it) where ``where`` is set.

    By histogram (``cv2.calcHist``), several times faster than sorting the values.
    """
    hist = cv2.calcHist([image], [0], where, [256], [0, 256]).ravel()
    return float(np.searchsorted(np.cumsum(hist), (count + 1) // 2))


def cast_shadow(
    bgr: np.ndarray,
    mask: np.ndarray,
    inside: np.ndarray,
    low: float = 0.35,
    high: float = 0.9,
    chroma: float = 0.08,
) -> np.ndarray | None:
    """The pixels of ``mask`` inside a box that are the ground in the object's shadow.

    Parameters
    ----------
    bgr : ndarray
        ``(H, W, 3)`` uint8 crop around the box (the box and a margin of ground).
    mask : ndarray
        ``(H, W)`` bool object mask of the crop.
    inside : ndarray
        ``(H, W)`` bool, True inside the box.
    low, high : float
        Band of a shadow's brightness ratio to the surrounding ground.
    chroma : float
        Largest difference of normalised r, g or b from the ground's.

    Returns
    -------
    ndarray or None
        ``(H, W)`` bool shadow pixels (a subset of ``mask & inside``); None when the crop has too
        little ground outside the box and the mask to measure it.
    """
    near_mask = cv2.dilate(mask.view(np.uint8), np.ones((5, 5), np.uint8)).view(bool)
    ground = ~inside & ~near_mask
    count = int(ground.sum())
    if count < MIN_GROUND_PIXELS:
        return None
    where = ground.view(np.uint8)
    ground_colour = np.array([_masked_median(c, where, count) for c in cv2.split(bgr)], np.float32) + 1.0
    # The tests concern the box only (the detail measure needs the crop around it, and is cut to it).
    rows, cols = np.flatnonzero(inside.any(axis=1)), np.flatnonzero(inside.any(axis=0))
    r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    box = (slice(r0, r1), slice(c0, c1))
    img = bgr[box].astype(np.float32) + 1.0  # no division by zero on black pixels
    channels = [img[..., k] for k in range(3)]  # per channel: numpy reduces a last axis of 3 slowly
    total = channels[0] + channels[1] + channels[2]
    # Brightness ratio of the channel sums: where the chromaticity matches (the test below) every
    # channel's ratio is about the same.
    ratio = total / float(ground_colour.sum())
    ground_chroma = ground_colour / ground_colour.sum()
    chroma_diff = np.abs(channels[0] / total - ground_chroma[0])
    for c, g in zip(channels[1:], ground_chroma[1:], strict=True):
        chroma_diff = np.maximum(chroma_diff, np.abs(c / total - g))
    shadow = np.zeros(mask.shape, bool)
    coloured = mask[box] & (ratio >= low) & (ratio <= high) & (chroma_diff <= chroma)
    if not coloured.any():
        return shadow
    texture = _texture(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))
    ground_texture = _masked_median(texture, where, count)  # the ground's texture is far below 255
    texture_limit = TEXTURE_FACTOR * ground_texture * np.maximum(ratio, 0.3) + TEXTURE_SLACK
    smooth = (coloured & (texture[box] <= texture_limit)).view(np.uint8)
    # The detail measure sees a crisp shadow's own edge up to 3 px away (5x5 mean, 3x3 average):
    # shadow-coloured pixels that close to smooth shadow are shadow too.
    shadow[box] = coloured & cv2.dilate(smooth, np.ones((7, 7), np.uint8)).view(bool)
    return shadow


def _without_specks(kept: np.ndarray, shadow: np.ndarray) -> np.ndarray:
    """``kept`` opened (3x3) and without shadow specks: small parts (under :data:`MIN_PART` of the
    largest) whose surroundings are mostly shadow.

    Where the shadow is cut, specks of it that just missed a test are left; one far from the object
    would hold the box open. Small parts of the object itself (a hand, a wheel) border the object or
    the ground, and stay.
    """
    opened = cv2.morphologyEx(kept.view(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(opened, connectivity=8)
    out = opened.view(bool)
    if n <= 2:
        return out
    areas = stats[1:, cv2.CC_STAT_AREA]
    grown = np.ones((3, 3), np.uint8)
    for k in np.flatnonzero(areas < MIN_PART * areas.max()) + 1:
        x, y, w, h = stats[k, :4]
        y1, x1 = max(y - 2, 0), max(x - 2, 0)
        part = labels[y1 : y + h + 2, x1 : x + w + 2] == k
        border = cv2.dilate(part.view(np.uint8), grown).view(bool) & ~part
        if shadow[y1 : y + h + 2, x1 : x + w + 2][border].mean() >= 0.5:
            out[y1 : y + h + 2, x1 : x + w + 2][part] = False
    return out


def shadow_free_box(
    mask: np.ndarray,
    bgr: np.ndarray,
    box: Box,
    low: float = 0.35,
    high: float = 0.9,
    chroma: float = 0.08,
) -> tuple[int, int, int, int] | None:
    """The box around what is left of ``mask`` inside ``box`` once its cast shadow is cut.

    Parameters
    ----------
    mask : ndarray
        ``(H, W)`` uint8 reported mask (nonzero = object), at the size of ``bgr``.
    bgr : ndarray
        ``(H, W, 3)`` uint8 frame.
    box : (x1, y1, x2, y2)
        A reported box in frame pixels.
    low, high, chroma : float
        As in :func:`cast_shadow`.

    Returns
    -------
    (x1, y1, x2, y2) or None
        Inside ``box``, in frame pixels; None when no shadow is cut (none found, too little ground
        around the box to measure it, or too little of the mask would be left).
    """
    h, w = mask.shape[:2]
    x1, y1, x2, y2 = pixel_box(box, w, h)
    if x2 - x1 < 2 or y2 - y1 < 2:
        return None
    pad = max(3, (max(x2 - x1, y2 - y1) + 1) // 2)
    cx1, cy1, cx2, cy2 = max(x1 - pad, 0), max(y1 - pad, 0), min(x2 + pad, w), min(y2 + pad, h)
    crop, object_mask = bgr[cy1:cy2, cx1:cx2], mask[cy1:cy2, cx1:cx2]
    scale = min(1.0, CROP_SIDE / max(cx2 - cx1, cy2 - cy1))
    if scale < 1.0:
        size = (max(3, round((cx2 - cx1) * scale)), max(3, round((cy2 - cy1) * scale)))
        crop = cv2.resize(crop, size, interpolation=cv2.INTER_LINEAR)
        object_mask = cv2.resize(object_mask, size, interpolation=cv2.INTER_NEAREST)
    object_mask = object_mask > 0
    ch, cw = object_mask.shape
    if ch < 3 or cw < 3:
        return None
    sx, sy = cw / (cx2 - cx1), ch / (cy2 - cy1)
    inside = np.zeros((ch, cw), bool)
    inside[
        int((y1 - cy1) * sy) : int(np.ceil((y2 - cy1) * sy)),
        int((x1 - cx1) * sx) : int(np.ceil((x2 - cx1) * sx)),
    ] = True
    in_box = object_mask & inside
    if not in_box.any():
        return None
    shadow = cast_shadow(crop, object_mask, inside, low, high, chroma)
    if shadow is None or not shadow.any():
        return None
    kept = _without_specks(in_box & ~shadow, shadow)
    kept_pixels = int(kept.sum())
    if kept_pixels == 0 or kept_pixels < MIN_KEPT * int(in_box.sum()):
        return None
    ys, xs = np.nonzero(kept)
    return (
        max(cx1 + int(np.floor(xs.min() / sx)), x1),
        max(cy1 + int(np.floor(ys.min() / sy)), y1),
        min(cx1 + int(np.ceil((xs.max() + 1) / sx)), x2),
        min(cy1 + int(np.ceil((ys.max() + 1) / sy)), y2),
    )


class TrackShadowCuts:
    """Each track's shadow cut measured every ``every`` frames and carried between, as insets.

    A cast shadow keeps its place beside its object from frame to frame (the sun does not move), so
    between measurements a track's box is cut by the same fractions of its width and height as when
    it was last measured; tracks take turns (by id), so a frame measures about ``1/every`` of them.
    Boxes without a track id are measured every frame.

    Parameters
    ----------
    every : int
        Frames between two measurements of a track (1 = every frame).
    """

    def __init__(self, every: int = 2) -> None:
        self.every = max(1, int(every))
        self._insets: dict[int, tuple[int, Insets | None]] = {}

    def free_boxes(
        self,
        mask: np.ndarray,
        bgr: np.ndarray,
        boxes: Sequence[Box],
        track_ids: Sequence[int | None],
        frame_index: int,
        low: float = 0.35,
        high: float = 0.9,
        chroma: float = 0.08,
    ) -> list[Box | None]:
        """The shadow-free box of each box (:func:`shadow_free_box`, or the track's last insets)."""
        out: list[Box | None] = []
        for box, track_id in zip(boxes, track_ids, strict=True):
            last = self._insets.get(track_id) if track_id is not None else None
            due = last is None or frame_index - last[0] >= self.every
            if track_id is not None and not due and (frame_index + track_id) % self.every:
                out.append(_apply_insets(box, last[1]))
                continue
            free = shadow_free_box(mask, bgr, box, low, high, chroma)
            if track_id is not None:
                self._insets[track_id] = (frame_index, _insets(box, free))
            out.append(free)
        stale = [k for k, (f, _) in self._insets.items() if frame_index - f > 2 * self.every]
        for k in stale:
            del self._insets[k]
        return out


def _insets(box: Box, free: Box | None) -> Insets | None:
    """How much of ``box``'s width (height) ``free`` leaves out on each side."""
    if free is None:
        return None
    w, h = max(box[2] - box[0], 1e-6), max(box[3] - box[1], 1e-6)
    return ((free[0] - box[0]) / w, (free[1] - box[1]) / h, (box[2] - free[2]) / w, (box[3] - free[3]) / h)


def _apply_insets(box: Box, insets: Insets | None) -> Box | None:
    """``box`` cut by ``insets`` (None stays None: nothing to cut)."""
    if insets is None:
        return None
    w, h = box[2] - box[0], box[3] - box[1]
    return (box[0] + insets[0] * w, box[1] + insets[1] * h, box[2] - insets[2] * w, box[3] - insets[3] * h)
