"""A second detection cue: learned objects of a moving class whose motion against their surroundings is significant.

The motion evidence finds what moves against the camera model. It misses the subject the camera
follows (its image motion is small while the background streams past: the object is what the camera
model explains best) and the boat on textureless water (no texture around it, so no residual to see).
The learned detector sees those objects in the frame, but it also sees every parked car and every
person standing still. This cue keeps the learned boxes of a class that moves (person, vehicle,
animal) whose motion relative to the background around them, accumulated over their track, stands
out from the noise of that background; and where a learned box and a motion box agree it offers the
(usually tighter) learned box for the motion box.

Significance is a signal-to-noise ratio on the track's accumulated relative displacement: a static
object's relative motion is noise with spread ``sigma`` per frame, whose sum over ``n`` frames grows
like ``sigma * sqrt(n)``, while a moving object's grows like ``n``. So
``z = |sum r_i| / (sigma * sqrt(n))`` separates the two more and more as the track gets longer, with
one threshold and no per-frame speed limit. The reference motion is the median flow of a ring
around the box where the ring has texture (it follows parallax: a parked car near the road moves
like the road beside it), else the camera model's prediction at the box (textureless water).

Pure functions over arrays and small records: no I/O, no imports from ``motion/``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

Box = tuple[float, float, float, float]

#: Classes that move by themselves; anything else the detector names is not a second-cue object.
MOVING_LABELS = ("person", "vehicle", "animal")


@dataclass(frozen=True)
class LearnedTrackSample:
    """One frame of a learned object's track, with the image motion measured at its box.

    Attributes
    ----------
    box : (x1, y1, x2, y2)
        The learned box in this frame (frame pixels).
    label : str
        ``person``, ``vehicle``, ``animal`` or ``other`` (:data:`~.learned.COCO_TO_LABEL`).
    score : float
        The detector's score.
    object_motion : (dx, dy)
        Median image motion inside the box, reference frame -> this frame (px), e.g. of the dense flow
        (:func:`box_flow_motion`).
    background_motion : (dx, dy) or None
        Median image motion of the textured pixels in a ring around the box; None where the ring has
        too little texture to measure (water, sky), and then the camera model is the reference.
    noise : float
        Spread (px) of the background's motion about its reference: the robust spread of the ring's
        flow, or of the frame's background residuals when the ring is not measured.
    transform : 3x3 array-like
        The camera model, reference -> this frame (``CameraMotion.transform``).
    """

    box: Box
    label: str
    score: float
    object_motion: tuple[float, float]
    background_motion: tuple[float, float] | None
    noise: float
    transform: Sequence[Sequence[float]]


@dataclass(frozen=True)
class CueSettings:
    """Limits of :func:`learned_motion_cue`.

    Attributes
    ----------
    min_score : float
        Median detector score over the track.
    min_samples : int
        Frames of track before the cue can speak (a first glimpse is not a track).
    window : int
        The last this many samples of the track are used.
    z : float
        Significance of the accumulated relative displacement (see the module docstring).
    noise_floor : float
        Lowest ``noise`` used (px per frame): flow is not more precise than this, even where the
        background measures as perfectly still.
    min_travel : float
        The accumulated relative displacement must also be at least this share of the box's diagonal,
        so a long, very precise track of a slowly drifting parked car does not pass on ``z`` alone.
    agree_iou : float
        A learned box and a motion box with at least this IoU agree: the learned box is offered for
        the motion box (when it lies inside it) instead of being added.
    inside : float
        Share of the learned box that must lie inside the motion box for it to tighten it.
    """

    min_score: float = 0.4
    min_samples: int = 4
    window: int = 15
    z: float = 4.0
    noise_floor: float = 0.25
    min_travel: float = 0.15
    agree_iou: float = 0.3
    inside: float = 0.85


@dataclass(frozen=True)
class CueBox:
    """What the cue says about one learned track.

    Attributes
    ----------
    box : (x1, y1, x2, y2)
        The learned box of the track's last sample.
    label : str
    score : float
        Median detector score over the window.
    track_id : int
        The learned track's key in the input.
    motion_index : int or None
        Index of the motion box this box tightens; None: an object the motion evidence missed.
    significance : float
        ``z`` of the accumulated relative displacement (0 when not computed).
    travel : float
        Accumulated relative displacement over the window (px).
    why : str
        Which evidence found the object, for ``Detection.why``.
    """

    box: Box
    label: str
    score: float
    track_id: int
    motion_index: int | None
    significance: float
    travel: float
    why: str


def camera_displacement(transform, point: tuple[float, float]) -> tuple[float, float]:
    """Image motion of a static point at ``point`` (reference frame) under the camera ``transform``."""
    h = np.asarray(transform, np.float64).reshape(3, 3)
    x, y = point
    px, py, pw = h @ np.array([x, y, 1.0])
    if abs(pw) < 1e-12:
        return 0.0, 0.0
    return float(px / pw - x), float(py / pw - y)


def relative_motion(sample: LearnedTrackSample) -> tuple[float, float]:
    """The object's image motion minus the reference motion: the ring's where measured, else the camera's."""
    if sample.background_motion is not None:
        ref = sample.background_motion
    else:
        x1, y1, x2, y2 = sample.box
        ref = camera_displacement(sample.transform, ((x1 + x2) / 2, (y1 + y2) / 2))
    return sample.object_motion[0] - ref[0], sample.object_motion[1] - ref[1]


