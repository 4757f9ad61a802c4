"""Regions: the thresholded evidence split into objects, and their boxes (thesis 3.7).

Relates to thesis Section 3.7 (clustering: group what remains into objects). The motion mask is split
into connected regions and regions close to each other are merged, as the thesis's radius-adaptive
clustering does for points (:func:`extract_regions`); each region's box is then shrunk to the
colour-refined mask inside it (:func:`tighten_region`) and towards its confidently moving core
(:func:`core_region`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from ..results import Detection


def label_type(shape: tuple[int, ...]) -> int:
    """OpenCV label type for the components of a mask of ``shape``: 16-bit where the count fits.

    ``connectedComponentsWithStats`` takes about half the time with 16-bit labels (its statistics
    pass dominates and is cheaper); an ``(H, W)`` mask has at most ``ceil(H/2) * ceil(W/2)``
    8-connected components (isolated pixels on every other row and column).
    """
    h, w = shape[:2]
    return cv2.CV_16U if ((h + 1) // 2) * ((w + 1) // 2) < 65535 else cv2.CV_32S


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
    count, blob_labels, stats, _ = cv2.connectedComponentsWithStats(
        mask_u8, connectivity=8, ltype=label_type(mask.shape)
    )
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


def fit_boxes_to_mask(
    detections: list[Detection],
    mask: np.ndarray,
    min_pixels: int = 4,
    split: bool = False,
    close_px: int = 0,
    min_fraction: float = 0.0,
    residual: np.ndarray | None = None,
    motion_px: float = 1.0,
    motion_fraction: float = 0.3,
    rim_weight: float = 0.0,
) -> list[Detection]:
    """Each box made the bounding box of ``mask``'s pixels inside it; with ``split``, one box per part.

    The reported mask is decided after the boxes (a second colour model, per-box levels) and is tighter
    than the evidence they come from: it leaves out the flow's halo and the smeared rim.

    Parameters
    ----------
    detections : list of Detection
        Boxes in ``mask`` pixels.
    mask : ndarray
        ``(H, W)`` uint8, nonzero = object.
    min_pixels : int
        A box with fewer mask pixels inside is kept as it is; with ``split`` also the smallest part
        split off.
    split : bool
        Every 8-connected part of the mask inside a box (after a closing of ``close_px``) with at least
        ``min_fraction`` of the largest part's area and ``min_pixels`` pixels becomes its own box; the
        largest keeps the detection's ``track_id``, the others get none. Parts below that stay in the
        largest part's box.
    close_px : int
        Closing (square, px) before the parts are found: a part's pieces a few px apart stay together.
    min_fraction : float
    residual : ndarray, optional
        ``(h, w, 2)`` residual flow (the motion the camera does not explain) at a working size that
        divides ``mask``'s. Given, a part is split off only when its own motion differs from the
        largest part's by more than ``motion_px`` working px and ``motion_fraction`` of the larger of
        the two motions: parts of one object (a paraglider and its wing, a rider and the bike's
        wheels) move together; neighbours that a group or the tracker merged rarely do.
    motion_px, motion_fraction : float
    rim_weight : float
        Without ``split``, each side of the mask's bounding box is moved back towards the detection's
        box by at most this fraction of the mask box's own width (height): where the mask under-covers
        the object (a weak or new track) the box keeps a little of its extent, while a halo many times
        the object's size (small objects under a moving camera) is still cut off.

    Returns
    -------
    list of Detection
    """
    h, w = mask.shape[:2]
    out: list[Detection] = []
    for d in detections:
        x1, y1, x2, y2 = d.pixel_box(w, h)
        if x2 <= x1 or y2 <= y1:
            out.append(d)
            continue
        inside = (mask[y1:y2, x1:x2] > 0).view(np.uint8)
        if int(np.count_nonzero(inside)) < min_pixels:
            out.append(d)
            continue
        if not split:
            rows = np.flatnonzero(inside.any(axis=1))
            cols = np.flatnonzero(inside.any(axis=0))
            fitted = np.array([x1 + cols[0], y1 + rows[0], x1 + cols[-1] + 1, y1 + rows[-1] + 1], float)
            extent = np.tile(fitted[2:] - fitted[:2], 2)
            box = fitted + np.clip(
                np.asarray(d.box, float) - fitted, -rim_weight * extent, rim_weight * extent
            )
            out.append(replace(d, box=tuple(float(v) for v in box)))
            continue
        joined = inside
        if close_px > 1:
            joined = cv2.morphologyEx(inside, cv2.MORPH_CLOSE, np.ones((close_px, close_px), np.uint8))
            joined &= 1  # closing may add pixels only between parts; areas below count the mask's own
        n, labels, stats, _ = cv2.connectedComponentsWithStats(
            joined, connectivity=8, ltype=label_type(joined.shape)
        )
        areas = np.bincount(labels[inside > 0], minlength=n)[1:]  # the mask's own pixels per part
        order = np.argsort(-areas)
        largest = areas[order[0]]
        keep = [i for i in order if areas[i] >= max(min_pixels, min_fraction * largest)]
        if residual is not None and len(keep) > 1:
            motions = [_part_motion(residual, labels, i + 1, x1, y1, mask.shape) for i in keep]
            first = motions[0]
            keep = [keep[0]] + [
                i
                for i, m in zip(keep[1:], motions[1:], strict=True)
                if float(np.hypot(*(m - first)))
                > max(motion_px, motion_fraction * max(float(np.hypot(*m)), float(np.hypot(*first))))
            ]
        small = [i for i in order if i not in keep and areas[i] > 0]
        for rank, i in enumerate(keep):
            px, py, pw, ph = stats[i + 1, :4]
            bx1, by1, bx2, by2 = px, py, px + pw, py + ph
            if rank == 0:
                for j in small:  # small parts stay with the largest
                    qx, qy, qw, qh = stats[j + 1, :4]
                    bx1, by1 = min(bx1, qx), min(by1, qy)
                    bx2, by2 = max(bx2, qx + qw), max(by2, qy + qh)
            box = (float(x1 + bx1), float(y1 + by1), float(x1 + bx2), float(y1 + by2))
            if rank == 0:
                out.append(replace(d, box=box))
            else:
                share = float(areas[i]) / float(areas[keep].sum())
                out.append(
                    replace(
                        d,
                        box=box,
                        track_id=None,
                        points=int(round(d.points * share)),
                        why=d.why + ", split off",
                    )
                )
    return out


def _part_motion(
    residual: np.ndarray, labels: np.ndarray, label: int, x0: int, y0: int, shape: tuple[int, ...]
) -> np.ndarray:
    """Own motion (working px, the residual's negative mean) of part ``label`` of a box's ``labels``
    at (``x0``, ``y0``) in a frame of ``shape``, read from the working-size ``residual``."""
    rh, rw = residual.shape[:2]
    ys, xs = np.nonzero(labels == label)
    step = max(1, len(xs) // 400)  # a few hundred pixels give the mean
    wx = np.clip(((xs[::step] + x0) * rw) // shape[1], 0, rw - 1)
    wy = np.clip(((ys[::step] + y0) * rh) // shape[0], 0, rh - 1)
    return -residual[wy, wx].astype(np.float64).mean(axis=0)
