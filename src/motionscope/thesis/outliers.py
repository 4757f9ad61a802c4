"""Elimination of background and mismatched flow vectors (thesis Section 3.6, Code snippets 3-11 to 3-13).

The thesis rejects RANSAC here and applies hand rules instead, in this order:

1. ``camera_length`` (Code 3-11): drop vectors whose rounded length equals the dominant length. The
   thesis text says "the same as the camera shift", but its code takes ``com = mode(diff)``, the mode of
   the *flow* lengths; we follow the code (``dominant="flow_mode"``); ``dominant="camera_shift"`` uses the
   Section 3.4 camera shift instead.
2. ``too_long`` (Code 3-12): drop vectors longer than 5 x the mode of the lengths *left after rule 1*
   (the code recomputes ``mode(diff)`` after removing the first mode). We floor that mode at 1 px: when
   it is 0 the thesis's rule would drop every moving vector.
3. ``angle_0`` / ``angle_90`` (Code 3-13): drop vectors whose rounded angle ``atan(|dy| / |dx|)`` is
   exactly 0 or 90 degrees (the thesis assumes no camera tilt, so such vectors are errors). The thesis
   rounds ``atan`` in radians, so its ``angle == 90`` could never fire; we use degrees. A zero vector has
   no angle (Matlab ``atan(0/0)`` is NaN) and is kept by these rules.

As in the thesis's Matlab, where a displacement is the integer offset of the correlation peak from the
rounded keypoint, lengths and angles are computed from the displacement rounded to whole pixels.

Optional rule, off by default and not in the thesis: ``camera_residual`` drops vectors that land within
``residual_tolerance`` px of where the fitted camera transform predicts (i.e. that move with the
background).

Skipping (Section 3.4/3.6: "elimination only takes place if the points are scattered across the image"):
the points are called *bunched*, and elimination is skipped, when the box spanned by the 5th-95th
percentiles of their x and y covers less than ``min_coverage`` (default 20 %) of the frame. Percentiles,
not the full hull, so that a few stray matches do not make an object's points look scattered; 20 %
because a single object rarely covers more, while points spread over a textured background cover far more.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import OptionError
from .camera import CameraShift, apply_transform
from .flow import Flow

THESIS_RULES = ("camera_length", "too_long", "angle_0", "angle_90")
ALL_RULES = (*THESIS_RULES, "camera_residual")


@dataclass
class Elimination:
    """Which flow vectors survive elimination.

    Attributes
    ----------
    keep : ndarray
        ``(N,)`` bool, True for vectors kept (invalid flow vectors are never kept).
    counts : dict
        Vectors removed by each rule, in the order applied (``invalid`` first: flow vectors that had no
        match). A rule that was switched off or skipped counts 0.
    skipped : bool
        True when the points were bunched and the rules were not applied.
    spread : float
        Fraction of the frame area covered by the 5-95 percentile box of the valid points (NaN when
        the frame shape is unknown).
    dominant_length : float
        The length rule 1 compared against, px.
    too_long_limit : float
        Length above which rule 2 drops vectors, px.
    """

    keep: np.ndarray
    counts: dict[str, int] = field(default_factory=dict)
    skipped: bool = False
    spread: float = float("nan")
    dominant_length: float = 0.0
    too_long_limit: float = float("inf")


def point_spread(points: np.ndarray, frame_shape: tuple[int, int]) -> float:
    """Fraction of the frame covered by the 5th-95th percentile box of ``points``.

    Parameters
    ----------
    points : ndarray
        ``(N, 2)`` positions (x, y).
    frame_shape : tuple of int
        ``(H, W)``.

    Returns
    -------
    float
        In [0, 1]; 0 for fewer than two points.
    """
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    if len(pts) < 2:
        return 0.0
    lo, hi = np.percentile(pts, [5, 95], axis=0)
    h, w = frame_shape[:2]
    return float(min(1.0, (hi[0] - lo[0]) * (hi[1] - lo[1]) / float(h * w)))


def _mode(values: np.ndarray) -> float:
    uniq, counts = np.unique(values, return_counts=True)
    return float(uniq[np.argmax(counts)]) if len(uniq) else 0.0


def eliminate_outliers(
    flow: Flow,
    camera_shift: CameraShift | None = None,
    rules: tuple[str, ...] = THESIS_RULES,
    frame_shape: tuple[int, int] | None = None,
    min_coverage: float = 0.2,
    dominant: str = "flow_mode",
    too_long_factor: float = 5.0,
    residual_tolerance: float = 1.5,
    min_vectors: int = 5,
) -> Elimination:
    """Apply the thesis's elimination rules to flow vectors.

    Parameters
    ----------
    flow : Flow
        Vectors from frame 1 to frame 2.
    camera_shift : CameraShift, optional
        Needed for ``dominant="camera_shift"`` and the ``camera_residual`` rule.
    rules : tuple of str
        Rules to apply, any of :data:`ALL_RULES` (order of application is fixed, see module docstring).
    frame_shape : tuple of int, optional
        ``(H, W)``; without it the bunched-points check is not made.
    min_coverage : float
        Skip elimination when the points cover less than this fraction of the frame.
    dominant : str
        ``flow_mode`` (thesis code) or ``camera_shift`` (thesis text) for rule 1.
    too_long_factor : float
        Rule 2 multiplier (thesis: 5).
    residual_tolerance : float
        ``camera_residual`` distance, px.
    min_vectors : int
        With fewer valid vectors than this, elimination is skipped (no meaningful mode).

    Returns
    -------
    Elimination
    """
    unknown = set(rules) - set(ALL_RULES)
    if unknown:
        raise OptionError(f"unknown elimination rules {sorted(unknown)}; known: {', '.join(ALL_RULES)}")
    if dominant not in ("flow_mode", "camera_shift"):
        raise OptionError(f"unknown dominant-length source {dominant!r}; use 'flow_mode' or 'camera_shift'")
    if (dominant == "camera_shift" or "camera_residual" in rules) and camera_shift is None:
        raise OptionError("camera_shift is needed for dominant='camera_shift' or the camera_residual rule")
    keep = np.asarray(flow.valid, bool).copy()
    counts = {"invalid": int((~keep).sum())} | {rule: 0 for rule in ALL_RULES}
    spread = point_spread(flow.points1[keep], frame_shape) if frame_shape is not None else float("nan")
    if keep.sum() < min_vectors or (frame_shape is not None and spread < min_coverage):
        return Elimination(keep, counts, skipped=True, spread=spread)

    disp = np.round(flow.points2 - flow.points1)
    lengths = np.round(np.hypot(disp[:, 0], disp[:, 1]))
    with np.errstate(invalid="ignore", divide="ignore"):
        angles = np.round(np.degrees(np.arctan(np.abs(disp[:, 1]) / np.abs(disp[:, 0]))))
    angles[lengths == 0] = np.nan  # Matlab atan(0/0) is NaN: no angle, never equal to 0 or 90

    def drop(rule: str, hit: np.ndarray) -> None:
        hit = hit & keep
        counts[rule] = int(hit.sum())
        keep[hit] = False

    dominant_length = _mode(lengths[keep]) if dominant == "flow_mode" else float(camera_shift.shift)
    if "camera_length" in rules:
        drop("camera_length", lengths == dominant_length)
    # Floor the mode at 1 px: with a mode of 0 (static content) the thesis's rule would drop every moving vector.
    limit = too_long_factor * max(1.0, abs(_mode(lengths[keep]))) if keep.any() else float("inf")
    if "too_long" in rules and keep.any():
        drop("too_long", lengths > limit)
    if "angle_0" in rules:
        drop("angle_0", angles == 0)
    if "angle_90" in rules:
        drop("angle_90", angles == 90)
    if "camera_residual" in rules:
        predicted = apply_transform(camera_shift.transform, flow.points1)
        drop("camera_residual", np.linalg.norm(flow.points2 - predicted, axis=1) <= residual_tolerance)
    return Elimination(keep, counts, False, spread, dominant_length, limit)