def track_significance(
    samples: Sequence[LearnedTrackSample], noise_floor: float = 0.25
) -> tuple[float, float]:
    """``(z, travel)`` of a track's accumulated relative displacement.

    ``travel = |sum r_i|`` (px) and ``z = travel / (sigma * sqrt(n))``, with ``sigma`` the root mean
    square of the samples' ``noise`` (each at least ``noise_floor``).
    """
    n = len(samples)
    if n == 0:
        return 0.0, 0.0
    rel = np.array([relative_motion(s) for s in samples], np.float64)
    travel = float(np.hypot(*rel.sum(axis=0)))
    sigma = math.sqrt(float(np.mean([max(s.noise, noise_floor) ** 2 for s in samples])))
    return travel / (sigma * math.sqrt(n)), travel


def _iou_inside(a: Box, b: Box) -> tuple[float, float]:
    """IoU of ``a`` and ``b``, and the share of ``a`` inside ``b``."""
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    area_a = max((a[2] - a[0]) * (a[3] - a[1]), 1e-9)
    area_b = max((b[2] - b[0]) * (b[3] - b[1]), 1e-9)
    return inter / (area_a + area_b - inter), inter / area_a


def learned_motion_cue(
    tracks: Mapping[int, Sequence[LearnedTrackSample]],
    motion_boxes: Sequence[Box],
    settings: CueSettings | None = None,
) -> list[CueBox]:
    """The learned tracks that are moving objects, as added detections or tighter motion boxes.

    Parameters
    ----------
    tracks : mapping of int to sequence of LearnedTrackSample
        Each learned track's samples, oldest first, the last one in the current frame (tracks not seen
        in the current frame should be left out).
    motion_boxes : sequence of (x1, y1, x2, y2)
        The motion evidence's boxes in the current frame (frame pixels).
    settings : CueSettings, optional

    Returns
    -------
    list of CueBox
        Only tracks of a moving class (:data:`MOVING_LABELS`, the most frequent label over the window)
        with a median score >= ``min_score`` give anything. For each whose last box agrees with a motion box (IoU >= ``agree_iou``) and lies inside it
        (share >= ``inside``), a box with ``motion_index`` set: the learned box may replace that motion
        box (motion and detector agree; the detector's box is tighter). For each other one with at
        least ``min_samples`` samples that no motion box already covers (IoU >= ``agree_iou``), whose
        accumulated relative displacement has ``z >= settings.z`` and ``travel >= min_travel`` times its
        box diagonal, a box with ``motion_index`` None: an object the motion evidence missed. Static
        and short tracks give nothing. Sorted by track id.
    """
    s = settings or CueSettings()
    out: list[CueBox] = []
    for track_id in sorted(tracks):
        samples = list(tracks[track_id])[-s.window :]
        if not samples:
            continue
        last = samples[-1]
        score = float(np.median([x.score for x in samples]))
        labels = [x.label for x in samples]
        label = max(sorted(set(labels)), key=labels.count)
        if label not in MOVING_LABELS or score < s.min_score:
            continue
        best, best_iou = None, 0.0
        for k, mbox in enumerate(motion_boxes):
            iou, inside = _iou_inside(last.box, mbox)
            if iou >= s.agree_iou and inside >= s.inside and iou > best_iou:
                best, best_iou = k, iou
        if best is not None:
            out.append(
                CueBox(
                    last.box,
                    label,
                    score,
                    track_id,
                    best,
                    0.0,
                    0.0,
                    f"{label}: motion, box from the learned detector (IoU {best_iou:.2f} with the motion box)",
                )
            )
            continue
        if any(_iou_inside(last.box, m)[0] >= s.agree_iou for m in motion_boxes):
            continue  # the motion evidence has this object already, in a box the learned one does not tighten
        if len(samples) < s.min_samples:
            continue
        z, travel = track_significance(samples, s.noise_floor)
        x1, y1, x2, y2 = last.box
        if z < s.z or travel < s.min_travel * math.hypot(x2 - x1, y2 - y1):
            continue
        out.append(
            CueBox(
                last.box,
                label,
                score,
                track_id,
                None,
                z,
                travel,
                f"{label}: learned detector (score {score:.2f}) moving against its surroundings "
                f"(z {z:.1f} over {len(samples)} frames, {travel:.0f} px); motion evidence alone too weak",
            )
        )
    return out


