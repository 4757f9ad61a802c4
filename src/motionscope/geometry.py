"""Small geometry helpers shared by the detection methods and recognition (ground floor: imports nothing of ours)."""

from __future__ import annotations

import math

import numpy as np

_DIRECTION_WORDS = ("right", "down-right", "down", "down-left", "left", "up-left", "up", "up-right")


def direction_word(dx: float, dy: float, still: float = 0.5) -> str:
    """Name the direction of a displacement in image coordinates (y down).

    Parameters
    ----------
    dx, dy : float
        Displacement in px.
    still : float
        Displacements shorter than this are ``none``.

    Returns
    -------
    str
        One of right, down-right, down, down-left, left, up-left, up, up-right, none.
    """
    if math.hypot(dx, dy) < still:
        return "none"
    sector = int(round(math.degrees(math.atan2(dy, dx)) / 45.0)) % 8
    return _DIRECTION_WORDS[sector]


def homography_displacement(transform, point: tuple[float, float]) -> tuple[float, float]:
    """How far the homography ``transform`` (3x3, reference -> current) moves the point ``point``;
    (0, 0) where it sends the point to infinity."""
    x, y = point
    px, py, pw = np.asarray(transform, np.float64).reshape(3, 3) @ np.array([x, y, 1.0])
    if abs(pw) < 1e-12:
        return 0.0, 0.0
    return float(px / pw - x), float(py / pw - y)


def fit_longer_side(height: int, width: int, longer: float) -> tuple[int, int]:
    """``(w, h)`` of a ``height`` x ``width`` image scaled so that its longer side is ``longer``
    (at least 1 px each way): a figure panel's size, for landscape and portrait frames alike."""
    scale = float(longer) / max(height, width)
    return max(1, round(width * scale)), max(1, round(height * scale))
