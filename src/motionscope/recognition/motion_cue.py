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
import statistics
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..boxes import enclosing_box, iou_and_inside, pixel_box, touches_border
from ..colour_codes import colour_codes
from ..dis import DenseFlow
from ..geometry import homography_displacement

Box = tuple[float, float, float, float]

#: Classes that move by themselves; anything else the detector names is not a second-cue object.
MOVING_LABELS = ("person", "vehicle", "animal")

#: Share of a learned box's width (height) left out at each side where its own motion is read (the middle
#: half of the box each way): a detector's box is the object at its centre and background at its corners,
#: and the box of a thin or followed object is mostly background, whose median motion would move
#: the box with the background and hide the object's own motion.
CORE_INSET = 0.25

#: The camera transform of samples measured on residual flow (the camera already taken out).
IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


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
        Median image motion inside the box, reference frame -> this frame (px): a displacement, so
        minus the median of a flow that maps this frame to the reference (:func:`box_flow_motion`).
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
    temporal_noise : bool
        ``z`` against the frame-to-frame spread of the track's relative motion instead of its ring's
        pixel spread (:func:`track_significance`).
    keep_moved : bool
        A track once seen moving stays an object while the detector keeps it (the ``moved`` tracks
        of :func:`learned_motion_cue`, kept by :class:`LearnedTracks`).
    hand_off : bool
        A learned track on the object of a motion track (IoU >= :data:`SAME_OBJECT_IOU`) takes the
        object over when the motion evidence loses it (:meth:`LearnedTracks.cue`).
    """

    min_score: float = 0.4
    min_samples: int = 4
    window: int = 15
    z: float = 4.0
    noise_floor: float = 0.25
    min_travel: float = 0.15
    agree_iou: float = 0.3
    inside: float = 0.85
    temporal_noise: bool = False
    keep_moved: bool = False
    hand_off: bool = False


#: Two boxes are on the same object at this IoU or more (the PASCAL criterion that ``motionscope eval``
#: scores boxes with).
SAME_OBJECT_IOU = 0.5

#: COCO classes that stand where they are (furniture, appliances, street fixtures): a box of one in a
#: motion box is not something else that moves with its objects (:meth:`LearnedTracks.sole_objects`).
FIXTURES = frozenset(
    [
        *("bed", "sofa", "chair", "diningtable", "toilet", "tvmonitor", "sink", "refrigerator"),
        *("oven", "microwave", "toaster", "bench", "pottedplant"),
        *("traffic light", "fire hydrant", "stop sign", "parking meter"),
    ]
)

#: COCO classes of the sports gear a person stands on: in a motion box that holds people, a box of
#: one is their gear, which moves with them, not something else that moves (uav-wakeboard5: the
#: spray beside the wakeboarder, which FastestDet takes for a surfboard; :meth:`LearnedTracks.sole_objects`).
RIDDEN_GEAR = frozenset(["skis", "snowboard", "surfboard", "skateboard"])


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
    motion : (dx, dy)
        The object's own motion in its last sample (:func:`own_motion`), px per frame.
    """

    box: Box
    label: str
    score: float
    track_id: int
    motion_index: int | None
    significance: float
    travel: float
    why: str
    motion: tuple[float, float] = (0.0, 0.0)


def camera_displacement(transform, point: tuple[float, float]) -> tuple[float, float]:
    """Image motion of a static point at ``point`` (reference frame) under the camera ``transform``."""
    if transform is IDENTITY:
        return 0.0, 0.0
    return homography_displacement(transform, point)


def relative_motion(sample: LearnedTrackSample) -> tuple[float, float]:
    """The object's image motion minus the reference motion: the ring's where measured, else the camera's."""
    if sample.background_motion is not None:
        ref = sample.background_motion
    else:
        x1, y1, x2, y2 = sample.box
        ref = camera_displacement(sample.transform, ((x1 + x2) / 2, (y1 + y2) / 2))
    return sample.object_motion[0] - ref[0], sample.object_motion[1] - ref[1]


def own_motion(samples: Sequence[LearnedTrackSample]) -> tuple[float, float]:
    """A learned track's own motion in its last sample, px per frame: its image motion less its
    surroundings' (:func:`relative_motion`), as :attr:`~motionscope.results.Detection.motion` has it
    for a motion box. Read on the median of the box's core against its ring, it is lower than a
    motion box's for the same object, whose regions are the object alone (DAVIS rhino: 0.8-1.5
    against 1.5-2.3 px a frame for its head's motion box). ``(0, 0)`` without samples."""
    if not samples:
        return 0.0, 0.0
    dx, dy = relative_motion(samples[-1])
    return float(dx), float(dy)


def track_significance(
    samples: Sequence[LearnedTrackSample], noise_floor: float = 0.25, temporal: bool = False
) -> tuple[float, float]:
    """``(z, travel)`` of a track's accumulated relative displacement.

    ``travel = |sum r_i|`` (px) and ``z = travel / (sigma * sqrt(n))``, with ``sigma`` the root mean
    square of the samples' ``noise`` (each at least ``noise_floor``). With ``temporal``, ``sigma`` is
    instead the spread of the ``r_i`` about their mean over the track (per component; at least
    ``noise_floor``): ``z`` is then a t statistic of the mean relative motion. The samples' ``noise``
    is the spread of single ring pixels, far larger than the error of the box's median motion, so on
    a rippled or noisy background (water) it hides a slow but steady object; the frame-to-frame
    spread of the measurement itself does not.
    """
    n = len(samples)
    if n == 0:
        return 0.0, 0.0
    rel = np.array([relative_motion(s) for s in samples], np.float64)
    total = rel.sum(axis=0)
    travel = float(np.hypot(*total))
    if temporal and n > 1:
        spread = math.sqrt(float(((rel - total / n) ** 2).sum()) / (2 * (n - 1)))
        sigma = max(spread, noise_floor)
    else:
        sigma = math.sqrt(float(np.mean([max(s.noise, noise_floor) ** 2 for s in samples])))
    return travel / (sigma * math.sqrt(n)), travel