def box_flow_motion(
    flow: np.ndarray,
    box: Box,
    ring: float = 0.5,
    texture: np.ndarray | None = None,
    min_ring_pixels: int = 30,
) -> tuple[tuple[float, float], tuple[float, float] | None, float]:
    """Measure a box's image motion and its surroundings' from a dense flow field.

    Parameters
    ----------
    flow : ndarray
        ``(H, W, 2)`` float flow, reference -> current, in the same pixels as ``box``.
    box : (x1, y1, x2, y2)
    ring : float
        Width of the ring around the box, as a share of the box's size on each side.
    texture : ndarray, optional
        ``(H, W)`` bool, where the flow can be trusted (e.g. gradient magnitude above a level); the ring
        only counts those pixels. None: every pixel counts.
    min_ring_pixels : int
        Fewer trusted ring pixels than this: the background motion is not measured (None).

    Returns
    -------
    object_motion : (dx, dy)
        Median flow inside the box.
    background_motion : (dx, dy) or None
        Median flow of the ring's trusted pixels.
    noise : float
        1.4826 x the median absolute deviation of the ring's flow about its median (px; the larger of
        the two components); ``inf`` when the ring is not measured, so that the caller supplies the
        frame's background noise instead.
    """
    h, w = flow.shape[:2]
    x1, y1, x2, y2 = box
    bx1, by1 = max(int(math.floor(x1)), 0), max(int(math.floor(y1)), 0)
    bx2, by2 = min(int(math.ceil(x2)), w), min(int(math.ceil(y2)), h)
    if bx2 <= bx1 or by2 <= by1:
        return (0.0, 0.0), None, math.inf
    inner = flow[by1:by2, bx1:bx2].reshape(-1, 2)
    obj = np.median(inner, axis=0)
    mx, my = (x2 - x1) * ring, (y2 - y1) * ring
    rx1, ry1 = max(int(math.floor(x1 - mx)), 0), max(int(math.floor(y1 - my)), 0)
    rx2, ry2 = min(int(math.ceil(x2 + mx)), w), min(int(math.ceil(y2 + my)), h)
    keep = np.ones((ry2 - ry1, rx2 - rx1), bool)
    keep[by1 - ry1 : by2 - ry1, bx1 - rx1 : bx2 - rx1] = False
    if texture is not None:
        keep &= texture[ry1:ry2, rx1:rx2]
    ring_flow = flow[ry1:ry2, rx1:rx2][keep]
    if len(ring_flow) < min_ring_pixels:
        return (float(obj[0]), float(obj[1])), None, math.inf
    bg = np.median(ring_flow, axis=0)
    mad = np.median(np.abs(ring_flow - bg), axis=0) * 1.4826
    return (float(obj[0]), float(obj[1])), (float(bg[0]), float(bg[1])), float(mad.max())
