"""Short-term multi-object tracker giving detections stable ``track_id``s (goes beyond the thesis).

The thesis detects objects frame pair by frame pair with no identity across frames. This tracker keeps
each object's box and its own velocity (image motion minus what the camera explains), predicts where it
will be next (camera homography applied to the box centre plus the constant own velocity), associates
new boxes to predictions by IoU with a centroid-distance fallback (optimal one-to-one assignment), lets
tracks survive a few missed frames, and merges boxes that fall on the same tracked object.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..boxes import intersections_and_areas, pairwise_containment, pairwise_iou
from ..errors import OptionError


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise IoU of ``(N, 4)`` and ``(M, 4)`` boxes ``(x1, y1, x2, y2)``: an ``(N, M)`` array in [0, 1]."""
    return pairwise_iou(a, b)


def box_containment(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise intersection over the *smaller* box's area (1 when one box lies inside the other)."""
    return pairwise_containment(a, b)


def merge_boxes(boxes: np.ndarray, groups: list[list[int]]) -> np.ndarray:
    """Union box of each group of box indices, ``(len(groups), 4)``."""
    boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
    return np.array(
        [[boxes[g, 0].min(), boxes[g, 1].min(), boxes[g, 2].max(), boxes[g, 3].max()] for g in groups],
        np.float64,
    ).reshape(-1, 4)


def _project_point(transform: np.ndarray, x: float, y: float) -> tuple[float, float]:
    w = transform[2, 0] * x + transform[2, 1] * y + transform[2, 2]
    return (
        (transform[0, 0] * x + transform[0, 1] * y + transform[0, 2]) / w,
        (transform[1, 0] * x + transform[1, 1] * y + transform[1, 2]) / w,
    )


@dataclass
class Track:
    """One tracked object.

    Attributes
    ----------
    track_id : int
        Identity, unique within a source.
    box : ndarray
        ``(4,)`` last box (observed, or predicted while missed), ``(x1, y1, x2, y2)``.
    velocity : ndarray
        ``(2,)`` own motion of the box centre in px/frame, after removing the camera motion.
    hits : int
        Frames in which the track was matched.
    misses : int
        Consecutive frames without a match.
    score : float
        Score of the last matched detection.
    mean_score : float
        Running mean of the matched detections' scores (exponential, see
        ``BoxTracker.score_smoothing``): how far the track stands out from background noise over time,
        less jumpy than one frame's score.
    """

    track_id: int
    box: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(2))
    hits: int = 1
    misses: int = 0
    score: float = 0.0
    mean_score: float = 0.0

    @property
    def centre(self) -> np.ndarray:
        return np.array([(self.box[0] + self.box[2]) / 2.0, (self.box[1] + self.box[3]) / 2.0])