def learned_motion_cue(
    tracks: Mapping[int, Sequence[LearnedTrackSample]],
    motion_boxes: Sequence[Box],
    settings: CueSettings | None = None,
    moved: Collection[int] = (),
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
    moved : collection of int
        Tracks seen moving in an earlier frame: they need no significant motion now. An object that
        has moved and then walks slowly, pauses or is followed by the camera (the relative motion of
        a bear slowing down in DAVIS bear falls from z 8 to 3-4 while the detector keeps its box) is
        still the object the video is about; the detector's track, which ends when two whole-frame
        runs in a row do not see it, says it is still there.

    Returns
    -------
    list of CueBox
        Only tracks of a moving class (:data:`MOVING_LABELS`, the most frequent label over the window)
        with a median score >= ``min_score`` give anything. For each whose last box agrees with a motion box (IoU >= ``agree_iou``) and lies inside it
        (share >= ``inside``), a box with ``motion_index`` set: the learned box may replace that motion
        box (motion and detector agree; the detector's box is tighter). For each other one with at
        least ``min_samples`` samples that no motion box already covers (IoU >= ``agree_iou``), whose
        accumulated relative displacement has ``z >= settings.z`` and ``travel >= min_travel`` times its
        box diagonal, or that is in ``moved``, a box with ``motion_index`` None: an object the motion
        evidence missed. Static and short tracks give nothing. Sorted by track id.
    """
    s = settings or CueSettings()
    out: list[CueBox] = []
    for track_id in sorted(tracks):
        samples = list(tracks[track_id])[-s.window :]
        if not samples:
            continue
        last = samples[-1]
        score = float(statistics.median([x.score for x in samples]))
        labels = [x.label for x in samples]
        label = max(sorted(set(labels)), key=labels.count)
        if label not in MOVING_LABELS or score < s.min_score:
            continue
        best, best_iou = None, 0.0
        for k, mbox in enumerate(motion_boxes):
            iou, inside = iou_and_inside(last.box, mbox)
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
        if any(iou_and_inside(last.box, m)[0] >= s.agree_iou for m in motion_boxes):
            continue  # the motion evidence has this object already, in a box the learned one does not tighten
        if len(samples) < s.min_samples:
            continue
        z, travel = track_significance(samples, s.noise_floor, s.temporal_noise)
        x1, y1, x2, y2 = last.box
        significant = z >= s.z and travel >= s.min_travel * math.hypot(x2 - x1, y2 - y1)
        if not significant and track_id not in moved:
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
                f"(z {z:.1f} over {len(samples)} frames, {travel:.0f} px); motion evidence alone too weak"
                if significant
                else f"{label}: learned detector (score {score:.2f}), seen moving against its surroundings "
                f"earlier (z {z:.1f} now); the detector still has it",
                own_motion(samples),
            )
        )
    return out


def parts_of_added_objects(
    motion_boxes: Sequence[Box], added_boxes: Sequence[Box], inside: float = 0.85
) -> dict[int, list[int]]:
    """The motion boxes that are parts of an object the cue added: index of the added box -> the
    indices of the motion boxes lying at least ``inside`` of their area in it, largest first.

    The cue adds an object where the motion evidence has no box that agrees with it (IoU >=
    ``agree_iou``), but the evidence may have a box on a part of it: the textured flank of a slow
    rhino inside the rhino's learned box. Reported apart, the part is a second box on one object (the
    thesis merges a cluster lying inside another into one object, 3.7). A motion box is given to
    the added box that holds it best (ties: the first).
    """
    parts: dict[int, list[int]] = {}
    for k, mbox in enumerate(motion_boxes):
        shares = [iou_and_inside(mbox, abox)[1] for abox in added_boxes]
        if shares and max(shares) >= inside:
            parts.setdefault(shares.index(max(shares)), []).append(k)
    area = [max(b[2] - b[0], 0.0) * max(b[3] - b[1], 0.0) for b in motion_boxes]
    return {j: sorted(ks, key=lambda k: -area[k]) for j, ks in parts.items()}


def pieces_beside_objects(
    boxes: Sequence[Box],
    motions: Sequence[tuple[float, float] | None],
    seen: Sequence[bool],
    max_gap: float = 0.5,
    max_motion_difference: float = 0.5,
) -> dict[int, list[int]]:
    """The boxes that are pieces of a seen object beside them, split off by something in front.

    A tree trunk or a post in front of a walking animal cuts its motion region in two (DAVIS rhino:
    the head left of a trunk, the body right of it); the smaller piece is a second box on one object,
    labelled on its own shape (the rhino's head as a person). A box ``j`` is a piece of box ``i`` when
    the learned detector sees an object in ``i`` (``seen``) and none in ``j``; ``j`` is at most half
    ``i``'s area; ``j``'s vertical extent lies within ``i``'s (widened by a tenth of its height at each
    side); the horizontal gap between them is at most ``max_gap`` of ``i``'s height; and both have a
    measured own motion (``motions``, px per frame; None where not measured) that differs by at most
    ``max_motion_difference`` of the larger speed (one pixel at least). Neighbours the detector sees
    as objects of their own (people walking side by side) are never pieces. Returns the index of
    each object that has pieces -> the indices of its pieces; a piece goes to the largest object it
    fits (the thesis merges clusters near each other into one object, 3.7).
    """
    area = [max(b[2] - b[0], 0.0) * max(b[3] - b[1], 0.0) for b in boxes]
    order = sorted(range(len(boxes)), key=lambda i: -area[i])
    pieces: dict[int, list[int]] = {}
    for j, piece in enumerate(boxes):
        if seen[j] or motions[j] is None:
            continue
        for i in order:
            whole = boxes[i]
            height = whole[3] - whole[1]
            if i == j or not seen[i] or motions[i] is None or area[j] > 0.5 * area[i]:
                continue
            if piece[1] < whole[1] - 0.1 * height or piece[3] > whole[3] + 0.1 * height:
                continue
            if max(whole[0], piece[0]) - min(whole[2], piece[2]) > max_gap * height:
                continue
            (ax, ay), (bx, by) = motions[i], motions[j]
            speed = max(math.hypot(ax, ay), math.hypot(bx, by), 1.0)
            if math.hypot(ax - bx, ay - by) > max_motion_difference * speed:
                continue
            pieces.setdefault(i, []).append(j)
            break
    return pieces


def _median_xy(values: np.ndarray) -> np.ndarray:
    """Per-column median of an ``(N, 2)`` array (the upper middle value for even N: np.median's call
    overhead is most of the cost on the few hundred vectors of a box)."""
    cols = np.ascontiguousarray(values.T)
    mid = cols.shape[1] // 2
    return np.partition(cols, mid, axis=1)[:, mid]


def _core_box(box: Box, inset: float, bounds: tuple[int, int, int, int]) -> tuple[int, int, int, int]:
    """``box`` without ``inset`` of its width (height) at each side, in whole pixels inside ``bounds``
    (the box's own pixel box), and never empty: a core past the field's edge is its last column (row)."""
    x1, y1, x2, y2 = box
    bx1, by1, bx2, by2 = bounds
    ix, iy = (x2 - x1) * inset, (y2 - y1) * inset
    cx1, cy1 = min(max(int(x1 + ix), bx1), bx2 - 1), min(max(int(y1 + iy), by1), by2 - 1)
    cx2 = max(min(int(math.ceil(x2 - ix)), bx2), cx1 + 1)
    cy2 = max(min(int(math.ceil(y2 - iy)), by2), cy1 + 1)
    return cx1, cy1, cx2, cy2


def box_flow_motion(
    flow: np.ndarray,
    box: Box,
    ring: float = 0.5,
    texture: np.ndarray | None = None,
    min_ring_pixels: int = 30,
    inner: float = 0.0,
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
    inner : float
        Share of the box's size left out at each side of the object's median (0: the whole box).

    Returns
    -------
    object_motion : (dx, dy)
        Median flow inside the box (its core, with ``inner``).
    background_motion : (dx, dy) or None
        Median flow of the ring's trusted pixels.
    noise : float
        1.4826 x the median absolute deviation of the ring's flow about its median (px; the larger of
        the two components); ``inf`` when the ring is not measured, so that the caller supplies the
        frame's background noise instead.
    """
    h, w = flow.shape[:2]
    x1, y1, x2, y2 = box
    bx1, by1, bx2, by2 = pixel_box(box, w, h)
    if bx2 <= bx1 or by2 <= by1:
        return (0.0, 0.0), None, math.inf
    cx1, cy1, cx2, cy2 = _core_box(box, inner, (bx1, by1, bx2, by2))
    obj = _median_xy(flow[cy1:cy2, cx1:cx2].reshape(-1, 2))
    mx, my = (x2 - x1) * ring, (y2 - y1) * ring
    rx1, ry1, rx2, ry2 = pixel_box((x1 - mx, y1 - my, x2 + mx, y2 + my), w, h)
    keep = np.ones((ry2 - ry1, rx2 - rx1), bool)
    keep[by1 - ry1 : by2 - ry1, bx1 - rx1 : bx2 - rx1] = False
    if texture is not None:
        keep &= texture[ry1:ry2, rx1:rx2]
    ring_flow = flow[ry1:ry2, rx1:rx2][keep]
    if len(ring_flow) < min_ring_pixels:
        return (float(obj[0]), float(obj[1])), None, math.inf
    bg = _median_xy(ring_flow)
    mad = _median_xy(np.abs(ring_flow - bg)) * 1.4826
    return (float(obj[0]), float(obj[1])), (float(bg[0]), float(bg[1])), float(mad.max())


def fine_box_motion(
    current: np.ndarray,
    previous: np.ndarray,
    transform,
    box: Box,
    ring: float = 0.5,
    max_side: int = 128,
    inner: float = 0.2,
    flow=None,
    max_pixels: int = 250,
) -> tuple[tuple[float, float], tuple[float, float], float] | None:
    """A box's motion against its ring, from a flow computed around the box at up to frame resolution.

    The working-size flow of the motion field smooths a box of a few working px into its
    surroundings, so a small object's median flow is its background's and it never moves against
    it. Here the flow is computed on a crop of the box and its ring only, at the frame's own
    resolution (or reduced so the crop's longer side is ``max_side``), between the current frame and
    the previous one warped by the camera model: what is left is the residual motion.

    Parameters
    ----------
    current, previous : ndarray
        ``(H, W)`` uint8 gray frames (frame pixels).
    transform : 3x3 array-like
        Camera model, previous -> current frame (frame pixels; ``CameraMotion.transform``).
    box : (x1, y1, x2, y2)
        The box in the current frame.
    ring : float
        Width of the ring around the box, as a share of the box's size on each side.
    max_side : int
        Longest side of the crop the flow is computed on (px).
    inner : float
        Share of the box's size left out at each side of the object's median (the corners of a box
        are background).
    max_pixels : int
        About this many of the box's flow vectors are used for its median (as :func:`measure_sample`).
    flow : DenseFlow, optional
        Any ``compute(current, reference)`` flow engine; default a new DIS ULTRAFAST
        :class:`~motionscope.dis.DenseFlow` (pass one in: building it costs more than a crop's flow).

    Returns
    -------
    (object_motion, background_motion, noise) or None
        As :func:`box_flow_motion`, in frame px; None when the crop is too small or the ring falls
        outside the frame.
    """
    import cv2

    h, w = current.shape[:2]
    x1, y1, x2, y2 = box
    mx, my = (x2 - x1) * ring, (y2 - y1) * ring
    rx1, ry1 = max(math.floor(x1 - mx), 0), max(math.floor(y1 - my), 0)
    rx2, ry2 = min(math.ceil(x2 + mx), w), min(math.ceil(y2 + my), h)
    if rx2 - rx1 < 16 or ry2 - ry1 < 16:
        return None
    f = min(1.0, max_side / max(rx2 - rx1, ry2 - ry1))
    size = (max(16, int(round((rx2 - rx1) * f))), max(16, int(round((ry2 - ry1) * f))))
    to_crop = np.array([[f, 0.0, -rx1 * f], [0.0, f, -ry1 * f], [0.0, 0.0, 1.0]])
    if f == 1.0:  # the usual case for the small boxes measured here: a view, not a resampling
        cur = np.ascontiguousarray(current[ry1 : ry1 + size[1], rx1 : rx1 + size[0]])
    else:
        cur = cv2.warpPerspective(current, to_crop, size, flags=cv2.INTER_LINEAR)
    prev = cv2.warpPerspective(
        previous,
        to_crop @ np.asarray(transform, np.float64).reshape(3, 3),
        size,
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    field = (flow or DenseFlow("ultrafast")).compute(cur, prev)
    crop_box = ((x1 - rx1) * f, (y1 - ry1) * f, (x2 - rx1) * f, (y2 - ry1) * f)
    # As measure_sample: medians over every k-th pixel, about max_pixels of the box's.
    step = sample_stride((crop_box[2] - crop_box[0]) * (crop_box[3] - crop_box[1]), max_pixels)
    obj, bg, noise = box_flow_motion(
        field[::step, ::step],
        tuple(v / step for v in crop_box),
        ring=ring,
        min_ring_pixels=max(30 // (step * step), 8),
        inner=inner,
    )
    if bg is None:
        return None
    return (obj[0] / f, obj[1] / f), (bg[0] / f, bg[1] / f), noise / f


# -- learned tracks: the detector's boxes followed between its runs -------------------------------------


@dataclass
class LearnedTrack:
    """One learned object followed between detector runs.

    Attributes
    ----------
    track_id : int
    box : (x1, y1, x2, y2)
        The box in the current frame (output pixels): the detector's in a frame it ran, else the last
        one moved by the flow inside it.
    label : str
    score : float
        The detector's score at its last sighting.
    samples : list of LearnedTrackSample
        One per frame, oldest first, at most ``window`` of them.
    missed : int
        Detector runs in a row that did not see it.
    """

    track_id: int
    box: Box
    label: str
    score: float
    samples: list[LearnedTrackSample]
    missed: int = 0


def sample_stride(area: float, max_pixels: int) -> int:
    """Even pixel stride giving a box of ``area`` working px about ``max_pixels`` samples (2 at least)."""
    return 2 * max(1, int(math.sqrt(area / (4 * max_pixels))))


def propagate_box(
    field, box: Box, max_pixels: int = 250, back: np.ndarray | None = None, core: float = CORE_INSET
) -> Box:
    """``box`` (previous frame, output pixels) moved by the median flow of its core to the current frame.

    ``field`` is a :class:`~motionscope.detector.MotionField`; the flow maps the current frame to the
    pre-warped reference, so a point ``c`` of the current frame was at ``prewarp^-1 (c + f)`` and the
    object moved by ``c - prewarp^-1 (c + f)``, with ``f`` the median flow in the box (measured where the
    box was: the object moves little between two frames), over every ``k``-th pixel (``max_pixels``) of
    the box without ``core`` of its width (height) at each side (:data:`CORE_INSET`; 0 = the whole box).
    ``back`` is ``prewarp``'s inverse when the caller has it.
    """
    sx, sy = field.scale
    work = (box[0] / sx, box[1] / sy, box[2] / sx, box[3] / sy)
    h, w = field.flow.shape[:2]
    x1, y1 = max(int(work[0]), 0), max(int(work[1]), 0)
    x2, y2 = min(int(math.ceil(work[2])), w), min(int(math.ceil(work[3])), h)
    if x2 <= x1 or y2 <= y1:
        return box
    x1, y1, x2, y2 = _core_box(work, core, (x1, y1, x2, y2))
    step = sample_stride((x2 - x1) * (y2 - y1), max_pixels)
    f = _median_xy(field.flow[y1:y2:step, x1:x2:step].reshape(-1, 2))
    cx, cy = (work[0] + work[2]) / 2, (work[1] + work[3]) / 2
    if back is None:
        back = np.linalg.inv(np.asarray(field.prewarp, np.float64))
    px, py, pw = back @ np.array([cx + f[0], cy + f[1], 1.0])
    if abs(pw) < 1e-12:
        return box
    dx, dy = (cx - px / pw) * sx, (cy - py / pw) * sy
    return box[0] + dx, box[1] + dy, box[2] + dx, box[3] + dy


#: Longest side (px) of the patch :func:`follow_by_appearance` compares: a larger box's patch is reduced
#: to it, and :class:`LearnedTracks` follows a box of this size or more on the working-size frame.
APPEARANCE_PATCH_PX = 32


def follow_by_appearance(
    previous: np.ndarray,
    current: np.ndarray,
    box: Box,
    predicted: Box,
    level: float = 0.5,
    max_side: int = APPEARANCE_PATCH_PX,
    search: float = 0.5,
) -> Box:
    """``predicted`` (``box`` moved by the flow), or where ``box``'s patch really is when that looks wrong.

    The flow of a small object is mostly its background's, and on a fast pan over water DIS finds
    no true flow at all: a box moved by it can leave its object in one frame (uav-wakeboard5:
    60 px off while the rider moved 9). The patch of ``previous`` under ``box`` is compared, by
    normalised cross-correlation (the thesis's flow measure, 3.5), with ``current`` over a window
    holding the box where it was and where the flow put it, widened by ``search`` of the box's size
    at each side, both reduced by the smallest integer factor that takes the patch's longer side to
    ``max_side`` px or less. Where the patch correlates with the flow's place at ``level`` or more,
    the flow is kept (only that place is compared then: the usual case, and cheap); else the best
    match is taken if it correlates at ``level`` or more; else the flow is kept (nothing looks like
    the patch: the object turned, or left).

    Parameters
    ----------
    previous, current : ndarray
        ``(H, W)`` uint8 gray frames (frame pixels).
    box : (x1, y1, x2, y2)
        The box in ``previous``.
    predicted : (x1, y1, x2, y2)
        The same box moved by the flow, in ``current``.
    level : float
        Correlation (-1..1) at which the patch is taken to be found.
    max_side : int
        Longest side of the patch after reduction, px (bounds the cost).
    search : float
        Margin of the window around both places, as a share of the box's size.

    Returns
    -------
    (x1, y1, x2, y2)
        ``predicted`` or the box moved to the best match.
    """
    import cv2

    h, w = current.shape[:2]
    x1, y1 = int(round(box[0])), int(round(box[1]))
    x2, y2 = int(round(box[2])), int(round(box[3]))
    bw, bh = x2 - x1, y2 - y1
    px, py = int(round(predicted[0])), int(round(predicted[1]))
    if bw < 2 or bh < 2 or x1 < 0 or y1 < 0 or x2 > w or y2 > h:
        return predicted
    # Reduced by an integer factor (OpenCV's area resampling is fast only for those).
    k = max(1, math.ceil(max(bw, bh) / max_side))
    tw, th = bw // k, bh // k
    if tw < 2 or th < 2:
        return predicted

    def reduced(image: np.ndarray, x: int, y: int, cols: int, rows: int) -> np.ndarray:
        region = image[y : y + rows * k, x : x + cols * k]
        return region if k == 1 else cv2.resize(region, (cols, rows), interpolation=cv2.INTER_AREA)

    template = reduced(previous, x1, y1, tw, th)
    t = template.ravel().astype(np.float64)
    n = t.size
    t_sum = float(t.sum())
    t_energy = float(t @ t) - t_sum * t_sum / n
    if t_energy < 1e-6 * n:  # a flat patch: nothing to follow
        return predicted
    # First the flow's place alone (the usual case: the flow is right there), its correlation in
    # NumPy: OpenCV's matchTemplate costs ~18 us even for a single place.
    if 0 <= px and 0 <= py and px + tw * k <= w and py + th * k <= h:
        c = reduced(current, px, py, tw, th).ravel().astype(np.float64)
        c_sum = float(c.sum())
        c_energy = float(c @ c) - c_sum * c_sum / n
        if c_energy > 1e-6 * n and float(t @ c) - t_sum * c_sum / n >= level * math.sqrt(t_energy * c_energy):
            return predicted
    mx, my = max(round(search * bw), 2), max(round(search * bh), 2)
    sx1, sy1 = max(min(px, x1) - mx, 0), max(min(py, y1) - my, 0)
    cols = (min(max(px, x1) + bw + mx, w) - sx1) // k
    rows = (min(max(py, y1) + bh + my, h) - sy1) // k
    if cols <= tw or rows <= th:
        return predicted
    scores = cv2.matchTemplate(reduced(current, sx1, sy1, cols, rows), template, cv2.TM_CCOEFF_NORMED)
    _, best, _, (bx, by) = cv2.minMaxLoc(scores)
    if best < level:
        return predicted
    dx, dy = sx1 + bx * k - predicted[0], sy1 + by * k - predicted[1]
    return predicted[0] + dx, predicted[1] + dy, predicted[2] + dx, predicted[3] + dy


def texture_mask(gray: np.ndarray, level: float) -> np.ndarray:
    """Where a gray image has texture enough for flow to mean something: ``|gx| + |gy| >= level``."""
    import cv2

    gx = cv2.Sobel(gray, cv2.CV_16S, 1, 0, ksize=3)
    gy = cv2.Sobel(gray, cv2.CV_16S, 0, 1, ksize=3)
    return (cv2.convertScaleAbs(gx).astype(np.uint16) + cv2.convertScaleAbs(gy)) >= level


def measure_sample(
    field, texture: np.ndarray, box: Box, label: str, score: float, max_pixels: int = 250
) -> LearnedTrackSample:
    """One :class:`LearnedTrackSample` of ``box`` (output pixels) from a motion field.

    Measured on the field's *residual* flow (what the camera model does not explain), so the camera
    reference of the sample is the identity; the object's motion is read on the box's core
    (:data:`CORE_INSET`); displacements and noise are returned in output pixels.
    ``texture`` is :func:`texture_mask` of the field's gray at half size. The medians are taken on every
    ``k``-th pixel (views, no copies), ``k`` chosen so a box has about ``max_pixels`` of them: a median
    of a thousand flow vectors is as good as one of a hundred thousand.
    """
    sx, sy = field.scale
    work = (box[0] / sx, box[1] / sy, box[2] / sx, box[3] / sy)
    area = max((work[2] - work[0]) * (work[3] - work[1]), 1.0)
    step = sample_stride(area, max_pixels)  # even: texture is at half size
    k = step // 2
    obj, bg, noise = box_flow_motion(
        field.residual[::step, ::step],
        tuple(v / step for v in work),
        texture=texture[::k, ::k],
        min_ring_pixels=max(30 // (k * k), 8),
        inner=CORE_INSET,
    )
    if bg is None:
        noise = field.noise
    mean_scale = (sx + sy) / 2
    # Displacements: the residual flow maps the current frame to the reference, so it is minus them.
    return LearnedTrackSample(
        box=box,
        label=label,
        score=score,
        object_motion=(-obj[0] * sx, -obj[1] * sy),
        background_motion=None if bg is None else (-bg[0] * sx, -bg[1] * sy),
        noise=noise * mean_scale,
        transform=IDENTITY,
    )


#: The cue's settings in the engine: against the frame-to-frame spread (water ripples inflate the ring's
#: pixel spread far beyond the error of a median), and a travel of 4 % of the box diagonal over the
#: window (the DAVIS boat and mallard move 4-6 % relative to the water in 15 frames).
#: Eight samples at least (the spread is estimated from the track itself) and a floor of half a pixel.
#: A window of 25 samples (three whole-frame runs): a steady slow mover's z grows with the square root
#: of its samples, a still object's does not (15 until the third session of 2026-12-24; 20, 25 and 30
#: compared on all three sets at once: see docs/recognition.md; ``--set cue_window``).
ENGINE_CUE = CueSettings(
    window=25,
    temporal_noise=True,
    min_travel=0.04,
    min_samples=8,
    noise_floor=0.5,
    keep_moved=True,
    hand_off=True,
)


#: Histogram bins per colour channel of the colour masks (:func:`colour_object_mask`, :func:`grown_object_mask`).
OBJECT_COLOUR_BINS = 12


def _ring_window(box: Box, width: int, height: int):
    """``box``'s pixel rectangle and the window around it with a ring half the box wide, or None when
    the box is under 8 px a side."""
    x1, y1, x2, y2 = pixel_box(box, width, height)
    bw, bh = x2 - x1, y2 - y1
    if bw < 8 or bh < 8:
        return None
    window = (max(x1 - bw // 2, 0), max(y1 - bh // 2, 0), min(x2 + bw // 2, width), min(y2 + bh // 2, height))
    return (x1, y1, x2, y2), window


def _object_colours(crop: np.ndarray, objects: np.ndarray, background: np.ndarray, bins: int) -> np.ndarray:
    """Flat 0 / 1 table over the ``bins``-cubed colour bins (:func:`~motionscope.colour_codes.colour_codes`):
    1 where a colour is more probable among the ``objects`` pixels of ``crop`` than among the
    ``background`` ones (masks, nonzero = in)."""
    # Every k-th pixel each way: some 40 000 samples describe a colour model.
    k = max(1, int(math.sqrt(crop.shape[0] * crop.shape[1] / 40_000)))
    codes = colour_codes(crop[::k, ::k], bins)
    n_codes = bins**3
    obj = np.bincount(codes[objects[::k, ::k] > 0], minlength=n_codes).astype(np.float64)
    back = np.bincount(codes[background[::k, ::k] > 0], minlength=n_codes).astype(np.float64)
    obj /= max(float(obj.sum()), 1.0)
    back /= max(float(back.sum()), 1.0)
    return (obj > back).astype(np.uint8)


def _colour_pixels(region: np.ndarray, table: np.ndarray, bins: int, close: int) -> np.ndarray:
    """uint8 0 / 1 per pixel of ``region``: its colour's entry in ``table``, closed by ``close`` px.

    A large region is decided on every s-th pixel each way (some 20 000) and scaled back, so its cost
    is bounded. (``cv2.calcBackProject`` would read the table, but returns zeros for 3-D histograms
    in OpenCV 4.14.)
    """
    import cv2

    h, w = region.shape[:2]
    s = max(1, int(math.sqrt(w * h / 20_000)))
    pixels = np.take(table, colour_codes(region[::s, ::s], bins))
    if close > 1:
        pixels = cv2.morphologyEx(pixels, cv2.MORPH_CLOSE, np.ones((close, close), np.uint8))
    if s > 1:
        pixels = cv2.resize(pixels, (w, h), interpolation=cv2.INTER_NEAREST)
    return pixels


def colour_object_mask(bgr: np.ndarray, box: Box, bins: int = OBJECT_COLOUR_BINS) -> np.ndarray | None:
    """The pixels of a cue-found object's box whose colour is the object's rather than its surroundings'.

    A learned box holds the object and some background around it. The object's colour is taken from
    the box's core (the middle half each way, :data:`CORE_INSET`), the background's from a ring around
    the box as wide as half the box; a pixel of the box is the object where its colour is more
    probable under the first (histograms of ``bins`` per channel), and the result is closed (7x7) so
    the object's own dark or bright patches stay in it.

    Parameters
    ----------
    bgr : ndarray
        ``(H, W, 3)`` uint8 frame.
    box : (x1, y1, x2, y2)
        The object's box in ``bgr`` pixels.
    bins : int

    Returns
    -------
    ndarray or None
        ``(h, w)`` bool over the box's pixel rectangle (:func:`~motionscope.boxes.pixel_box`); None for
        a box under 8 px a side or without a ring (the whole frame), where the box stands for the mask.
    """
    found = _ring_window(box, bgr.shape[1], bgr.shape[0])
    if found is None:
        return None
    (x1, y1, x2, y2), (rx1, ry1, rx2, ry2) = found
    crop = bgr[ry1:ry2, rx1:rx2]
    ring = np.ones(crop.shape[:2], bool)
    ring[y1 - ry1 : y2 - ry1, x1 - rx1 : x2 - rx1] = False
    if not ring.any():
        return None
    core = np.zeros(crop.shape[:2], bool)
    cx1, cy1, cx2, cy2 = _core_box(box, CORE_INSET, (x1, y1, x2, y2))
    core[cy1 - ry1 : cy2 - ry1, cx1 - rx1 : cx2 - rx1] = True
    table = _object_colours(crop, core, ring, bins)
    return _colour_pixels(bgr[y1:y2, x1:x2], table, bins, close=7) > 0


def grown_object_mask(
    bgr: np.ndarray, mask: np.ndarray, box: Box, bins: int = OBJECT_COLOUR_BINS
) -> np.ndarray | None:
    """``mask`` inside a grown box, with the box's pixels of the object's colour joined to it.

    A box grown to the learned detector's box of the object (:func:`~.learned.learned_extent`) holds
    parts of the object that the motion mask missed. The object's colour is taken from the mask's
    pixels inside the box, the background's from a ring half the box wide around it (less the mask);
    a pixel of the box that has the object's colour (opened 3x3) is added where it is connected to
    the mask: a patch of the same colour elsewhere in the box, apart from the object, is not the object.
    Decided on every s-th pixel each way (some 8 000 in the box) and scaled back: the added part's
    edge is as coarse as s, the mask's own pixels stay as they are.

    Parameters
    ----------
    bgr : ndarray
        ``(H, W, 3)`` uint8 frame.
    mask : ndarray
        ``(H, W)`` uint8 reported mask (nonzero = object), the size of ``bgr``.
    box : (x1, y1, x2, y2)
        The grown box in ``bgr`` pixels.
    bins : int

    Returns
    -------
    ndarray or None
        ``(h, w)`` bool over the box's pixel rectangle; None for a box under 8 px a side, with under
        20 mask pixels or without a ring (nothing to learn the colours from).
    """
    import cv2

    found = _ring_window(box, bgr.shape[1], bgr.shape[0])
    if found is None:
        return None
    (x1, y1, x2, y2), (rx1, ry1, rx2, ry2) = found
    bw, bh = x2 - x1, y2 - y1
    s = max(1, int(round(math.sqrt(bw * bh / 8_000))))
    # Every s-th pixel each way from the box's corner (so that the box's samples tile it exactly).
    ox, oy = (x1 - rx1) % s, (y1 - ry1) % s
    crop = np.ascontiguousarray(bgr[ry1 + oy : ry2 : s, rx1 + ox : rx2 : s])
    in_mask = mask[ry1 + oy : ry2 : s, rx1 + ox : rx2 : s] > 0
    bx1, by1 = (x1 - rx1) // s, (y1 - ry1) // s
    bx2, by2 = bx1 + (bw + s - 1) // s, by1 + (bh + s - 1) // s
    in_box = np.zeros(in_mask.shape, bool)
    in_box[by1:by2, bx1:bx2] = True
    objects = in_mask & in_box
    background = ~in_mask & ~in_box
    if np.count_nonzero(objects) * s * s < 20 or not background.any():
        return None
    table = _object_colours(crop, objects, background, bins)
    colour = _colour_pixels(crop[by1:by2, bx1:bx2], table, bins, close=0)
    colour = cv2.morphologyEx(colour, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)) > 0
    inside = in_mask[by1:by2, bx1:bx2]
    joined = (colour | inside).view(np.uint8)
    count, labels = cv2.connectedComponents(joined, connectivity=8)
    keep = np.zeros(count, np.uint8)
    keep[labels[inside]] = 1
    keep[0] = 0
    added = np.take(keep, labels) & colour.view(np.uint8)
    if s > 1:  # back to every pixel of the box: sample (i, j) stands for the s x s pixels from (i*s, j*s)
        added = cv2.resize(added, (added.shape[1] * s, added.shape[0] * s), interpolation=cv2.INTER_NEAREST)
        added = added[:bh, :bw]
    return (added > 0) | (mask[y1:y2, x1:x2] > 0)


def aboard(person: Box, vehicle: Box) -> bool:
    """Whether a person's box stands on a vehicle's: its foot at the vehicle box's top edge, within
    the person's own height of it, and its centre over the vehicle (a boat's crew on deck, above the
    hull FastestDet boxes)."""
    height = person[3] - person[1]
    centre = (person[0] + person[2]) / 2
    return vehicle[0] <= centre <= vehicle[2] and vehicle[1] - height <= person[3] <= vehicle[1] + height


def people_aboard(found: Sequence[CueBox]) -> list[CueBox]:
    """``found`` with each added person standing on exactly one added vehicle (:func:`aboard`) merged
    into it: the vehicle's box grown to hold the person, the person left out.

    People ride vehicles and stand on their decks, and move with them: one object, as DAVIS labels a
    boat with its crew (DAVIS boat: the fishermen on deck were false boxes of their own, and the
    hull's box missed the deck the ground truth holds: 32 -> 45 of 73 frames found, 42 -> 13 false
    boxes).
    """
    added = [c for c in found if c.motion_index is None]
    vehicles = [c for c in added if c.label == "vehicle"]
    if not vehicles:
        return list(found)
    grown = {id(v): v for v in vehicles}
    merged: set[int] = set()
    for person in (c for c in added if c.label == "person"):
        hosts = [v for v in vehicles if aboard(person.box, v.box)]
        if len(hosts) == 1:
            host = grown[id(hosts[0])]
            grown[id(hosts[0])] = replace(host, box=enclosing_box([host.box, person.box]))
            merged.add(id(person))
    return [grown.get(id(c), c) for c in found if id(c) not in merged]


def riders_as_one(objects: Sequence[LearnedTrack]) -> list[LearnedTrack]:
    """``objects`` with each person that overlaps exactly one vehicle or animal among them merged with it.

    A rider and his mount move as one and are one object to the motion evidence (and to DAVIS's
    ground truth): a cyclist seen from above is a person box and a bicycle box, each about half of
    him (uav-bike1). The merged object is the better-scored of the two (its track, label and score)
    with the two boxes' enclosing box.
    """
    out = list(objects)
    for person in [o for o in objects if o.label == "person"]:
        mounts = [
            o for o in out if o.label in ("vehicle", "animal") and iou_and_inside(person.box, o.box)[0] > 0.0
        ]
        if len(mounts) != 1 or not any(o is person for o in out):
            continue  # one mount only, and the person not merged already
        mount = mounts[0]
        best, other = (person, mount) if person.score >= mount.score else (mount, person)
        merged = replace(best, box=enclosing_box([person.box, mount.box]))
        out = [merged if o is best else o for o in out if o is not other]
    return out


def _gap(a: Box, b: Box) -> float:
    """How far apart two boxes are (the larger of the horizontal and vertical gaps; 0 where they
    touch or overlap)."""
    return max(max(a[0], b[0]) - min(a[2], b[2]), max(a[1], b[1]) - min(a[3], b[3]), 0.0)


def _shortest_side(a: Box, b: Box) -> float:
    """The shortest side of two boxes."""
    return min(a[2] - a[0], a[3] - a[1], b[2] - b[0], b[3] - b[1])


def _apart_objects(objects, box: Box, share: float = 0.25) -> bool:
    """Whether two or more learned objects lie apart in the motion ``box``, each a large part of it:
    each at least ``share`` of the motion box's area, and any two a gap of at least ``share`` of the
    shortest side of the two apart. One of them agreeing with the motion box (IoU >= ``agree_iou``)
    then does not make the box its own (:meth:`LearnedTracks.sole_objects`): two children jumping on
    a bed in one motion box (gaps of 0.38-0.68 of the narrower child's width); not a woman and the
    stroller she pushes, which FastestDet calls a person too (DAVIS stroller: 3 px apart), nor a
    bicycle it sees as two small vehicle boxes in its rider's motion box."""
    if len(objects) < 2:
        return False
    area = max((box[2] - box[0]) * (box[3] - box[1]), 1e-9)
    boxes = [o.box for o in objects]
    if any((b[2] - b[0]) * (b[3] - b[1]) < share * area for b in boxes):
        return False
    return all(
        _gap(a, b) >= share * _shortest_side(a, b) for i, a in enumerate(boxes) for b in boxes[i + 1 :]
    )


def side_by_side(boxes: Sequence[Box]) -> bool:
    """Whether ``boxes`` form one cluster of neighbours: each reachable from the others through boxes
    at most the shortest side of the two apart (people walking together are within a body's width
    of each other; objects far apart in one large motion box are not a group moving as one)."""
    if len(boxes) < 2:
        return True
    reached, frontier = {0}, [0]
    while frontier:
        a = boxes[frontier.pop()]
        for j, b in enumerate(boxes):
            if j in reached:
                continue
            if _gap(a, b) <= _shortest_side(a, b):
                reached.add(j)
                frontier.append(j)
    return len(reached) == len(boxes)


class LearnedTracks:
    """The learned detector's boxes of moving classes, kept as tracks between its runs (second cue).

    :meth:`observe` takes the boxes of a detector run on the whole frame: each is matched to the
    track whose current box overlaps it most (IoU >= ``match_iou``, same label), the others start
    tracks; a track no run has seen ``max_missed`` times in a row is dropped. :meth:`advance` is called
    on every frame with the detector's motion field: tracks the run did not just place are moved by
    their own flow (:func:`propagate_box`; by their look where the flow loses them,
    :func:`follow_by_appearance`), and every track gets this frame's
    :class:`LearnedTrackSample` (:func:`measure_sample`). :meth:`cue` is :func:`learned_motion_cue`
    over the tracks seen this frame.

    Parameters
    ----------
    settings : CueSettings, optional
        Default :data:`ENGINE_CUE`.
    match_iou : float
    max_missed : int
    first_id : int
        Track ids start here, so they do not clash with the motion tracker's.
    texture_level : float
        Gradient (``|gx| + |gy|``, gray levels) above which a ring pixel's flow is trusted.
    min_score : float, optional
        Boxes scored lower do not start or continue a track; default ``settings.min_score``, the
        median score the cue needs (0.3 instead, the detector's threshold, gave the same scores on
        all three data sets and cost 0.1 ms a frame more at 854x480).
    max_tracks : int
        Boxes kept per run, best first (bounds the per-frame cost).
    covered : float
        Share of an added box inside a motion box above which it is that object's part (not added).
    border : float
        Margin (share of the frame's size) an added box must keep from the frame's border.
    fine_work_px : float
        A box whose longer side is at most this many working px is measured on its own crop's flow
        (:func:`fine_box_motion`): two of the working flow's 8 px patches, below which the flow
        smooths the object into its surroundings; 0 = never. (Measuring every box the crop sees 1.5x
        finer than the working flow found more, moving-camera-boxes recall 0.230 against 0.211, but
        the learned stage cost 0.74x DIS at 854x480; with 16, 0.39x, against 0.30x without it; both
        measured before ``fine_scale`` existed, when the crops' flow ran at full resolution.)
    fine_max_side : int
        Longest side of that crop (px): the crop of a larger box is reduced to it.
    fine_scale : int
        Finest DIS pyramid level of the crop's flow: 1 = half the frame's resolution. (0, full
        resolution: moving-camera-boxes recall 0.218 and 228 false boxes on DAVIS train; 1: 0.216 and
        194, for a quarter of the flow's cost; 2, the ultrafast preset's: 0.179, what the working flow
        finds alone.)
    appearance_level : float
        Between runs a track's box is moved by the flow inside it and, where its patch of the last
        frame correlates less than this with the place the flow moved it to, to the place it
        correlates best with, if that is at least this (:func:`follow_by_appearance`); 0 = the flow
        alone. (0.4 and 0.6 found the same on all three data sets; 0.8 lost 7 boxes on DAVIS train.)
    groups : bool
        A motion box holding several learned objects of one class and nothing else the detector
        sees holds those objects (:meth:`sole_objects`).
    crop_tracks : bool
        A crop look's box of a moving class that overlaps no track starts one (:meth:`sighted`).
    """

    def __init__(
        self,
        settings: CueSettings | None = None,
        match_iou: float = 0.3,
        max_missed: int = 2,
        first_id: int = 1_000_000,
        texture_level: float = 24.0,
        min_score: float | None = None,
        max_tracks: int = 4,
        covered: float = 0.5,
        border: float = 0.01,
        fine_work_px: float = 16.0,
        fine_max_side: int = 128,
        fine_scale: int = 1,
        appearance_level: float = 0.5,
        groups: bool = True,
        crop_tracks: bool = True,
    ) -> None:
        self.groups = groups
        self.crop_tracks = crop_tracks
        self.fine_work_px = fine_work_px
        self.appearance_level = appearance_level
        self.fine_max_side = fine_max_side
        self.fine_scale = fine_scale
        self._crop_flow = DenseFlow("ultrafast", finest_scale=fine_scale)
        self.covered = covered
        self.border = border
        self.max_tracks = max_tracks
        self.settings = settings or ENGINE_CUE
        self.min_score = self.settings.min_score if min_score is None else min_score
        self.match_iou = match_iou
        self.max_missed = max(int(max_missed), 1)
        self.first_id = first_id
        self.texture_level = texture_level
        self.reset()

    def reset(self) -> None:
        """Forget every track (between sources)."""
        self.tracks: dict[int, LearnedTrack] = {}
        self._next_id = self.first_id
        self._placed: set[int] = set()
        self._moved: set[int] = set()
        self._motion_objects: dict[int, int] = {}
        # Boxes of the last whole-frame run of classes that do not move by themselves (a paraglider's
        # canopy, a kite, a surfboard), moved with the flow like the tracks: see sole_objects.
        self._other_objects: list[tuple[Box, str]] = []  # (box, COCO name)
        self._others_placed = False
        self._frame_size: tuple[float, float] | None = None
        self._fixed: np.ndarray | None = None
        self._fixed_scale = (1.0, 1.0)
        self._previous_gray: np.ndarray | None = None
        self._previous_work_gray: np.ndarray | None = None

    def observe(self, learned) -> None:
        """Match a whole-frame run's boxes (objects with ``box``, ``label``, ``score``) to the tracks.

        The best-scored ``max_tracks`` boxes of moving classes are matched (and the unmatched ones start
        tracks); a matched box mostly inside a lower-scored one of its class that overlaps the track
        more gives way to it (:meth:`_whole_object`).
        """
        others = [b for b in learned if b.label not in MOVING_LABELS and b.score >= self.min_score]
        others = sorted(others, key=lambda b: -b.score)[: self.max_tracks]
        self._other_objects = [(tuple(b.box), getattr(b, "coco_name", "")) for b in others]
        self._others_placed = True
        moving = [b for b in learned if b.label in MOVING_LABELS and b.score >= self.min_score]
        moving = sorted(moving, key=lambda b: -b.score)
        # The best-scored max_tracks continue and start tracks; the others may be a matched box's whole.
        rest, moving = moving[self.max_tracks :], moving[: self.max_tracks]
        pairs = sorted(
            (
                (iou_and_inside(t.box, b.box)[0], tid, k)
                for tid, t in self.tracks.items()
                for k, b in enumerate(moving)
                if t.label == b.label
            ),
            reverse=True,
        )
        used_tracks: set[int] = set()
        used_boxes: set[int] = set()
        for iou, tid, k in pairs:
            if iou < self.match_iou:
                break
            if tid in used_tracks or k in used_boxes:
                continue
            used_tracks.add(tid)
            used_boxes.add(k)
            track = self.tracks[tid]
            box = self._whole_object(track.box, tuple(moving[k].box), moving[k].label, iou, rest)
            track.box, track.score, track.missed = box, moving[k].score, 0
        for tid in list(self.tracks):
            if tid not in used_tracks:
                self.tracks[tid].missed += 1
                if self.tracks[tid].missed >= self.max_missed:
                    del self.tracks[tid]
                    self._moved.discard(tid)
        for k, b in enumerate(moving):
            if k not in used_boxes:
                self.tracks[self._next_id] = LearnedTrack(self._next_id, tuple(b.box), b.label, b.score, [])
                used_tracks.add(self._next_id)
                self._next_id += 1
        self._placed = used_tracks

    def _whole_object(self, previous: Box, matched: Box, label: str, matched_iou: float, others) -> Box:
        """The box a track takes from a run: ``matched`` (IoU ``matched_iou`` with its ``previous``
        box), or a box among ``others`` (the run's boxes below the best ``max_tracks``) of its label
        that holds ``matched`` mostly (``covered``, the part level) and overlaps ``previous`` more:
        the whole object, which the detector scored lower than a part of it (otb-skating1, frame 57:
        the skater's upper body at 0.75, his whole body at 0.45 and sixth of the run)."""
        best, best_iou = matched, matched_iou
        for b in others:
            if b.label != label or iou_and_inside(matched, b.box)[1] < self.covered:
                continue
            iou = iou_and_inside(previous, b.box)[0]
            if iou > best_iou:
                best, best_iou = tuple(b.box), iou
        return best

    def sighted(self, learned) -> None:
        """Place the tracks a look at crops of the frame has seen (the recogniser's crop looks).

        Each track takes the box of its label that overlaps it most (IoU >= ``match_iou``) among
        ``learned`` (objects with ``box``, ``label``, ``score``, in frame pixels), and counts as seen
        for :meth:`observe`'s missed runs: between whole-frame runs the box is only moved by the flow,
        which drifts off a small or fast object (a wakeboarder's box moves with the water), and a
        whole-frame run misses small objects that the crop, at several times the scale, sees. The
        track's score stays the whole-frame runs': a crop scores the same object higher, and the
        cue compares scores across tracks. Tracks the look did not see are left as they are. Two
        tracks may take one box (duplicates of one object; the added boxes' overlap rule in
        :meth:`cue` keeps one): pairing one box to one track, as :meth:`observe` does, found 374
        targets on moving-camera-boxes against 380.

        With ``crop_tracks``, a box of a moving class that overlaps no track at all starts one (with
        the crop's score): an object too small for the whole-frame run, which the crop sees (a
        gull in the sky, dtb-gull2: 1 -> 16 of 73 frames found). A box overlapping a track of
        another class is that track's object or its part (a person on a boat).
        """
        moving = [b for b in learned if b.label in MOVING_LABELS and b.score >= self.min_score]
        for track in self.tracks.values():
            best, best_iou = None, self.match_iou
            for b in moving:
                if b.label != track.label:
                    continue
                iou = iou_and_inside(track.box, b.box)[0]
                if iou >= best_iou:
                    best, best_iou = b, iou
            if best is not None:
                track.box, track.missed = tuple(best.box), 0
        if not self.crop_tracks:
            return
        for b in moving:
            if any(iou_and_inside(t.box, b.box)[0] > 0.0 for t in self.tracks.values()):
                continue  # a track's object, or its part (a person on the boat the track has)
            self.tracks[self._next_id] = LearnedTrack(self._next_id, tuple(b.box), b.label, b.score, [])
            self._next_id += 1

    def advance(
        self,
        field,
        motion_boxes: Sequence[Box] = (),
        gray: np.ndarray | None = None,
        transform=None,
    ) -> None:
        """Move the tracks the last :meth:`observe` did not place to this frame and sample them.

        A track lying mostly (``covered``) inside one of ``motion_boxes`` is moved but not sampled:
        the motion evidence has that object, so the cue would not add it (this keeps the cost down
        where motion and the detector agree, as on most DAVIS frames).

        With the frame's ``gray`` (frame pixels) and the camera ``transform`` from the last frame
        given to :meth:`advance` (frame pixels), a box of at most ``fine_work_px`` working px is
        measured on a flow of its own crop (:func:`fine_box_motion`); the others, and every box
        without ``gray``, on the field's residual (:func:`measure_sample`). Every box is moved by the
        field's flow between detector runs, and with ``gray`` by its look where the flow puts it on
        something else (``appearance_level``, :func:`follow_by_appearance`). (Moving small boxes by their crop's flow as well kept the synthetic car of
        the tests in its box between runs, but lost recall on moving-camera-boxes, 0.224 against
        0.230, and added false boxes on DAVIS train, 241 against 231.)
        """
        fh, fw = field.residual.shape[:2]
        self._frame_size = (fw * field.scale[0], fh * field.scale[1])
        self._fixed, self._fixed_scale = field.fixed, field.scale
        last_gray, self._previous_gray = self._previous_gray, gray
        if gray is None or last_gray is None or last_gray.shape != gray.shape:
            last_gray = None
        previous = last_gray if transform is not None else None  # the fine measurement needs the camera
        last_work, self._previous_work_gray = self._previous_work_gray, field.gray
        if last_work is not None and last_work.shape != field.gray.shape:
            last_work = None
        move_others = not self._others_placed and bool(self._other_objects)
        # The inverse pre-warp, only where something is to be moved.
        back = np.linalg.inv(np.asarray(field.prewarp, np.float64)) if move_others or self.tracks else None
        if move_others:
            self._other_objects = [
                (propagate_box(field, b, back=back), name) for b, name in self._other_objects
            ]
        self._others_placed = False
        if not self.tracks:
            self._placed = set()
            return
        texture = None
        window = self.settings.window
        coarse = min(field.scale)  # frame px per working px
        for tid, track in self.tracks.items():
            # Its longer side in working px (moving a box does not change its size).
            side = max(track.box[2] - track.box[0], track.box[3] - track.box[1]) / coarse
            if tid not in self._placed:
                moved = propagate_box(field, track.box, back=back)
                if self.appearance_level > 0 and last_gray is not None:
                    work = last_work if side >= APPEARANCE_PATCH_PX else None
                    moved = self._follow(track.box, moved, last_gray, gray, field, work)
                track.box = moved
            if self._inside_a_motion_box(track.box, motion_boxes):
                continue
            sample = None
            if previous is not None and side <= self.fine_work_px:
                measured = fine_box_motion(
                    gray, previous, transform, track.box, max_side=self.fine_max_side, flow=self._crop_flow
                )
                if measured is not None:
                    (ox, oy), (bx, by), noise = measured  # flow: minus the displacements
                    sample = LearnedTrackSample(
                        track.box, track.label, track.score, (-ox, -oy), (-bx, -by), noise, transform=IDENTITY
                    )
            if sample is None:
                if texture is None:
                    texture = texture_mask(field.gray[::2, ::2], self.texture_level)
                sample = measure_sample(field, texture, track.box, track.label, track.score)
            track.samples.append(sample)
            del track.samples[:-window]
        self._placed = set()

    def _follow(
        self,
        box: Box,
        moved: Box,
        last_gray: np.ndarray,
        gray: np.ndarray,
        field,
        last_work: np.ndarray | None,
    ) -> Box:
        """:func:`follow_by_appearance` on the frame's gray, or on the last working-size one where
        ``last_work`` is given (:meth:`advance` gives it for a box of at least
        :data:`APPEARANCE_PATCH_PX` working px: the same patch there, found for a fraction of the cost
        of reducing the frame's)."""
        sx, sy = field.scale
        if last_work is None:
            return follow_by_appearance(
                last_gray, gray, box, moved, self.appearance_level, APPEARANCE_PATCH_PX
            )
        work = follow_by_appearance(
            last_work,
            field.gray,
            (box[0] / sx, box[1] / sy, box[2] / sx, box[3] / sy),
            (moved[0] / sx, moved[1] / sy, moved[2] / sx, moved[3] / sy),
            self.appearance_level,
            APPEARANCE_PATCH_PX,
        )
        return work[0] * sx, work[1] * sy, work[2] * sx, work[3] * sy

    def cue(
        self,
        motion_boxes: Sequence[Box],
        tighten: bool = False,
        motion_ids: Sequence[int | None] | None = None,
    ) -> list[CueBox]:
        """:func:`learned_motion_cue` over the current tracks and the motion evidence's boxes.

        Without ``tighten`` only the tracks that could be added are looked at (the agreeing ones,
        ``motion_index`` set, are not needed then).

        With the motion boxes' track ids (``motion_ids``) and ``hand_off`` set, a learned track that
        was on the object of a motion track in the last frame (IoU >= :data:`SAME_OBJECT_IOU`) takes
        it over in a frame where that motion track is not reported and no motion box overlaps the
        learned box: the motion evidence of an object that slows down, or that its surroundings hide
        for a few frames, drops below the report gate, while the detector still sees it (otb-blurbody:
        31 -> 42 of 73 frames found). It stays the object's until the motion track is back, a motion box
        overlaps it, or the learned track ends.

        Of the objects it adds (``motion_index`` None), four kinds are left out: a box lying mostly
        (``covered``) inside a motion box (a part of an object the motion evidence has, as a person
        behind a bus window), a box touching the frame's border (part of it is outside, and there the
        reference frame did not see the scene, so its residual is not measured), a box lying mostly on
        pixels fixed to the image (the field's ``fixed``: a car in a logo), and a box overlapping
        a better-scored added one at all: two learned boxes on one object, or a person on a boat,
        touching and moving with it, are one object (as the thesis merges overlapping clusters,
        3.7; DAVIS boat: 78 false boxes with the rule at IoU 0.3 / half inside, 56 with it at any
        overlap, 8 without the fine measurement, where the person was never seen to move). A person
        standing on an added vehicle without overlapping its box is merged into it
        (:func:`people_aboard`).
        """
        handed = (
            self._hand_offs(motion_boxes, motion_ids)
            if self.settings.hand_off and motion_ids is not None
            else []
        )
        taken = {c.track_id for c in handed}
        if tighten:
            tracks = {tid: t.samples for tid, t in self.tracks.items() if t.samples and tid not in taken}
        else:  # only tracks that could be added: enough samples, not inside a motion box
            tracks = {
                tid: t.samples
                for tid, t in self.tracks.items()
                if len(t.samples) >= self.settings.min_samples
                and tid not in taken
                and not self._inside_a_motion_box(t.box, motion_boxes)
            }
        if not tracks and not handed:
            return []
        out = []
        added: list[Box] = []
        found = handed + learned_motion_cue(
            tracks, motion_boxes, self.settings, self._moved if self.settings.keep_moved else ()
        )
        # Every track the cue would add has moved, whether or not the rules below add it now.
        self._moved.update(c.track_id for c in found if c.motion_index is None)
        for cue in sorted(found, key=lambda c: -c.score):
            if cue.motion_index is None:
                if self._inside_a_motion_box(cue.box, motion_boxes):
                    continue
                if self._touches_border(cue.box) or self._on_fixed_pixels(cue.box):
                    continue
                if any(iou_and_inside(cue.box, b)[1] > 0.0 for b in added):  # any overlap
                    continue
                added.append(cue.box)
            out.append(cue)
        return sorted(people_aboard(out), key=lambda c: c.track_id)

    def sole_objects(self, motion_boxes: Sequence[Box]) -> dict[int, list[LearnedTrack]]:
        """The motion boxes that hold learned objects of one class and nothing else the detector
        sees, by index: each one's objects, best-scored first.

        A motion box takes in what moves with its object: its cast shadow on the road, the wake and
        spray behind a boat or a wakeboarder, a car's smoke (uav-bike1's box is the cyclist and his
        shadow, twice his width). Where a learned track of a moving class, seen by the last run or
        crop look, lies mostly (``covered``) inside a motion box without agreeing with it (IoU under
        ``agree_iou``: the agreeing and the holding boxes are the grown boxes' case), and no other
        learned object of a moving class lies mostly inside that motion box, the learned box is the
        object and the rest of the motion box is not. One only partly inside it is a neighbour the
        box touches, not an object it holds (uav-boat5: a second vehicle box a third inside the
        boat's motion box kept it from being shrunk to the boat; 44 -> 53 of 73 frames found). Two
        tracks on one object (IoU >= :data:`SAME_OBJECT_IOU` with a better-scored one), or of one
        class with one mostly inside the other (a part of it, or it boxed with its surroundings),
        count as one, the best-scored (:meth:`_same_object`), and a person overlapping one vehicle or
        animal is its rider, one object with it (:func:`riders_as_one`). A box of another class
        overlapping the motion box at all means it may hold more than the one object: a paraglider
        and the canopy FastestDet sees as an object of its own (DAVIS paragliding: without the other
        classes' boxes, 20 of its 68 boxes shrank to the pilot); the gear people stand on
        (:data:`RIDDEN_GEAR`) does not.

        With ``groups``, a motion box holding several such objects, all of one class, side by side
        and each on its own as above, holds those objects: people walking together move as one, so
        the motion evidence has one box for the group, and the detector tells them apart
        (uav-group1). So does one holding them apart, each a large part of it
        (:func:`_apart_objects`), though one of them agrees with it, and with only another class's
        box lying mostly in the motion box, outside them and not furniture, counting against them:
        two children jumping on a bed (indoor-video/bedroom), whose motion box the bed overlaps.
        """
        seen = [t for t in self.tracks.values() if t.missed == 0]
        out: dict[int, list[LearnedTrack]] = {}
        for k, box in enumerate(motion_boxes):
            # A learned object only partly in the motion box is a neighbour it touches, not one it holds.
            inside = sorted((t for t in seen if self._mostly_inside(t.box, box)), key=lambda t: -t.score)
            if not inside:
                continue
            objects: list[LearnedTrack] = []
            for track in inside:
                # Another track on the same object (a rider seen as a person twice), on its part (his
                # upper body: mostly inside a better-scored box of its class) or on it with its
                # surroundings (him and his spray) is no other.
                if not any(self._same_object(track, o, inside) for o in objects):
                    objects.append(track)
            objects = riders_as_one(objects)
            if len(objects) > 1 and not self._a_group(objects):
                continue
            apart = _apart_objects(objects, box)
            if self._holds_another_object(box, objects, apart):
                continue
            if apart or all(self._held_alone(o.box, box) for o in objects):
                out[k] = objects
        return out

    def _same_object(self, track: LearnedTrack, better: LearnedTrack, held: Sequence[LearnedTrack]) -> bool:
        """Whether ``track`` is on the object of the better-scored ``better`` (:meth:`sole_objects`):
        the two agree (IoU >= :data:`SAME_OBJECT_IOU`), or they are of one class and one lies mostly
        (``covered``) inside the other: ``track`` a part of ``better`` (uav-bike1: the cyclist's upper
        body inside his box, half the bicycle inside the bicycle's; 38 -> 46 of 73 frames found, DAVIS
        bmx-bumps 38 -> 45), or ``better`` the object and ``track`` the same one boxed with what is
        around it (uav-wakeboard5: the rider at 0.80, inside a box of him and his spray at 0.46), if
        ``track`` holds no other of ``held`` (the learned boxes in the motion box) of its class but
        ``better``'s parts: a box holding two objects side by side is theirs, not one of them (DAVIS
        drift-turn at 12 fps: the car's box holding FastestDet's boxes of its front and back)."""
        if iou_and_inside(track.box, better.box)[0] >= SAME_OBJECT_IOU:
            return True
        if track.label != better.label:
            return False
        if self._mostly_inside(track.box, better.box):
            return True
        if not self._mostly_inside(better.box, track.box):
            return False
        return not any(
            o is not track
            and o is not better
            and o.label == track.label
            and self._mostly_inside(o.box, track.box)
            and not self._mostly_inside(o.box, better.box)
            for o in held
        )

    def _mostly_inside(self, inner: Box, outer: Box) -> bool:
        """Whether ``inner`` lies mostly (``covered``) inside ``outer``: the part level of every
        containment test here (an object's part, a motion box's part, a box of two)."""
        return iou_and_inside(inner, outer)[1] >= self.covered

    def _inside_a_motion_box(self, box: Box, motion_boxes: Sequence[Box]) -> bool:
        """Whether ``box`` lies mostly inside one of ``motion_boxes`` (the motion evidence has it)."""
        return any(self._mostly_inside(box, m) for m in motion_boxes)

    def _holds_another_object(self, box: Box, objects: Sequence[LearnedTrack], apart: bool) -> bool:
        """Whether the motion ``box`` may hold an object of another class besides its learned
        ``objects`` (:meth:`sole_objects`): any learned box of another class that overlaps it (the
        paraglider's canopy); where the objects lie ``apart`` (:func:`_apart_objects`), only one that
        lies mostly (``covered``) inside the motion box, not mostly inside one of them and not of a
        class that stands where it is (:data:`FIXTURES`: the bed two children jump on). Where the
        objects are people, their gear (:data:`RIDDEN_GEAR`) is not another object."""
        riders = all(o.label == "person" for o in objects)
        others = [(b, name) for b, name in self._other_objects if not (riders and name in RIDDEN_GEAR)]
        if not apart:
            return any(iou_and_inside(b, box)[1] > 0.0 for b, _ in others)
        return any(
            name not in FIXTURES
            and self._mostly_inside(b, box)
            and not any(self._mostly_inside(b, o.box) for o in objects)
            for b, name in others
        )

    def _a_group(self, objects: Sequence[LearnedTrack]) -> bool:
        """Whether distinct learned objects are a group (:meth:`sole_objects`): ``groups`` is on, they
        are of one class, side by side (:func:`side_by_side`), and none lies mostly (``covered``)
        inside another (a box inside another is the same object seen twice, or its part)."""
        if not self.groups or len({o.label for o in objects}) > 1:
            return False
        if not side_by_side([o.box for o in objects]):
            return False
        return all(
            not (self._mostly_inside(b.box, a.box) or self._mostly_inside(a.box, b.box))
            for i, a in enumerate(objects)
            for b in objects[i + 1 :]
        )

    def _held_alone(self, learned: Box, motion: Box) -> bool:
        """Whether ``learned`` lies mostly inside ``motion`` without agreeing with it (:meth:`sole_objects`)."""
        iou, inside = iou_and_inside(learned, motion)
        return inside >= self.covered and iou < self.settings.agree_iou

    def _hand_offs(self, motion_boxes: Sequence[Box], motion_ids: Sequence[int | None]) -> list[CueBox]:
        """The learned tracks that take over an object the motion evidence has lost (:meth:`cue`);
        remembers which learned track is on which motion track's object for the next frame."""
        on_object: dict[int, int] = {}
        for tid, track in self.tracks.items():
            for box, motion_id in zip(motion_boxes, motion_ids, strict=True):
                if motion_id is not None and iou_and_inside(track.box, box)[0] >= SAME_OBJECT_IOU:
                    on_object[tid] = motion_id
        reported = {m for m in motion_ids if m is not None}
        handed = []
        for tid, motion_id in self._motion_objects.items():
            track = self.tracks.get(tid)
            if track is None or tid in on_object or motion_id in reported:
                continue
            if any(iou_and_inside(track.box, m)[1] > 0.0 for m in motion_boxes):
                continue  # the motion evidence has (part of) it again
            on_object[tid] = motion_id
            score = (
                float(statistics.median([x.score for x in track.samples])) if track.samples else track.score
            )
            handed.append(
                CueBox(
                    track.box,
                    track.label,
                    score,
                    tid,
                    None,
                    0.0,
                    0.0,
                    f"{track.label}: learned detector (score {score:.2f}) on the object that motion track "
                    f"{motion_id} had until it lost it",
                    own_motion(track.samples),
                )
            )
        self._motion_objects = on_object
        return handed

    def _on_fixed_pixels(self, box: Box) -> bool:
        """Whether ``box`` lies mostly on pixels fixed to the image (``MotionField.fixed``): an object
        the detector sees in a logo or on the camera's own bonnet moves against the scene as the
        camera does, and is no object of the scene."""
        if self._fixed is None:
            return False
        h, w = self._fixed.shape
        sx, sy = self._fixed_scale
        x1, y1, x2, y2 = pixel_box((box[0] / sx, box[1] / sy, box[2] / sx, box[3] / sy), w, h)
        if x2 <= x1 or y2 <= y1:
            return False
        return float(self._fixed[y1:y2, x1:x2].mean()) >= 0.5

    def _touches_border(self, box: Box) -> bool:
        if self._frame_size is None:
            return False
        w, h = self._frame_size
        return touches_border(box, w, h, (self.border * w, self.border * h))