class BoxTracker:
    """IoU / centroid tracker with constant-velocity prediction in camera-compensated coordinates.

    Parameters
    ----------
    min_iou : float
        Smallest IoU between a prediction and a box for an IoU match.
    max_centre_distance : float
        Fallback match when the IoU is too small: centre distance below this fraction of the
        predicted box's diagonal.
    max_misses : int
        A track is dropped after this many consecutive frames without a match.
    velocity_smoothing : float
        Weight of the previous velocity when updating it, in [0, 1).
    score_smoothing : float
        Weight of the previous ``mean_score`` when a new score is matched, in [0, 1).
    """

    def __init__(
        self,
        min_iou: float = 0.2,
        max_centre_distance: float = 0.6,
        max_misses: int = 5,
        velocity_smoothing: float = 0.6,
        score_smoothing: float = 0.5,
    ) -> None:
        if not 0.0 <= velocity_smoothing < 1.0 or not 0.0 <= score_smoothing < 1.0:
            raise OptionError(
                f"velocity_smoothing and score_smoothing must be in [0, 1), got {velocity_smoothing} "
                f"and {score_smoothing}"
            )
        self.min_iou = min_iou
        self.max_centre_distance = max_centre_distance
        self.max_misses = max_misses
        self.velocity_smoothing = velocity_smoothing
        self.score_smoothing = score_smoothing
        self.tracks: list[Track] = []
        self._next_id = 1

    def reset(self) -> None:
        """Drop all tracks and restart ids at 1."""
        self.tracks = []
        self._next_id = 1

    def predict(self, transform: np.ndarray | None = None) -> np.ndarray:
        """Predicted boxes of all tracks for the current frame, ``(T, 4)``.

        Parameters
        ----------
        transform : ndarray, optional
            ``(3, 3)`` reference -> current camera homography; the box centre is carried by it and
            then moved by the track's own velocity (box size kept).
        """
        t = np.eye(3) if transform is None else np.asarray(transform, np.float64)
        predicted = []
        for track in self.tracks:
            cx, cy = _project_point(t, *track.centre)
            cx, cy = cx + track.velocity[0], cy + track.velocity[1]
            half_w, half_h = (track.box[2] - track.box[0]) / 2.0, (track.box[3] - track.box[1]) / 2.0
            predicted.append([cx - half_w, cy - half_h, cx + half_w, cy + half_h])
        return np.array(predicted, np.float64).reshape(-1, 4)

    def _match_cost(self, predicted: np.ndarray, boxes: np.ndarray) -> np.ndarray:
        """Cost matrix (lower is better; ``inf`` = not allowed) of tracks x boxes."""
        iou = box_iou(predicted, boxes)
        pc = (predicted[:, :2] + predicted[:, 2:]) / 2.0
        bc = (boxes[:, :2] + boxes[:, 2:]) / 2.0
        dist = np.linalg.norm(pc[:, None, :] - bc[None, :, :], axis=2)
        diag = np.hypot(predicted[:, 2] - predicted[:, 0], predicted[:, 3] - predicted[:, 1])[:, None]
        rel_dist = dist / np.maximum(diag, 1.0)
        cost = np.where(iou >= self.min_iou, 1.0 - iou, np.inf)
        # Distance fallback costs more than any IoU match, so IoU wins when both are possible.
        fallback = np.where(rel_dist <= self.max_centre_distance, 1.0 + rel_dist, np.inf)
        return np.minimum(cost, fallback)

    def update(
        self,
        boxes: np.ndarray,
        scores: np.ndarray,
        transform: np.ndarray | None = None,
        predicted: np.ndarray | None = None,
        velocity_of: Callable[[int], np.ndarray] | None = None,
    ) -> list[int]:
        """Associate this frame's boxes with the tracks; return the track id of each box.

        Parameters
        ----------
        boxes : ndarray
            ``(N, 4)`` boxes of this frame.
        scores : ndarray
            ``(N,)`` scores.
        transform : ndarray, optional
            ``(3, 3)`` reference -> current camera homography.
        predicted : ndarray, optional
            ``predict(transform)`` when the caller has computed it already this frame (not modified).
        velocity_of : callable, optional
            ``velocity_of(k)``: the ``(2,)`` own motion measured for box ``k`` (px/frame, after the
            camera's), asked for the boxes that start a track only: the track starts with it, so its
            first prediction is right for an object moving fast against the camera (otherwise a new
            track is predicted to move with the scene).

        Returns
        -------
        list of int
            ``track_id`` per box, in input order.
        """
        boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
        scores = np.asarray(scores, np.float64).reshape(-1)
        t = np.eye(3) if transform is None else np.asarray(transform, np.float64)
        if predicted is None:
            predicted = self.predict(t)
        ids = [0] * len(boxes)
        matched_tracks: set[int] = set()
        if len(self.tracks) and len(boxes):
            cost = self._match_cost(predicted, boxes)
            finite = np.where(np.isfinite(cost), cost, 1e6)
            rows, cols = linear_sum_assignment(finite)
            for r, c in zip(rows, cols, strict=True):
                if not np.isfinite(cost[r, c]):
                    continue
                track = self.tracks[r]
                carried = np.array(_project_point(t, *track.centre))
                new_centre = (boxes[c, :2] + boxes[c, 2:]) / 2.0
                own = new_centre - carried
                # The first observed velocity is taken as is; later ones are smoothed.
                a = self.velocity_smoothing if track.hits > 1 else 0.0
                track.velocity = a * track.velocity + (1.0 - a) * own
                track.box = boxes[c].copy()
                track.hits += 1
                track.misses = 0
                track.score = float(scores[c])
                b = self.score_smoothing
                track.mean_score = b * track.mean_score + (1.0 - b) * track.score
                ids[c] = track.track_id
                matched_tracks.add(r)
        for r, track in enumerate(self.tracks):
            if r not in matched_tracks:
                track.misses += 1
                track.box = predicted[r].copy()
        self.tracks = [tr for tr in self.tracks if tr.misses <= self.max_misses]
        for c in range(len(boxes)):
            if ids[c] == 0:
                score = float(scores[c])
                track = Track(track_id=self._next_id, box=boxes[c].copy(), score=score, mean_score=score)
                if velocity_of is not None:
                    track.velocity = np.array(velocity_of(c), np.float64)
                self.tracks.append(track)
                ids[c] = self._next_id
                self._next_id += 1
        return ids

    def track(self, track_id: int) -> Track | None:
        """The live track with this id, or ``None``."""
        for tr in self.tracks:
            if tr.track_id == track_id:
                return tr
        return None


def group_boxes_by_prediction(
    boxes: np.ndarray, predicted: np.ndarray, min_containment: float = 0.9
) -> list[list[int]]:
    """Group boxes that lie mostly inside the same predicted track box (parts of one object).

    Parameters
    ----------
    boxes : ndarray
        ``(N, 4)`` boxes of this frame.
    predicted : ndarray
        ``(T, 4)`` predicted track boxes.
    min_containment : float
        A box joins a track's group when at least this fraction of it lies inside the prediction; near 1
        so the union of a group cannot outgrow the prediction (which would ratchet the box larger).

    Returns
    -------
    list of list of int
        Groups of box indices covering every box exactly once (singletons for unclaimed boxes).
    """
    boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
    n = len(boxes)
    if n == 0:
        return []
    owner = np.full(n, -1)
    if len(predicted):
        area = np.maximum((boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1]), 1e-9)
        inter, _, _ = intersections_and_areas(boxes, predicted)
        inside = inter / area[:, None]
        best = inside.argmax(axis=1)
        owner = np.where(inside[np.arange(n), best] >= min_containment, best, -1)
    groups: dict[int, list[int]] = {}
    singles: list[list[int]] = []
    for i in range(n):
        if owner[i] >= 0:
            groups.setdefault(int(owner[i]), []).append(i)
        else:
            singles.append([i])
    return list(groups.values()) + singles
